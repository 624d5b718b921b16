"""Risk shadowing on stock highway-env environments: an adapter from a road to rs-gym agents.

highway-env's own environments (``intersection-v0``/``v1``, ``roundabout-v0``, ``highway-v0``,
``merge-v0`` and others built on a :class:`highway_env.road.road.Road`) have no ``agents()``
method. :class:`StockScene` reads their road and returns ``(ego, others)`` as
:class:`rs_gym.Agent` objects, and :func:`wrap` puts
:class:`rs_gym.wrappers.RiskShadowingObservation` on such an env, with the vehicle id of every
``Kinematics`` observation row (highway-env does not return that mapping).

How a vehicle becomes an :class:`rs_gym.Agent`:

- **Path**: the lane the vehicle is heading for (``target_lane_index``), preceded by its
  current lane when that lane leads into the target (inside a junction the target already is
  the next lane), followed by the lanes left in its ``route`` (route entries without a lane id
  are resolved with highway-env's own ``next_lane_given_next_road``). Where the route is
  missing (``None`` on ``highway-v0`` and ``merge-v0``), empty or exhausted, the path goes on
  along the lanes highway-env itself would pick (``RoadNetwork.next_lane`` without a route),
  until :data:`MIN_PATH_AHEAD` metres past the target lane, stopping at a lane that does not
  continue the previous one (a U-turn onto the opposite approach). Lanes are sampled into
  polylines every :data:`LANE_SAMPLING` metres (straight lanes: their two end points); beyond
  its ends an :class:`rs_gym.Path` extends straight. During a lane change the vehicle sits up
  to a lane width off its path (the target lane): the path is where it is going.
- **Arc length** ``s``: the vehicle's position projected on its path.
- **Speed**: ``max(vehicle.speed, 0)``. highway-env's bicycle model lets speeds go negative
  (a braking vehicle reverses); :class:`rs_gym.Agent` needs ``speed >= 0``, so a reversing
  vehicle is taken as standing.
- **Acceleration** (:func:`applied_acceleration`): the longitudinal acceleration highway-env
  applied in its latest simulation frame, ``vehicle.action["acceleration"]``. Every
  highway-env vehicle keeps that dict (``Vehicle.__init__`` starts it at 0): ``IDMVehicle``
  stores its IDM command clipped to ``±ACC_MAX`` (6 m/s^2), a ``ControlledVehicle`` /
  ``MDPVehicle`` ego its speed controller's command ``KP_A * (target_speed - speed)``
  (unclipped, e.g. 7.5 m/s^2 when ``intersection-v0``'s ego steps from 4.5 to 9 m/s), a
  continuous-action ego the mapped action; ``Vehicle.step`` then overwrites it in place with
  what it integrates (``clip_actions``: ``-speed`` for a crashed vehicle, the limits at
  ``MAX_SPEED`` / ``MIN_SPEED``), so the value is the one that moved the vehicle. A vehicle
  never stepped has 0 (``intersection-v0`` steps its traffic a few frames at reset, so there
  it is set from the start). Missing (no ``action`` dict, no ``"acceleration"`` key, a value that is
  not a number) or non-finite: 0, which :class:`rs_gym.Agent` reads as "unknown or steady".
  Road objects: 0. It is used only by a behaviour model with ``keep_acceleration``
  (:class:`rs_gym.behaviour.BehaviourModel`); :data:`STOCK_BEHAVIOUR` does not keep it, so the
  default filter is unchanged by it (with ``keep_acceleration=True`` the audit found the same
  filtered shares and false filters on ``intersection-v0``, ``roundabout-v0`` and ``merge-v0``:
  ``docs/rl/stock.md``).
- **Size and kind**: the vehicle's ``LENGTH`` and ``WIDTH``; kind ``"car"``, or ``"truck"``
  for vehicles longer than :data:`TRUCK_LENGTH`. Collidable static road objects (the
  ``Obstacle`` at the end of ``merge-v0``'s merging lane) become standing agents of kind
  ``"obstacle"`` on a short path along their heading.
- **Ids**: ``"ego"`` for the observer vehicle (the first controlled vehicle), ``"v1"``,
  ``"v2"``, ... for the other vehicles and ``"o1"``, ... for road objects, numbered in order
  of first sight (road list order) within an episode: an object keeps its id while it is on
  the road, ids are never reused within the episode, and the numbering restarts when the env
  builds a new road (``reset``). The mapping is by object identity (``id()``, with the object
  held so that the number cannot be recycled), so ids are stable across steps and
  reproducible under ``reset(seed=...)``.

Hypotheses beyond one constant-speed path (what :func:`wrap` uses by default):

- **Lane changes** (:meth:`StockScene.hypotheses`): a vehicle that may change lanes
  (``enable_lane_change``, true for highway-env's ``IDMVehicle`` s, and any vehicle without
  that flag) gets, besides its main path, one path into each adjacent lane of its target
  lane (``road.network.side_lanes``) that highway-env would let it change to
  (``lane.is_reachable_from(position)``, the check of its own lane-change policy); the main
  path comes first. Further lanes of the main path may have neighbours the target lane has
  not (``merge-v0``'s merging lane runs on into ``('b', 'c', 2)``, beside ``('b', 'c', 1)``,
  and ends at an obstacle; a car entering ``roundabout-v0`` reaches its two-lane ring): for
  each such neighbour not yet on one of the vehicle's paths, and not ``forbidden`` (the
  flag highway-env's ``is_reachable_from`` refuses a lane change by), the vehicle gets a
  path along its main path to the start of that later lane, shifting from there into the
  neighbour (:meth:`StockScene._later_change`). On ``highway-v0`` that is up to three paths
  per vehicle (its path has one lane), on ``merge-v0`` and ``roundabout-v0`` (two lanes) up
  to two or three; ``intersection-v0``/``v1`` have one lane per road. The paths share the
  vehicle's id, so ids and the row mapping are unchanged.
- **The ego's lane changes**: where the env's action type lets the ego change lanes
  (:func:`ego_changes_lanes`), :func:`wrap` gives the ego the same paths into its adjacent
  lanes (``StockScene.hypotheses(ego_lane_changes=True)``): the ego's area is the union of
  its areas on them (:func:`rs_gym.multipath.risk_shadowing_hypotheses`), so a policy that
  may change lanes is not shown an empty neighbour lane where a vehicle drives. The paper's
  ego has one path, its plan; ``wrap(env, ego_lane_changes=False)`` keeps it so.
- **The ego's steering** (``wrap(env)``'s default, ``ego_steering="auto"``): where the
  env's action type sets the steering angle itself (:func:`ego_steering_range`:
  ``ContinuousAction``/``DiscreteAction`` with ``lateral``, e.g. ``intersection-v1``), the
  policy may steer the ego off every lane, so the ego also gets one :func:`steering_arc` per
  share of the steering range in :data:`STEERING_FRACTIONS` (its ends, its middle and halfway
  between, as :class:`rs_gym.behaviour.BehaviourModel` samples an acceleration interval at its
  ends), each the circle highway-env's kinematic bicycle drives at that constant angle
  (``intersection-v1``'s dynamic ``BicycleVehicle`` drives up to 2-3 m off it at 9 m/s:
  :func:`steering_arc`). On the
  audit's 200 random-ego episodes of ``intersection-v1`` (random steering held for 1 s) they
  take the false filters from 83 to 12 and the filtered share from 43 % to 29 %; with the
  IDM driving the ego (which follows its lane) from 38 % to 17 % filtered, the price of not
  knowing the policy (``ego_steering=False`` for a policy known to follow its lane;
  ``docs/audit/stock_results.md``).
- **The ego's speed** (``wrap(env)``'s default, ``ego_behaviour="auto"``): the policy that
  reads the filtered observation (an RL agent, a random one) may speed up, pull away or
  brake, as hard as the env's action type lets it, so the ego gets the speed hypotheses of
  :func:`ego_speed_model`: the bounds of its action type (``DiscreteMetaAction``: highway-env's
  speed controller towards the target speeds, e.g. ``intersection-v0``'s ego may pull away at
  11.25 m/s^2 up to 9 m/s; ``ContinuousAction``: its acceleration range), which no sequence
  of actions outruns. Until this round the ego had :data:`STOCK_BEHAVIOUR`'s (3 m/s^2, at
  most 5 m/s more), which a policy pulling away in two FASTER steps outran
  (``docs/audit/stock_results.md``). With a model the ego's area is never cut at a collision
  point (``risk_shadowing_hypotheses(..., ego_stops=False)``: a policy may wait for a blocker
  to leave and drive on), the rule :class:`rs_gym.wrappers.RiskShadowingObservation` applies
  to the rs-gym envs, both read through :func:`envs.ego.ego_speed_model`; the audit tables
  were measured before that (with cut areas: they can only keep more agents now).
  ``ego_behaviour=None`` is the paper's ego at constant speed, for a planner whose plan that
  is.
- **Footprint margin** (:data:`STOCK_MARGIN`, ``STOCK_CONFIG.margin``): every reachability
  area is grown by 0.5 m for the overlap check with the ego's (and the ego's by as much),
  not for the collision points, so an agent's shadow over others is not widened. It covers
  how far the adapter's rectangle (on the path, with the path's heading) lies off
  highway-env's real footprint: the Hausdorff distance between the two, measured at every
  decision of 20 episodes per env with the IDM ego, is at most 0.5 m in 96-100 % of the
  vehicle-decisions on ``intersection-v0``/``v1``, ``merge-v0`` and ``highway-v0`` (p99 of
  the other vehicles 0.24-0.59 m, of the ego 0.20-0.75 m) and in 88 % on ``roundabout-v0``
  (p99 0.84 m, the ego's 1.13 m: the tracking lag in its tight curves). One value for every
  stock env; the audit (``scripts/audit_stock.py``, variants ``ego_all`` and ``default``, and
  ``docs/audit/stock_results.md``) gives what it removes and costs.
- **Expiring shadows** (``STOCK_CONFIG.expiring_shadows``): the paper ends an area at the
  agent's first sure collision point, but highway-env's vehicles resolve most conflicts (one
  yields, the other crosses) and the waiting one then drives on past that point. So a sure
  stop is lifted where some hypothesis of the blocker leaves the way within the horizon:
  the stopped agent waits until then and drives on
  (:func:`rs_gym.multipath.risk_shadowing_hypotheses`); a blocker that stands, or stays in
  the way under every one of its hypotheses (a leader ahead in the same lane), keeps its
  shadow. It only lengthens areas, so it never filters what the lasting stops keep; on the
  audit's 200 IDM-ego episodes of ``intersection-v0``/``v1`` it removes every false filter
  the lasting stops left (8 and 11, all ``shadowed``) and most of the shadowing (3.1-3.2 % ->
  0.4 % of the vehicle decisions; ``docs/audit/stock_results.md``).
- **The shift** (:func:`shifted_path`): a path into another lane starts at the vehicle's
  centre and closes the lateral offset ``e`` to that lane's centre line as
  ``e * (1 - w(x))``, ``w(x) = 1 - (1 + x) exp(-x)`` (a critically damped shift: no lateral
  speed at its start, none at its end), ``x`` the distance travelled over
  ``speed * LANE_CHANGE_TAU``. :data:`LANE_CHANGE_TAU` = 0.3 s matches highway-env's own
  lane change (its lateral controller, ``TAU_LATERAL`` 0.6 s and ``TAU_HEADING`` 0.2 s,
  measured on ``highway-v0`` at 24 m/s: 44 % / 75 % / 90 % of the 4 m done after
  0.4 / 0.8 / 1.2 s, within 0.25 m after 1.5 s, about 34 m; on ``roundabout-v0`` at
  15 m/s a little slower, within 0.25 m after 2.5 s); the model gives 38 % / 75 % / 91 %.
  After :data:`LANE_CHANGE_END` time constants (98 %) the path follows the lane. A vehicle
  more than :data:`OFF_LANE` off its main path (in the middle of a lane change, the ego
  included) gets the same shift onto its main path, from where it really is.
- **Behaviour** (:data:`STOCK_BEHAVIOUR`, in :data:`STOCK_CONFIG`, the default config of
  :func:`wrap`): every other vehicle may also brake (6 m/s^2, ``IDMVehicle.ACC_MAX``, the
  hardest an IDM vehicle brakes), speed up (3 m/s^2, ``IDMVehicle.COMFORT_ACC_MAX``, IDM's
  maximum acceleration, by at most 5 m/s, ``ControlledVehicle.DELTA_SPEED``) or, standing,
  pull away (3 m/s^2 up to 5 m/s), on each of its paths (:class:`rs_gym.behaviour.BehaviourModel`).
  One model for every stock env, taken from highway-env's vehicle constants, not tuned per
  env.

With hypotheses, the filter is :func:`rs_gym.multipath.risk_shadowing_hypotheses`: a vehicle
is kept if any of its (path, behaviour) hypotheses reaches the ego's area, and a blocker
shadows only if every one of its hypotheses blocks. Its cost grows with the number of
hypotheses (``highway-v0``, 50 vehicles, about 2.5 paths and 3 behaviours each: about
0.1 s per filter call with the default ego hypotheses, 0.08-0.09 s without them, against
about 7 ms with one constant-speed path, on a loaded 2-core machine:
``docs/audit/stock_results.md``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from highway_env.envs.common.action import (
    ContinuousAction,
)
from highway_env.envs.common.observation import KinematicObservation
from highway_env.road.lane import AbstractLane, StraightLane
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle
from numpy.typing import ArrayLike, NDArray

import envs.ego
from rs_gym import Agent, Path, ShadowingConfig
from rs_gym.behaviour import BehaviourModel
from rs_gym.multipath import HypothesesResult
from rs_gym.shadowing import ShadowingResult
from rs_gym.wrappers import RiskShadowingObservation

__all__ = [
    "EGO_ID",
    "IDM_COMFORT_ACC_MAX",
    "LANE_CHANGE_TAU",
    "LANE_SAMPLING",
    "MIN_PATH_AHEAD",
    "SINGLE_PATH_CONFIG",
    "STEERING_FRACTIONS",
    "STOCK_BEHAVIOUR",
    "STOCK_CONFIG",
    "STOCK_MARGIN",
    "StockScene",
    "StockShadowingObservation",
    "applied_acceleration",
    "check_observation",
    "ego_changes_lanes",
    "ego_speed_model",
    "ego_steering_range",
    "steering_arc",
    "wrap",
]

EGO_ID = "ego"
LANE_SAMPLING = 0.5  # [m] spacing of the points sampled along curved lanes
MIN_PATH_AHEAD = 200.0  # [m] a path runs on along next lanes this far past the target lane
MAX_LANES = 12  # most lanes in one path (route plus continuation)
TRUCK_LENGTH = 8.0  # [m] longer vehicles are of kind "truck"
OBJECT_HALF_PATH = 1.0  # [m] half length of the straight path of a static road object
LANE_CHANGE_TAU = 0.3  # [s] time constant of the modelled lane change (module docstring)
LANE_CHANGE_END = 6.0  # the shift is complete (98 %) after this many time constants
LANE_CHANGE_MIN_SPEED = 5.0  # [m/s] a slower vehicle's shift is as long as at this speed
LANE_CHANGE_POINTS = 13  # points sampled along a shift (every half time constant)
OFF_LANE = 0.3  # [m] a vehicle further than this off its path's centre line shifts back
# The ego's steering hypotheses (module docstring): shares of the action type's steering range,
# its ends, its middle and halfway between.
STEERING_FRACTIONS = (-1.0, -0.5, 0.0, 0.5, 1.0)
STEERING_ARC_TURN = 0.95  # an arc runs at most this share of its full circle
# The behaviour model of every stock env (module docstring): highway-env's own IDM limits.
# IDMVehicle.COMFORT_ACC_MAX as highway-env defines it: not read from the class, because
# highway-env's intersection envs set it to 6 on the class at every reset (and never back),
# so the value read would depend on what ran before this module was imported.
IDM_COMFORT_ACC_MAX = 3.0
STOCK_BEHAVIOUR = BehaviourModel(
    brake=float(IDMVehicle.ACC_MAX),  # 6 m/s^2: the hardest an IDM vehicle brakes
    speed_up=IDM_COMFORT_ACC_MAX,  # 3 m/s^2: IDM's maximum acceleration
    speed_gain=float(ControlledVehicle.DELTA_SPEED),  # 5 m/s: one speed step of highway-env
    pull_away=IDM_COMFORT_ACC_MAX,
    pull_away_speed=float(ControlledVehicle.DELTA_SPEED),
)
# [m] ShadowingConfig.margin of STOCK_CONFIG: how far the adapter's rectangle of a vehicle may
# lie off highway-env's real footprint (module docstring, "Footprint margin").
STOCK_MARGIN = 0.5
# wrap()'s default (module docstring): the stock behaviour model, the footprint margin and
# expiring shadows
STOCK_CONFIG = ShadowingConfig(
    behaviour=STOCK_BEHAVIOUR, margin=STOCK_MARGIN, expiring_shadows=True
)
# wrap(env, lane_changes=False)'s default: rs_gym.risk_shadowing does not lift sure stops
# under a behaviour model, so its stops last (the paper's areas)
SINGLE_PATH_CONFIG = ShadowingConfig(behaviour=STOCK_BEHAVIOUR, margin=STOCK_MARGIN)
_JOIN_GAP = 1.0  # [m] a next lane must start within this of the previous lane's end ...
_JOIN_TURN = math.pi / 4  # [rad] ... and head within this of its end heading


def _wrap_angle(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _lane_points(lane: AbstractLane) -> NDArray[np.float64]:
    if isinstance(lane, StraightLane):
        stations = np.array([0.0, lane.length])
    else:
        stations = np.linspace(0.0, lane.length, int(np.ceil(lane.length / LANE_SAMPLING)) + 1)
    return np.array([lane.position(float(s), 0.0) for s in stations], dtype=float)


def lane_change_weight(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return the share of a lane change done after ``x`` time constants (0 for ``x <= 0``).

    ``1 - (1 + x) exp(-x)``: a critically damped shift, starting and ending without lateral
    speed; with :data:`LANE_CHANGE_TAU` it follows highway-env's own lane change (module
    docstring).
    """
    x = np.maximum(np.asarray(x, dtype=float), 0.0)
    weight: NDArray[np.float64] = 1.0 - (1.0 + x) * np.exp(-x)
    return weight


def shifted_path(base: Path, xy: NDArray[np.float64], speed: float) -> Path:
    """Return the path of a vehicle at ``xy`` that moves over onto ``base``'s centre line.

    The path starts where the vehicle is (its lateral offset ``e`` from ``base``) and runs
    along ``base`` with the offset shrinking as ``e * (1 - lane_change_weight(x))``, ``x``
    the distance along ``base`` over ``speed * LANE_CHANGE_TAU`` (``speed`` at least
    :data:`LANE_CHANGE_MIN_SPEED`), then follows ``base`` from where the shift is done.

    Args:
        base: The path of the lane the vehicle moves to.
        xy: The vehicle's position.
        speed: Its speed [m/s].
    """
    start = float(base.project(xy))
    normal_at = base.heading(start)
    foot = base.position(start)
    offset = float(np.dot(xy - foot, [-math.sin(normal_at), math.cos(normal_at)]))
    scale = max(speed, LANE_CHANGE_MIN_SPEED) * LANE_CHANGE_TAU
    end = start + LANE_CHANGE_END * scale
    stations = np.linspace(start, end, LANE_CHANGE_POINTS)
    heading = np.asarray(base.heading(stations), dtype=float)
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    shift = offset * (1.0 - lane_change_weight((stations - start) / scale))
    points = base.position(stations) + shift[:, None] * normal
    points[-1] = base.position(end)
    tail = base.points[base.stations > end + 1e-6]
    return Path(np.concatenate([points, tail]))


def _continues(before: AbstractLane, after: AbstractLane) -> bool:
    """Whether ``after`` starts where ``before`` ends, heading the same way (no U-turn)."""
    gap = np.linalg.norm(after.position(0.0, 0.0) - before.position(before.length, 0.0))
    turn = _wrap_angle(after.heading_at(0.0) - before.heading_at(before.length))
    return bool(gap <= _JOIN_GAP and abs(turn) <= _JOIN_TURN)


def _normal(heading: float) -> NDArray[np.float64]:
    return np.array([-math.sin(heading), math.cos(heading)])


def applied_acceleration(vehicle: Any) -> float:
    """Return the longitudinal acceleration highway-env applied to ``vehicle`` [m/s^2].

    ``vehicle.action["acceleration"]`` (module docstring: what each vehicle class stores
    there); 0 when the vehicle has no ``action`` mapping, the key is missing, or the value is
    not a finite number.

    Examples:
        >>> from highway_env.vehicle.kinematics import Vehicle
        >>> vehicle = Vehicle(None, [0.0, 0.0], speed=5.0)
        >>> applied_acceleration(vehicle)
        0.0
        >>> vehicle.action["acceleration"] = 2.5
        >>> applied_acceleration(vehicle)
        2.5
        >>> vehicle.action["acceleration"] = float("nan")
        >>> applied_acceleration(vehicle)
        0.0
    """
    action = getattr(vehicle, "action", None)
    if not isinstance(action, Mapping):
        return 0.0
    try:
        value = float(action.get("acceleration", 0.0))
    except (TypeError, ValueError):
        return 0.0
    return value if math.isfinite(value) else 0.0


def check_observation(env: gym.Env) -> KinematicObservation:
    """Return the env's observation type if its rows can be mapped to vehicles.

    Args:
        env: A highway-env environment (wrapped or not).

    Returns:
        Its :class:`highway_env.envs.common.observation.KinematicObservation`.

    Raises:
        ValueError: If the observation is not highway-env's ``Kinematics`` observation (one
            row per vehicle) or its rows are shuffled; the message names the config key.
    """
    unwrapped = env.unwrapped
    obs_type = getattr(unwrapped, "observation_type", None)
    if (
        not isinstance(obs_type, KinematicObservation)
        or type(obs_type).observe is not KinematicObservation.observe
    ):
        kind = type(obs_type).__name__
        raise ValueError(
            f"the observation is {kind}, not highway-env's Kinematics observation: risk"
            " shadowing blanks one row per vehicle, so it needs"
            ' config["observation"] = {"type": "Kinematics", ...} (order "sorted");'
            " occupancy grids, images, goal and multi-agent observations have no vehicle rows"
        )
    if obs_type.order != "sorted":
        raise ValueError(
            f'config["observation"]["order"] is {obs_type.order!r}: the rows of a shuffled'
            " Kinematics observation cannot be mapped back to vehicles; use"
            ' config["observation"]["order"] = "sorted" (the default)'
        )
    return obs_type


def ego_changes_lanes(env: gym.Env) -> bool:
    """Return whether the env's action type lets its ego change lanes (or steer).

    highway-env's ``DiscreteMetaAction`` and ``ContinuousAction`` have a ``lateral`` flag
    (``highway-v0``, ``merge-v0``, ``roundabout-v0``: lane changes; ``intersection-v1``:
    steering; ``intersection-v0``: speed only); with ``MultiAgentAction`` the first controlled
    vehicle's type counts. Any other action type: False.
    """
    return bool(getattr(envs.ego.ego_action_type(env), "lateral", False))


def ego_steering_range(env: gym.Env) -> tuple[float, float] | None:
    """Return the steering range [rad] of the env's ego if its actions steer it, else None.

    highway-env's ``ContinuousAction`` (and ``DiscreteAction``, its discretisation) with
    ``lateral`` sets the steering angle itself (``intersection-v1``: ``[-pi/3, pi/3]``); with
    ``MultiAgentAction`` the first controlled vehicle's type counts. ``DiscreteMetaAction``
    (lane changes, steered by highway-env's own controller) and any other type: None.
    """
    action_type = envs.ego.ego_action_type(env)
    if not isinstance(action_type, ContinuousAction) or not action_type.lateral:
        return None
    low, high = (float(x) for x in action_type.steering_range)
    return low, high


def ego_speed_model(env: gym.Env) -> BehaviourModel:
    """Return the ego's speed hypotheses from the env's action type (``wrap``'s ``"auto"``).

    :func:`envs.ego.ego_speed_model`, the one rule the rs-gym envs use too, with
    :data:`STOCK_BEHAVIOUR` (highway-env's IDM limits) for an action type without longitudinal
    control.
    """
    return envs.ego.ego_speed_model(env, fallback=STOCK_BEHAVIOUR)


def steering_arc(
    xy: ArrayLike, heading: float, steering: float, length: float, *, vehicle_length: float
) -> Path:
    """Return the path of a vehicle's centre that holds a steering angle (highway-env's model).

    highway-env's kinematic bicycle (``Vehicle.step``) moves the centre along
    ``heading + beta``, ``beta = arctan(tan(steering) / 2)``, and turns the heading at
    ``speed * sin(beta) / (LENGTH / 2)``: at a constant steering angle the centre runs on a
    circle of curvature ``2 sin(beta) / LENGTH`` whatever the speed. The arc is sampled every
    :data:`LANE_SAMPLING` metres, for ``length`` metres but at most
    :data:`STEERING_ARC_TURN` of its full circle (beyond its end an :class:`rs_gym.Path`
    runs on straight). ``intersection-v1``'s ego is highway-env's dynamic ``BicycleVehicle``
    (tyre slip, yaw inertia), which drives other curves: held at 1/4, 1/2 and all of its
    steering range for 3 s from straight driving, its centre stays within 0.35 / 0.59 /
    0.95 m of the kinematic arc at 4.5 m/s, but within 1.98 / 2.25 / 2.89 m at 9 m/s (measured
    with highway-env's own integration at 15 Hz). The arcs are the kinematic model's; the
    dynamic model's would need its lateral state integrated per arc.

    Examples:
        >>> arc = steering_arc([0.0, 0.0], 0.0, 0.0, 50.0, vehicle_length=5.0)
        >>> arc.position(50.0).round(6).tolist()
        [50.0, 0.0]
    """
    xy0 = np.asarray(xy, dtype=float)
    beta = math.atan(0.5 * math.tan(steering))
    curvature = 2.0 * math.sin(beta) / vehicle_length
    start = heading + beta
    if abs(curvature) > 1e-9:
        length = min(length, STEERING_ARC_TURN * 2.0 * math.pi / abs(curvature))
    s = np.linspace(0.0, length, max(2, int(np.ceil(length / LANE_SAMPLING)) + 1))
    if abs(curvature) <= 1e-9:
        points = xy0 + np.outer(s, [math.cos(start), math.sin(start)])
    else:
        angle = start + curvature * s
        points = xy0 + np.stack(
            [
                (np.sin(angle) - math.sin(start)) / curvature,
                (math.cos(start) - np.cos(angle)) / curvature,
            ],
            axis=1,
        )
    return Path(points)


class StockScene:
    """The vehicles of a highway-env road as :class:`rs_gym.Agent` objects.

    See the module docstring for how paths, arc lengths, speeds and ids are built. Lane
    polylines and paths are cached per road (rebuilt when the env builds a new one).

    Args:
        env: A highway-env environment (wrapped or not) with a ``road`` and a controlled
            vehicle.

    Examples:
        >>> import gymnasium as gym
        >>> import highway_env  # noqa: F401
        >>> from envs.stock import StockScene
        >>> env = gym.make("intersection-v0")
        >>> _ = env.reset(seed=0)
        >>> ego, others = StockScene(env).agents()
        >>> ego.id, others[0].id
        ('ego', 'v1')
    """

    def __init__(self, env: gym.Env) -> None:
        self.env = env
        self._road: Any = None
        self._ids: dict[int, tuple[Any, str]] = {}
        self._counts = {"v": 0, "o": 0}
        self._lane_points: dict[Any, NDArray[np.float64]] = {}
        self._paths: dict[tuple[Any, ...], Path] = {}
        self._hooked: Any = None
        self._observed: tuple[Any, Any, list[str | None]] | None = None
        obs_type = getattr(env.unwrapped, "observation_type", None)
        if isinstance(obs_type, KinematicObservation):
            self._hook(obs_type)

    @property
    def _base(self) -> Any:
        """The unwrapped highway-env env (untyped)."""
        return self.env.unwrapped

    # -- ids -----------------------------------------------------------------------------

    def _sync(self) -> Any:
        """Start a new episode's ids and caches when the env built a new road."""
        road = self._base.road
        if road is not self._road:
            self._road = road
            self._ids.clear()
            self._counts = {"v": 0, "o": 0}
            self._lane_points.clear()
            self._paths.clear()
        present = {id(v) for v in road.vehicles} | {id(o) for o in road.objects}
        for key in [k for k in self._ids if k not in present]:
            del self._ids[key]  # gone from the road; its number is never given again
        ego = self.ego_vehicle
        for obj in list(road.vehicles) + list(road.objects):
            if id(obj) not in self._ids:
                if obj is ego:
                    label = EGO_ID
                else:
                    prefix = "o" if obj in road.objects else "v"
                    self._counts[prefix] += 1
                    label = f"{prefix}{self._counts[prefix]}"
                self._ids[id(obj)] = (obj, label)
        return road

    @property
    def ego_vehicle(self) -> Any:
        """The observer vehicle (the first controlled vehicle)."""
        obs_type = getattr(self._base, "observation_type", None)
        observer = getattr(obs_type, "observer_vehicle", None)
        return observer if observer is not None else self._base.vehicle

    def id_of(self, obj: Any) -> str:
        """Return the id of a vehicle or road object on the current road.

        Raises:
            KeyError: If ``obj`` is not on the road.
        """
        self._sync()
        return self._ids[id(obj)][1]

    def objects(self) -> dict[str, Any]:
        """Return ``{id: vehicle or road object}`` for everything on the road, ego first."""
        self._sync()
        return {label: obj for obj, label in self._ids.values()}

    # -- paths ---------------------------------------------------------------------------

    def _points(self, index: Any) -> NDArray[np.float64]:
        if index not in self._lane_points:
            lane = self._road.network.get_lane(index)
            self._lane_points[index] = _lane_points(lane)
        return self._lane_points[index]

    def lanes_of(self, vehicle: Any) -> tuple[Any, ...]:
        """Return the lane indices ``(from, to, id)`` a vehicle's path runs on, in order."""
        target = tuple(getattr(vehicle, "target_lane_index", None) or vehicle.lane_index)
        current = tuple(vehicle.lane_index) if vehicle.lane_index is not None else None
        return self._lanes(target, current, getattr(vehicle, "route", None))

    def _lanes(self, target: Any, current: Any, route_: Any) -> tuple[Any, ...]:
        """Return the lanes of a path into lane ``target`` from ``current`` along ``route_``."""
        network = self._road.network
        lanes: list[Any] = []
        if current is not None and current[:2] != target[:2] and current[1] == target[0]:
            lanes.append(current)  # still on the lane before the junction's next lane
        lanes.append(target)
        route = list(route_ or [])
        start = next((k + 1 for k, step in enumerate(route) if step[:2] == target[:2]), None)
        if start is None:
            start = next((k for k, step in enumerate(route) if step[0] == target[1]), len(route))
        for step in route[start:]:
            prev = lanes[-1]
            if step[0] != prev[1] or len(lanes) >= MAX_LANES:
                break
            try:
                lane_id = step[2]
                if lane_id is None or lane_id >= len(network.graph[step[0]][step[1]]):
                    end = network.get_lane(prev).position(network.get_lane(prev).length, 0.0)
                    lane_id, _ = network.next_lane_given_next_road(
                        prev[0], prev[1], prev[2], step[1], None, end
                    )
                lanes.append((step[0], step[1], lane_id))
            except KeyError:
                break
        ahead = 0.0
        while len(lanes) < MAX_LANES and ahead < MIN_PATH_AHEAD:
            prev = lanes[-1]
            lane = network.get_lane(prev)
            nxt = tuple(network.next_lane(prev, route=None, position=lane.position(lane.length, 0)))
            if nxt == prev or nxt in lanes or not _continues(lane, network.get_lane(nxt)):
                break
            lanes.append(nxt)
            ahead += network.get_lane(nxt).length
        return tuple(lanes)

    def path_of(self, vehicle: Any) -> Path:
        """Return the driving path of a vehicle (cached by its lanes)."""
        self._sync()
        return self._path_of_lanes(self.lanes_of(vehicle))

    # -- agents --------------------------------------------------------------------------

    def _agent(
        self, obj: Any, label: str, is_vehicle: bool, lanes: tuple[Any, ...] | None = None
    ) -> Agent:
        """Return ``obj`` as an Agent (the road already synced; ``lanes``: its path's lanes)."""
        length, width = float(obj.LENGTH), float(obj.WIDTH)
        if is_vehicle:
            path = self._path_of_lanes(self.lanes_of(obj) if lanes is None else lanes)
            s = float(path.project(np.asarray(obj.position, dtype=float)))
            kind = "truck" if length > TRUCK_LENGTH else "car"
            speed = max(float(obj.speed), 0.0)
            acceleration = applied_acceleration(obj)
        else:
            xy = np.asarray(obj.position, dtype=float)
            u = np.array([math.cos(obj.heading), math.sin(obj.heading)])
            path = Path([xy - OBJECT_HALF_PATH * u, xy + OBJECT_HALF_PATH * u])
            s, kind, speed, acceleration = OBJECT_HALF_PATH, "obstacle", 0.0, 0.0
        return Agent(
            label,
            path,
            s=s,
            speed=speed,
            length=length,
            width=width,
            kind=kind,
            acceleration=acceleration,
        )

    def agents(self) -> tuple[Agent, list[Agent]]:
        """Return ``(ego, others)``: every vehicle and collidable object on the road.

        Returns:
            The observer vehicle as ``"ego"`` and the others in road order (vehicles, then
            collidable road objects).
        """
        road = self._sync()
        ego_vehicle = self.ego_vehicle
        ego = self._agent(ego_vehicle, EGO_ID, True)
        others = [
            self._agent(v, self._ids[id(v)][1], True) for v in road.vehicles if v is not ego_vehicle
        ]
        others += [
            self._agent(o, self._ids[id(o)][1], False)
            for o in road.objects
            if getattr(o, "collidable", True)
        ]
        return ego, others

    def hypotheses(
        self,
        *,
        ego_lane_changes: bool = False,
        ego_steering: tuple[float, float] | None = None,
    ) -> tuple[Agent | tuple[Agent, ...], list[tuple[Agent, ...]]]:
        """Return ``(ego, others)`` with every vehicle's lane-change hypotheses (module docstring).

        Each other vehicle gets a tuple of :class:`rs_gym.Agent` s with its id: its main path
        first (the lane it is heading for, shifting there from where it is when it is more
        than :data:`OFF_LANE` off that lane's centre), then one path per adjacent lane it may
        change to. Road objects and vehicles that may not change lanes get one path. The ego
        gets its main path the same way (shifting from where it is in the middle of a lane
        change).

        Args:
            ego_lane_changes: Also give the ego a path into each adjacent lane it may change to
                (then ``ego`` is a tuple of Agents, its main path first), for a policy that
                may change lanes (:func:`ego_changes_lanes`). False: the ego keeps its one
                path, an :class:`rs_gym.Agent`.
            ego_steering: The ego's steering range [rad] (:func:`ego_steering_range`), for a
                policy that steers it: the ego also gets one :func:`steering_arc` per share
                of that range in :data:`STEERING_FRACTIONS`, from where it is, as long as
                its main path (then ``ego`` is a tuple). None: no arcs.
        """
        road = self._sync()
        ego_vehicle = self.ego_vehicle
        egos = self._options(ego_vehicle, EGO_ID, lane_changes=ego_lane_changes)
        if ego_steering is not None:
            egos += self._arcs(ego_vehicle, egos[0], ego_steering)
        others: list[tuple[Agent, ...]] = [
            self._options(vehicle, self._ids[id(vehicle)][1])
            for vehicle in road.vehicles
            if vehicle is not ego_vehicle
        ]
        others += [
            (self._agent(o, self._ids[id(o)][1], False),)
            for o in road.objects
            if getattr(o, "collidable", True)
        ]
        several = ego_lane_changes or ego_steering is not None
        return (egos if several else egos[0]), others

    def _arcs(self, vehicle: Any, main: Agent, steering: tuple[float, float]) -> tuple[Agent, ...]:
        """Return ``main`` on one :func:`steering_arc` per share of ``steering``."""
        low, high = steering
        xy = np.asarray(vehicle.position, dtype=float)
        length = max(float(main.path.length - main.s), MIN_PATH_AHEAD)
        arcs = []
        for share in STEERING_FRACTIONS:
            angle = share * (high if share > 0 else -low)
            arc = steering_arc(
                xy, float(vehicle.heading), angle, length, vehicle_length=float(vehicle.LENGTH)
            )
            arcs.append(self._on(main, arc))
        return tuple(arcs)

    def _options(self, vehicle: Any, label: str, *, lane_changes: bool = True) -> tuple[Agent, ...]:
        """Return a vehicle's path hypotheses: its main path, then its lane changes."""
        lanes = self.lanes_of(vehicle)
        main = self._agent(vehicle, label, True, lanes)
        xy = np.asarray(vehicle.position, dtype=float)
        options = [main]
        if abs(float(np.dot(xy - main.position, _normal(main.heading)))) > OFF_LANE:
            options[0] = self._on(main, shifted_path(main.path, xy, main.speed))
        if lane_changes and getattr(vehicle, "enable_lane_change", True):
            network = self._base.road.network
            route = getattr(vehicle, "route", None)
            target = tuple(getattr(vehicle, "target_lane_index", None) or vehicle.lane_index)
            covered = set(lanes)
            for side in network.side_lanes(target):
                if not network.get_lane(side).is_reachable_from(xy):
                    continue
                key = self._lanes(side, None, route)
                covered.update(key)
                base = self._path_of_lanes(key)
                options.append(self._on(main, shifted_path(base, xy, main.speed)))
            head = options[0]
            for lane in lanes[lanes.index(target) + 1 :]:
                for side in network.side_lanes(lane):
                    if side in covered or network.get_lane(side).forbidden:
                        continue
                    key = self._lanes(side, None, route)
                    covered.update(key)
                    start = network.get_lane(lane).position(0.0, 0.0)
                    options.append(self._later_change(head, start, self._path_of_lanes(key)))
        return tuple(options)

    def _later_change(self, head: Agent, start: NDArray[np.float64], base: Path) -> Agent:
        """Return ``head`` following its path to ``start``, then changing over onto ``base``.

        A lane change from a later lane of the path (module docstring, "Lane changes"): the
        vehicle drives along its main path to the start of that lane, then shifts onto the
        side lane's path (:func:`shifted_path`) as if it changed lanes right there.
        """
        path = head.path
        s_change = max(float(path.project(start)), head.s)
        ahead = (path.stations > head.s) & (path.stations < s_change)
        shift = shifted_path(base, path.position(s_change), head.speed)
        points = [path.position(head.s)[None, :], path.points[ahead], shift.points]
        return self._on(head, Path(np.concatenate(points)))

    def _path_of_lanes(self, key: tuple[Any, ...]) -> Path:
        if key not in self._paths:
            self._paths[key] = Path(np.concatenate([self._points(index) for index in key]))
        return self._paths[key]

    @staticmethod
    def _on(agent: Agent, path: Path) -> Agent:
        """Return ``agent`` at the start of a :func:`shifted_path` (where the vehicle is)."""
        return Agent(
            agent.id,
            path,
            s=0.0,  # a shifted path starts at the vehicle's centre
            speed=agent.speed,
            length=agent.length,
            width=agent.width,
            kind=agent.kind,
            acceleration=agent.acceleration,
        )

    def _hook(self, obs_type: KinematicObservation) -> None:
        """Record the row ids whenever ``obs_type`` observes (on that instance only).

        Some stock envs change the road after observing: ``intersection-v0``'s ``step``
        removes arrived vehicles and spawns new ones after its observation, so the rows must be
        read off the road at the moment of the observation, not after ``step`` returns. The
        hook is an :class:`_ObserveHook` object, not a closure, so that the env pickles and a
        deep copy observes its own road.
        """
        obs_type.observe = _ObserveHook(self, obs_type)
        self._hooked = obs_type

    def record(self, obs_type: KinematicObservation) -> None:
        """Note the rows ``obs_type`` observes now (called by the hook before it observes)."""
        self._observed = (obs_type, self._base.road, self._rows(obs_type))

    def __getstate__(self) -> dict[str, Any]:
        """The state to pickle or deep-copy: vehicle names keyed by object, not by ``id()``."""
        state = self.__dict__.copy()
        state["_ids"] = list(self._ids.values())
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restore the state, keying the vehicle names by the restored objects' ``id()``."""
        state = dict(state)
        state["_ids"] = {id(obj): (obj, name) for obj, name in state["_ids"]}
        self.__dict__.update(state)

    def row_ids(self) -> list[str | None]:
        """Return the id of every row of the latest ``Kinematics`` observation, ego first.

        The rows are rebuilt the way :meth:`KinematicObservation.observe` picks them
        (``road.close_objects_to`` with the observation's ``vehicles_count``, ``see_behind``,
        ``include_obstacles`` and ``order``) at the moment the env observes (the scene hooks
        the observation type's ``observe`` of this env instance); ``None`` for the empty
        (zero-padded) rows. For an observation type built after the scene (a reset that
        reconfigures the observation) the rows of the current road are returned, which is what
        ``reset`` observed.

        Raises:
            ValueError: As :func:`check_observation` (shuffled or non-Kinematics rows).
        """
        obs_type = check_observation(self.env)
        observed = self._observed
        if observed is not None and observed[0] is obs_type and observed[1] is self._road:
            return list(observed[2])
        if obs_type is not self._hooked:
            self._hook(obs_type)
        return self._rows(obs_type)

    def _rows(self, obs_type: KinematicObservation) -> list[str | None]:
        count = obs_type.vehicles_count
        road = self._sync()
        observer = obs_type.observer_vehicle
        close = road.close_objects_to(
            observer,
            obs_type.env.PERCEPTION_DISTANCE,
            count=count - 1,
            see_behind=obs_type.see_behind,
            sort=obs_type.order == "sorted",
            vehicles_only=not obs_type.include_obstacles,
        )
        rows: list[str | None] = [self._ids[id(observer)][1]]
        rows += [self._ids[id(o)][1] for o in close[-count + 1 :]] if close else []
        rows += [None] * (count - len(rows))
        return rows[:count]


def wrap(
    env: gym.Env | str,
    config: ShadowingConfig | Mapping[str, Any] | None = None,
    *,
    lane_changes: bool = True,
    ego_behaviour: BehaviourModel | Literal["auto"] | None = "auto",
    ego_lane_changes: bool | Literal["auto"] = "auto",
    ego_steering: bool | Literal["auto"] = "auto",
    **make_kwargs: Any,
) -> StockShadowingObservation:
    """Put risk shadowing on a stock highway-env env (:class:`StockShadowingObservation`).

    The wrapper filters the scene of :class:`StockScene` and blanks the rows
    :meth:`StockScene.row_ids` names; ``info["agent_ids"]`` holds the id of every row
    (``None``: an empty row) and ``info["filtered"]`` the filtered ids, in row order.
    ``wrapper.scene`` is the :class:`StockScene` (``scene.objects()[id]`` is the highway-env
    vehicle of an id).

    Args:
        env: A stock env id (made with ``gym.make(env, **make_kwargs)``) or an env instance.
        config: Settings of the filter; defaults to :data:`STOCK_CONFIG` (the stock behaviour
            model :data:`STOCK_BEHAVIOUR`, the footprint margin, expiring shadows), and
            with ``lane_changes=False`` to :data:`SINGLE_PATH_CONFIG` (the same, with lasting
            stops: :func:`rs_gym.risk_shadowing` does not lift stops under a behaviour
            model, and refuses that combination). ``ShadowingConfig()`` is the paper's
            constant-speed prediction.
        lane_changes: Give every vehicle that may change lanes a path into each adjacent lane
            (:meth:`StockScene.hypotheses`, filtered with
            :func:`rs_gym.multipath.risk_shadowing_hypotheses`); False: one path per vehicle
            (:meth:`StockScene.agents`, :func:`rs_gym.risk_shadowing`).
        ego_behaviour: With ``lane_changes``: speed hypotheses of the ego as well, for a
            policy the filter cannot know (an RL agent, or a random one, that may speed up or
            pull away towards a vehicle filtered under its constant speed; see
            ``docs/audit/stock_results.md``). ``"auto"`` (default): with ``lane_changes``
            the bounds of the env's action type (:func:`ego_speed_model`), None without.
            None: the ego keeps its speed (a planner whose plan that is).
        ego_lane_changes: With ``lane_changes``: give the ego a path into each adjacent lane
            too (:meth:`StockScene.hypotheses`), so a vehicle it may change lanes towards is
            kept. ``"auto"`` (default): on where the env's action type lets the ego change
            lanes (:func:`ego_changes_lanes`: ``highway-v0``, ``merge-v0``,
            ``roundabout-v0``), off otherwise and without ``lane_changes``.
        ego_steering: With ``lane_changes``: give the ego steering arcs too
            (:meth:`StockScene.hypotheses`), for a policy that sets the steering angle
            itself. ``"auto"`` (default): on where the env's action type steers the ego
            (:func:`ego_steering_range`: ``intersection-v1``), off otherwise and without
            ``lane_changes``. False: a steering policy that follows its lane.
        **make_kwargs: Passed to ``gym.make`` when ``env`` is an id (e.g. ``config=``,
            ``render_mode=``); not allowed with an instance.

    Returns:
        The wrapped env.

    Raises:
        ValueError: If the observation is not a sorted ``Kinematics`` observation (see
            :func:`check_observation`), ``make_kwargs`` or a dict ``config`` come with an
            instance, ``env`` is neither an id nor an env, or ``config`` is of another type.

    Examples:
        >>> import highway_env  # noqa: F401
        >>> from envs.stock import wrap
        >>> env = wrap("roundabout-v0")
        >>> obs, info = env.reset(seed=0)
        >>> info["agent_ids"][0], set(info["filtered"]) <= set(info["agent_ids"])
        ('ego', True)
    """
    if isinstance(config, Mapping):  # highway-env's config dict, not the filter's settings
        if not isinstance(env, str):
            raise ValueError(
                "wrap(env, config={...}): a dict config is highway-env's, for gym.make, but"
                " env is an instance; configure the instance (env.unwrapped.configure(...),"
                " then reset) or pass an env id. The filter's settings are a"
                " rs_gym.ShadowingConfig"
            )
        make_kwargs["config"] = dict(config)
        config = None
    elif config is not None and not isinstance(config, ShadowingConfig):
        raise ValueError(
            f"wrap(config=...) must be a rs_gym.ShadowingConfig (the filter's settings), a dict"
            f" (highway-env's config, with an env id) or None, got {type(config).__name__}"
        )
    if isinstance(env, str):
        import highway_env  # noqa: F401  (registers the stock ids)

        env = gym.make(env, **make_kwargs)
    elif not isinstance(env, gym.Env):
        raise ValueError(
            f"wrap(env) needs a stock highway-env env id or a gymnasium.Env, got"
            f" {type(env).__name__} {env!r}"
        )
    elif make_kwargs:
        raise ValueError(
            f"wrap() got gym.make arguments {sorted(make_kwargs)} with an env instance; pass"
            " an env id to make, or configure the instance yourself"
        )
    return StockShadowingObservation(
        env,
        config,
        lane_changes=lane_changes,
        ego_behaviour=ego_behaviour,
        ego_lane_changes=ego_lane_changes,
        ego_steering=ego_steering,
    )


def _ego_flag(name: str, value: Any, auto: bool, lane_changes: bool) -> bool:
    """Resolve an ego hypothesis switch: ``"auto"`` is ``auto`` with ``lane_changes``.

    Raises:
        ValueError: If ``value`` is not True, False or ``"auto"``, or True without
            ``lane_changes`` (the ego's hypotheses need the hypotheses filter).
    """
    if isinstance(value, str) and value == "auto":
        value = lane_changes and auto
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be True, False or 'auto', got {value!r}")
    if value and not lane_changes:
        raise ValueError(
            f"{name}=True needs lane_changes=True (the hypotheses filter,"
            " rs_gym.multipath.risk_shadowing_hypotheses)"
        )
    return value


class _ObserveHook:
    """``obs_type.observe`` of a hooked observation type: records the rows, then observes.

    A plain object (not a closure) so that a wrapped env pickles and deep-copies: the copy's
    hook refers to the copy's scene and observation type.
    """

    def __init__(self, scene: StockScene, obs_type: KinematicObservation) -> None:
        self.scene = scene
        self.obs_type = obs_type

    def __call__(self) -> np.ndarray:
        """Record the rows of this observation and return it."""
        self.scene.record(self.obs_type)
        return type(self.obs_type).observe(self.obs_type)


class StockShadowingObservation(RiskShadowingObservation):
    """:class:`rs_gym.wrappers.RiskShadowingObservation` on a stock highway-env env.

    Reads the scene through a :class:`StockScene`; built by :func:`wrap`, which also accepts
    an env id. With ``lane_changes`` (the default) every reset and step filters
    :meth:`StockScene.hypotheses` with :func:`rs_gym.multipath.risk_shadowing_hypotheses`
    and keeps the result in ``last_hypotheses`` (``last_result`` is then None); without, it
    filters :meth:`StockScene.agents` with :func:`rs_gym.risk_shadowing` (``last_result``).
    ``filtered_ids`` holds the filtered ids either way.

    Args:
        env: A highway-env env with a sorted ``Kinematics`` observation.
        config: Settings of the filter; defaults as :func:`wrap`'s.
        lane_changes: Whether vehicles get lane-change hypotheses (see :func:`wrap`).
        ego_behaviour: Speed hypotheses of the ego (see :func:`wrap`); a model needs
            ``lane_changes``.
        ego_lane_changes: Lane-change hypotheses of the ego (see :func:`wrap`); True needs
            ``lane_changes``.
        ego_steering: Steering arcs of the ego (see :func:`wrap`); True needs
            ``lane_changes`` and an action type that steers (:func:`ego_steering_range`).

    Attributes:
        scene: The adapter (``scene.objects()[id]`` is the highway-env vehicle of an id).
        lane_changes: Whether lane-change hypotheses are used.
        ego_behaviour: The ego's speed hypotheses (None: constant speed).
        ego_lane_changes: Whether the ego gets lane-change hypotheses (``"auto"`` resolved).
        ego_steering: The steering range the ego's arcs span, or None (``"auto"`` resolved).
        last_hypotheses: The latest :class:`rs_gym.multipath.HypothesesResult` (with
            ``lane_changes``).

    Raises:
        ValueError: As :func:`check_observation`.
    """

    def __init__(
        self,
        env: gym.Env,
        config: ShadowingConfig | None = None,
        *,
        lane_changes: bool = True,
        ego_behaviour: BehaviourModel | Literal["auto"] | None = "auto",
        ego_lane_changes: bool | Literal["auto"] = "auto",
        ego_steering: bool | Literal["auto"] = "auto",
    ) -> None:
        # the spec records these arguments (gym.make(env.spec) rebuilds the wrapper); the
        # base class's own record is then skipped (RecordConstructorArgs keeps the first)
        gym.utils.RecordConstructorArgs.__init__(
            self,
            config=config,
            lane_changes=lane_changes,
            ego_behaviour=ego_behaviour,
            ego_lane_changes=ego_lane_changes,
            ego_steering=ego_steering,
        )
        check_observation(env)
        if isinstance(ego_behaviour, str) and ego_behaviour == "auto":
            ego_behaviour = ego_speed_model(env) if lane_changes else None
        if ego_behaviour is not None and not isinstance(ego_behaviour, BehaviourModel):
            raise ValueError(
                f"ego_behaviour must be a BehaviourModel, None or 'auto', got {ego_behaviour!r}"
            )
        if ego_behaviour is not None and not lane_changes:
            raise ValueError(
                "ego_behaviour needs lane_changes=True (the hypotheses filter,"
                " rs_gym.multipath.risk_shadowing_hypotheses)"
            )
        ego_lane_changes = _ego_flag(
            "ego_lane_changes", ego_lane_changes, ego_changes_lanes(env), lane_changes
        )
        steering = ego_steering_range(env)
        ego_steering = _ego_flag("ego_steering", ego_steering, steering is not None, lane_changes)
        if ego_steering and steering is None:
            kind = type(getattr(env.unwrapped, "action_type", None)).__name__
            raise ValueError(
                f"ego_steering=True: the env's action type ({kind}) does not set a steering"
                ' angle; it needs config["action"] = {"type": "ContinuousAction",'
                ' "lateral": True, ...} (as intersection-v1)'
            )
        self.scene = StockScene(env)
        self.lane_changes = lane_changes
        self.ego_behaviour = ego_behaviour
        self.ego_lane_changes = ego_lane_changes
        self.ego_steering: tuple[float, float] | None = steering if ego_steering else None
        self.last_hypotheses: HypothesesResult | None = None
        if config is None:  # rs_gym.risk_shadowing lifts no stop under a behaviour model
            config = STOCK_CONFIG if lane_changes else SINGLE_PATH_CONFIG
        super().__init__(
            env,
            config,
            ego_behaviour=ego_behaviour if ego_behaviour is not None else "constant_speed",
            agents=self.scene.agents,
            row_ids=self.scene.row_ids,
        )

    @property
    def filtered_ids(self) -> tuple[str, ...]:
        """The ids filtered at the latest reset or step (input order; empty before any)."""
        result: HypothesesResult | ShadowingResult | None = (
            self.last_hypotheses if self.lane_changes else self.last_result
        )
        return () if result is None else result.filtered

    def _filter(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if not self.lane_changes:
            return super()._filter(obs, info)
        self._row_ids = list(self.scene.row_ids())
        ego, others = self.scene.hypotheses(
            ego_lane_changes=self.ego_lane_changes, ego_steering=self.ego_steering
        )
        self.last_hypotheses = self._hypotheses_filter(ego, others)
        self.last_result = None
        return obs

    def _annotate(self, info: dict[str, Any]) -> dict[str, Any]:
        filtered = set(self.filtered_ids)
        info = dict(info)
        info["agent_ids"] = list(self._row_ids)
        info["filtered"] = [key for key in self._row_ids if key in filtered]
        return info

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """Return ``observation`` with the rows of the filtered vehicles set to zero."""
        filtered = set(self.filtered_ids)
        rows = [k for k, key in enumerate(self._row_ids) if key in filtered]
        if not rows:
            return observation
        blanked = np.array(observation, copy=True)
        blanked.reshape(len(self._row_ids), -1)[rows] = 0
        return blanked
