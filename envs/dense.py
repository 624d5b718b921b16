"""``rs_gym/intersection-dense-v0``: the intersection with continuous traffic on every approach."""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from functools import lru_cache
from itertools import pairwise
from typing import Any, ClassVar, cast

import numpy as np
from highway_env.road.road import RoadNetwork
from numpy.typing import NDArray

from envs.base import RouteEnv
from envs.road import intersection_network, route_lanes, route_points
from envs.scenarios import AgentSpec, ScenarioSpec
from envs.spaces import (
    OBSERVATION_FRAMES,
    AccelerationAction,
    AgentRowsObservation,
    TargetSpeedAction,
    TargetSpeedEgo,
)
from envs.traffic import TURNS, FlowRoad, FlowSpec, flow_tables
from envs.vehicles import MAX_SPEED, EgoVehicle, ScriptedCar
from rs_gym import Agent, Path

__all__ = [
    "ACTION_TYPES",
    "CLEAR_AHEAD",
    "CLEAR_BEHIND",
    "DENSE_REWARD_TERMS",
    "DENSE_SCENARIOS",
    "EGO_FEATURES",
    "EGO_ROUTES",
    "FLOW_PRESETS",
    "DenseIntersectionEnv",
    "DenseIntersectionEnvV1",
    "background_road",
    "flow_spec",
    "warm_state",
]

#: Arrival rates per approach [vehicles/h] of the named densities (``config["flow_rate"]``).
#: Measured (4 seeds x 900 s after a 40 s warm-up): ``"medium"``, the default, has 14 other
#: agents present at the median (5th to 95th percentile 7 to 24), ``"heavy"`` 18 (10 to 36),
#: close to what the reserved conflict zones let through (about 1600 vehicles/h in all):
#: queues then come and go on the approaches.
FLOW_PRESETS: dict[str, float] = {"light": 240.0, "medium": 390.0, "heavy": 420.0}
#: The ego's routes (``config["ego_route"]``), all from the south approach.
EGO_ROUTES: dict[str, tuple[str, str, str, str]] = {
    "straight": ("o0", "ir0", "il2", "o2"),
    "left": ("o0", "ir0", "il1", "o1"),
    "right": ("o0", "ir0", "il3", "o3"),
}
EGO_START = 55.0  # [m] the ego's nominal start along its route (45 m before the stop line)
EGO_SPEED = 8.0  # [m/s] the ego's nominal initial (and desired) speed
EGO_START_RANGE = 5.0  # [m] randomization half-range of the start
EGO_SPEED_RANGE = 1.0  # [m/s] randomization half-range of the speed
GOAL_PAST_BOX = 25.0  # [m] the goal lies this far along the exit lane
#: [m] At reset, background vehicles of the ego's approach whose bumpers come within these
#: distances behind and ahead of the ego's are removed (the ego enters a gap of the flow).
CLEAR_BEHIND = 12.0
CLEAR_AHEAD = 25.0
#: ``config["action_type"]``: the ego's acceleration (a ``Box``) or the discrete meta-action.
ACTION_TYPES = ("continuous", "discrete")
#: Reward terms the dense env adds to :data:`envs.base.REWARD_TERMS` (weights in the config).
DENSE_REWARD_TERMS = ("time_reward", "timeout_reward")
#: The extra columns of the ego's row with ``observation_ego_features`` (the others' are 0):
#: the route one-hot (in :data:`EGO_ROUTES` order) and the signed distances along the route
#: to the stop line and to the goal, over ``observation_position_scale``.
EGO_FEATURES = (
    "route_straight",
    "route_left",
    "route_right",
    "stop_line_distance",
    "goal_distance",
)
_KEYS = (
    "ego_route",
    "flow_rate",
    "truck_share",
    "turn_shares",
    "car_speed_range",
    "truck_speed_range",
    "warmup",
    "observation_count",
    "followers_respect_ego",
    "action_type",
    "target_speeds",
    "observation_frame",
    "observation_ego_features",
    "observation_turns",
    "warmup_pool",
    "warmup_pool_jitter",
    "warmup_pool_seed",
)


def _ego_scenario(name: str, route: tuple[str, str, str, str]) -> ScenarioSpec:
    network = intersection_network()
    path = Path(route_points(network, route))
    box_end = route_lanes(network, route, path)[2][2]  # where the exit lane begins
    turn = {
        "straight": "crosses south to north",
        "left": "turns left, south to west",
        "right": "turns right, south to east",
    }[name]
    return ScenarioSpec(
        name=name,
        description=f"Dense traffic on every approach; the ego {turn}.",
        ego=AgentSpec(
            "ego",
            route,
            start=EGO_START,
            speed=EGO_SPEED,
            start_range=EGO_START_RANGE,
            speed_range=EGO_SPEED_RANGE,
        ),
        others=(),
        goal=float(box_end) + GOAL_PAST_BOX,
    )


#: The ego-only scenario spec of every ego route (start, speed, randomization ranges, goal);
#: the background traffic is not part of it (it comes and goes).
DENSE_SCENARIOS: dict[str, ScenarioSpec] = {
    name: _ego_scenario(name, route) for name, route in EGO_ROUTES.items()
}


def _number(value: Any) -> bool:
    return (
        isinstance(value, (int, float, np.integer, np.floating))
        and not isinstance(value, (bool, np.bool_))
        and math.isfinite(value)
    )


def _numbers(value: Any, count: int) -> list[float] | None:
    if isinstance(value, (str, bytes, Mapping)):
        return None
    try:
        items = list(value)
    except TypeError:
        return None
    if len(items) != count or not all(_number(v) for v in items):
        return None
    return [float(v) for v in items]


def _speeds(value: Any) -> list[float] | None:
    """One or more finite numbers (a tuple, list or array), or None."""
    if isinstance(value, (str, bytes, Mapping)):
        return None
    try:
        count = len(value)
    except TypeError:
        return None
    return _numbers(value, count) if count else None


def _rates(value: Any) -> tuple[float, float, float, float] | None:
    if isinstance(value, str):
        rate = FLOW_PRESETS.get(value)
        return None if rate is None else (rate,) * 4
    if _number(value):
        return (float(value),) * 4
    rates = _numbers(value, 4)
    # _numbers checked the length (four rates); mypy sees tuple[float, ...]
    return None if rates is None else tuple(rates)  # type: ignore[return-value]


def flow_spec(config: Mapping[str, Any], where: str = "DenseIntersectionEnv") -> FlowSpec:
    """Validate the traffic keys of a config and return the :class:`envs.traffic.FlowSpec`.

    Args:
        config: A mapping with the keys ``flow_rate``, ``truck_share``, ``turn_shares``,
            ``car_speed_range`` and ``truck_speed_range`` (see :class:`DenseIntersectionEnv`).
        where: Prefix of the error messages.

    Returns:
        The demand.

    Raises:
        ValueError: Naming the first invalid key, with what it accepts.
    """
    rates = _rates(config["flow_rate"])
    if rates is None or not all(0.0 <= r <= 3600.0 for r in rates):
        raise ValueError(
            f"{where}: flow_rate must be a density name ({', '.join(FLOW_PRESETS)}), a rate in"
            " [0, 3600] vehicles/h per approach, or 4 such rates (south, west, north, east),"
            f" got {config['flow_rate']!r}"
        )
    share = config["truck_share"]
    if not (_number(share) and 0.0 <= share <= 1.0):
        raise ValueError(f"{where}: truck_share must be a number in [0, 1], got {share!r}")
    turns = _numbers(config["turn_shares"], 3)
    if turns is None or min(turns) < 0.0 or sum(turns) <= 0.0:
        raise ValueError(
            f"{where}: turn_shares must be 3 non-negative numbers ({', '.join(TURNS)}) with a"
            f" positive sum, got {config['turn_shares']!r}"
        )
    speeds = {}
    for key in ("car_speed_range", "truck_speed_range"):
        pair = _numbers(config[key], 2)
        if pair is None or not 0.0 < pair[0] <= pair[1] <= MAX_SPEED:
            raise ValueError(
                f"{where}: {key} must be (low, high) [m/s] with 0 < low <= high <="
                f" {MAX_SPEED:g}, got {config[key]!r}"
            )
        speeds[key] = (pair[0], pair[1])
    return FlowSpec(
        rates=rates,
        truck_share=float(share),
        turn_shares=(turns[0], turns[1], turns[2]),
        car_speed_range=speeds["car_speed_range"],
        truck_speed_range=speeds["truck_speed_range"],
    )


def background_road(
    config: Mapping[str, Any] | None = None, seed: int = 0, dt: float = 0.05
) -> FlowRoad:
    """Return the background traffic alone (no ego), e.g. to run an hour of it.

    Args:
        config: Traffic keys of :class:`DenseIntersectionEnv` to change from the defaults.
        seed: Seed of the arrivals.
        dt: Time step [s] (the env's default simulation frequency is 20 Hz).

    Returns:
        A :class:`envs.traffic.FlowRoad` at time 0 with no vehicle; advance it with
        ``road.act(); road.step(dt)``.

    Raises:
        ValueError: On an invalid traffic key.
    """
    defaults = DenseIntersectionEnv.default_config()
    merged = {**defaults, **(config or {})}
    unknown = sorted(set(config or {}) - set(defaults))
    if unknown:
        raise ValueError(f"background_road: unknown config keys {unknown}")
    tables = flow_tables()
    return FlowRoad(tables.network, tables, flow_spec(merged), dt, np.random.default_rng(seed))


@lru_cache(maxsize=8)
def _pool(flow: FlowSpec, dt: float, lead_in: float, seed: int) -> dict[int, FlowRoad]:
    """The warmed-up states of one pool built so far, by index (filled by :func:`warm_state`)."""
    return {}


def warm_state(flow: FlowSpec, dt: float, lead_in: float, seed: int, index: int) -> FlowRoad:
    """Return state ``index`` of a pool of warmed-up background traffic states.

    State ``index`` is the background alone (:func:`background_road`'s road) after
    ``lead_in`` seconds from an empty map, its arrivals drawn from
    ``np.random.default_rng([seed, index])``: a pure function of the arguments, built on its
    first request and kept for the process (the states of up to 8 pools), so an episode that
    starts from it is reproducible whatever was built before. The state is never modified
    (an episode deep-copies it, :meth:`DenseIntersectionEnv._reset`).

    Args:
        flow: The demand.
        dt: Time step [s].
        lead_in: Traffic simulated from an empty map [s].
        seed: Seed of the pool.
        index: Index of the state (>= 0).

    Returns:
        The state.
    """
    states = _pool(flow, dt, lead_in, seed)
    if index not in states:
        tables = flow_tables()
        rng = np.random.default_rng([seed, index])
        road = FlowRoad(tables.network, tables, flow, dt, rng)
        for _ in range(round(lead_in / dt)):
            road.act()
            road.step(dt)
        states[index] = road
    return states[index]


def _shared_memo(road: FlowRoad) -> dict[int, Any]:
    """A ``deepcopy`` memo that shares the immutable parts of a road (network, routes)."""
    tables = road.tables
    memo: dict[int, Any] = {id(road.network): road.network, id(tables.network): tables.network}
    for item in (*tables.tracks, *tables.paths):
        memo[id(item)] = item
    return memo


class DenseIntersectionEnv(RouteEnv):
    """Cross or turn at an intersection with continuous traffic on every approach.

    ## Description

    The intersection of ``rs_gym/intersection-v0`` (the stock ``intersection-v0`` geometry:
    4 m lanes, 100 m approaches, right turns of radius 9 m, left turns of 13 m) with flows of
    cars (4.5 m x 1.8 m) and trucks (12 m x 2.5 m) on all four approaches: a Poisson
    process of arrivals per approach (``flow_rate``, vehicles/h), each a truck with
    probability ``truck_share`` and going straight, left or right by ``turn_shares``, with a
    desired speed drawn from ``car_speed_range`` or ``truck_speed_range``. A vehicle enters
    at the map edge (its centre on the approach's outer node) only when there is room for it
    (IDM gap to the last vehicle of that approach; otherwise the arrival waits at the edge),
    and is removed once it has left the map. At the default rate 14 other agents are present
    at the median (7 to 24, 5th to 95th percentile); ``"heavy"``: 18 (10 to 36, with queues).

    The background vehicles never collide with each other (:class:`envs.traffic.FlowRoad`):
    IDM car following, slowing for the turns, and conflict zones computed from the real
    footprints (a truck's swing in the turns included) that are reserved first come, first
    served: a vehicle passes its hold point (before its first conflict zone) only when every
    vehicle that committed before it will have cleared their common zones by the time it
    arrives, and it never enters a zone an earlier vehicle has not cleared. Every wait points
    to an earlier vehicle, so the traffic cannot lock itself: trucks queue, turning cars wait
    for gaps, and queues form behind them (the filter's group interactions: a car behind a
    truck, a queue behind a turning car).

    The ego (green) starts on the south approach, 45 m before the stop line, and drives
    ``ego_route``: ``"straight"`` (to the north), ``"left"`` (to the west) or ``"right"``
    (to the east); its goal lies 25 m along the exit lane. At reset the traffic has run for
    ``warmup`` seconds without the ego; the background vehicles of the ego's approach within
    12 m behind and 25 m ahead of it are removed (it enters a gap). By default the background
    does not yield to the ego (avoiding it is the ego's job), but vehicles behind it on its
    route keep a safe gap (``followers_respect_ego``); with ``others_yield_to_ego`` they yield
    to it as in ``rs_gym/intersection-v0`` (it has the priority at every zone).

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the ego's longitudinal acceleration, ``0 -> 0 m/s^2``,
    ``+1 -> a_max``, ``-1 -> a_min`` (``acceleration_range``), as in
    :class:`envs.intersection.IntersectionEnv`.

    ## Observation Space

    ``Box(-1, 1, (1 + observation_count, 7), float32)``: the ego's row, then the
    ``observation_count`` (15) other agents nearest to the ego (centre distance, nearest
    first); rows without an agent are all zero. ``info["agent_ids"]`` names every row's agent
    (None for an empty row). Columns as in :class:`envs.intersection.IntersectionEnv`:
    ``presence, x, y, vx, vy, cos_h, sin_h``, clipped into ``[-1, 1]``
    (``observation_position_scale`` 120 m covers the whole map). With ``observation_flatten``
    the shape is ``((1 + observation_count) * 7,)``.

    ``env.unwrapped.agents() -> (ego, others)`` returns EVERY agent present (the filter and
    the planner see all of them; the observation shows the nearest).

    ## Rewards

    As :class:`envs.intersection.IntersectionEnv`: ``progress_reward``, ``collision_reward``,
    ``arrival_reward``, ``comfort_reward``; plus ``time_reward`` and ``timeout_reward``
    (weight 0 in v0, see the Arguments), reported in ``info["rewards"]`` as well.

    ## Starting State

    The traffic after ``warmup`` seconds from an empty map, and the ego at 55 m along its
    route at 8 m/s; with ``randomize``, the ego's start is shifted by up to 5 m and its
    speed by up to 1 m/s. Everything (arrivals, kinds, movements, desired speeds, the ego's
    perturbation) is drawn from the env's ``np_random``: ``reset(seed=...)`` reproduces an
    episode exactly.

    ## Episode End

    Terminated when the ego collides or reaches its goal; truncated at ``duration`` (40 s).

    ## Arguments

    ``gymnasium.make("rs_gym/intersection-dense-v0", config={...})``; the keys of
    :class:`envs.intersection.IntersectionEnv` except ``scenario``, plus:

    - ``ego_route`` = ``"straight"``: ``"straight"``, ``"left"`` or ``"right"``.
    - ``flow_rate`` = ``"medium"``: ``"light"`` (240), ``"medium"`` (390) or ``"heavy"``
      (420 vehicles/h per approach), a rate [vehicles/h] for every approach, or four rates
      (south, west, north, east).
    - ``truck_share`` = 0.15: probability that an arrival is a truck.
    - ``turn_shares`` = (0.6, 0.2, 0.2): straight, left, right (normalised).
    - ``car_speed_range`` = (8, 11) [m/s], ``truck_speed_range`` = (6, 8.5) [m/s]: desired
      speeds, uniform.
    - ``warmup`` = 40 [s]: traffic simulated before the ego enters.
    - ``observation_count`` = 15: other agents in the observation.
    - ``followers_respect_ego`` = True: background vehicles behind the ego on its route
      keep a safe gap to it (and do not follow it into the intersection before it has left
      it) even when ``others_yield_to_ego`` is False.
    - ``duration`` = 40 [s]; rendering: the whole map (``scaling`` 2.7 px/m).

    The options of the RL task (``rs_gym/intersection-dense-v1``, :class:`DenseIntersectionEnvV1`,
    sets them; the defaults here keep v0 as it was):

    - ``action_type`` = ``"continuous"``: the acceleration ``Box`` above, or ``"discrete"``:
      :class:`envs.spaces.TargetSpeedAction`, ``Discrete(len(target_speeds))``, action ``k``
      sets the target speed ``target_speeds[k]``, tracked every frame by a speed controller
      (highway-env's gain 1/0.6 s) whose acceleration is clipped to ``acceleration_range``;
      ``env.unwrapped.action_type.speed_bounds()`` is ``(a_max, -a_min, max(target_speeds))``.
      ``policy_frequency`` may then go down to 1 Hz (the continuous action needs >= 5 Hz).
    - ``target_speeds`` = (0, 3, 6, 9, 12) [m/s]: increasing, the highest at least the ego's
      highest initial speed (9 m/s), so that it bounds the ego's speed.
    - ``observation_frame`` = ``"absolute"``: the others' rows as above; ``"relative"``:
      position and velocity minus the ego's; ``"rotated"``: those rotated into the ego's
      heading, and the heading relative to the ego's
      (:class:`envs.spaces.AgentRowsObservation`). The ego's row stays absolute.
    - ``observation_ego_features`` = False: five more columns (:data:`EGO_FEATURES`), filled in
      the ego's row only (0 in the others', so an all-zero row still means absent): the route
      one-hot (straight, left, right), the signed distance along the route to the stop line
      and to the goal, over ``observation_position_scale`` (:meth:`ego_features`).
    - ``observation_turns`` = False: with ``observation_ego_features``, the other rows' route
      columns hold each vehicle's own turn (straight, left, right: :meth:`turn_signals`, what
      its turn signal shows); False: they are 0.
    - ``time_reward`` = 0: weight of the reward term ``time_reward``, the step's duration [s]
      (a cost per second with a negative weight: standing is not free).
    - ``timeout_reward`` = 0: weight of ``timeout_reward``, 1 at the step where the episode
      is truncated at ``duration`` (neither goal nor collision).
    - ``warmup_pool`` = 0: with N > 0 the warm-up is not simulated at every reset: the
      episode starts from one of N warmed-up traffic states (:func:`warm_state`: the traffic
      after ``warmup - warmup_pool_jitter / 2`` seconds from an empty map, each state from
      its own seed, built the first time it is drawn and kept for the process), drawn from
      ``np_random`` and run on for a random whole number of frames in ``[0,
      warmup_pool_jitter)`` with arrivals from ``np_random``: the ego enters after
      ``warmup`` seconds of traffic on average, as without a pool, at the cost of a copy and
      ``warmup_pool_jitter / 2`` seconds of traffic per reset.
    - ``warmup_pool_jitter`` = 5 [s]: see ``warmup_pool`` (at most ``2 * warmup``).
    - ``warmup_pool_seed`` = 0: seeds the pool's states; another seed gives disjoint
      starting states (e.g. for held-out evaluation episodes).

    The action, observation and pool keys take effect at the next ``reset()`` (they define
    the spaces and the start), the reward weights at once, as in v0.

    ``info`` at every step: the keys of :class:`envs.intersection.IntersectionEnv` plus
    ``agents_present`` (other agents on the map) and ``background_collisions`` (pairs of
    background vehicles that collided since reset, warm-up included: always 0).

    ## Version History

    - v0: initial version (highway-env 1.12).
    - v1: the RL task, :class:`DenseIntersectionEnvV1` (v0 unchanged).
    """

    SCENARIOS: ClassVar[dict[str, ScenarioSpec]] = DENSE_SCENARIOS
    #: The episode's scenario name is its ego route (what ``evaluate.py --scenarios`` takes).
    SCENARIO_KEY: ClassVar[str] = "ego_route"

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """Return the default configuration (see the class docstring for every key)."""
        config = super().default_config()
        config.pop("scenario", None)
        config.update(
            {
                "ego_route": "straight",  # "straight", "left" or "right"
                "flow_rate": "medium",  # density name, [veh/h] per approach, or 4 rates
                "truck_share": 0.15,  # probability that an arrival is a truck
                "turn_shares": (0.6, 0.2, 0.2),  # straight, left, right
                "car_speed_range": (8.0, 11.0),  # [m/s] desired speeds of cars
                "truck_speed_range": (6.0, 8.5),  # [m/s] desired speeds of trucks
                "warmup": 40.0,  # [s] traffic simulated before the ego enters
                "observation_count": 15,  # other agents observed (the nearest)
                "followers_respect_ego": True,  # vehicles behind the ego keep a gap to it
                "duration": 40.0,  # [s]
                "scaling": 2.7,  # [px/m] the whole map in 600 px
                "action_type": "continuous",  # or "discrete" (target speeds)
                "target_speeds": (0.0, 3.0, 6.0, 9.0, 12.0),  # [m/s] of the discrete action
                "observation_frame": "absolute",  # others' rows: absolute, relative, rotated
                "observation_ego_features": False,  # route one-hot, stop line and goal distances
                "observation_turns": False,  # the others' turn one-hot in their route columns
                "time_reward": 0.0,  # per second of the step
                "timeout_reward": 0.0,  # once, when the episode is truncated at duration
                "warmup_pool": 0,  # warmed-up states to start from (0: warm up every reset)
                "warmup_pool_jitter": 5.0,  # [s] random extra traffic after a pooled state
                "warmup_pool_seed": 0,  # seed of the pool's traffic run
            }
        )
        return config

    def _validate_scenario(self, config: Mapping[str, Any]) -> ScenarioSpec:
        """Validate the dense keys and return the ego-only spec of ``ego_route``.

        Raises:
            ValueError: Naming the first invalid key.
        """
        name = type(self).__name__
        route = config["ego_route"]
        if not isinstance(route, str) or route not in EGO_ROUTES:
            raise ValueError(f"{name}: unknown ego_route {route!r}; valid: {', '.join(EGO_ROUTES)}")
        flow_spec(config, name)
        warmup = config["warmup"]
        if not (_number(warmup) and 0.0 <= warmup <= 3600.0):
            raise ValueError(f"{name}: warmup must be a number in [0, 3600] [s], got {warmup!r}")
        count = config["observation_count"]
        if not (isinstance(count, (int, np.integer)) and not isinstance(count, bool)):
            raise ValueError(f"{name}: observation_count must be an integer >= 1, got {count!r}")
        if not 1 <= count <= 200:
            raise ValueError(f"{name}: observation_count must be in [1, 200], got {count!r}")
        for key in ("followers_respect_ego", "observation_ego_features", "observation_turns"):
            if not isinstance(config[key], (bool, np.bool_)):
                raise ValueError(f"{name}: {key} must be a bool, got {config[key]!r}")
        self._validate_rl_keys(config)
        spec = DENSE_SCENARIOS[route]
        self._check_agent(spec, spec.ego)
        return spec

    def _validate_rl_keys(self, config: Mapping[str, Any]) -> None:
        """Validate the action, observation frame, reward and warm-up pool keys.

        Raises:
            ValueError: Naming the first invalid key.
        """
        name = type(self).__name__
        action = config["action_type"]
        if not isinstance(action, str) or action not in ACTION_TYPES:
            raise ValueError(
                f"{name}: unknown action_type {action!r}; valid: {', '.join(ACTION_TYPES)}"
            )
        targets = _speeds(config["target_speeds"])
        top_start = EGO_SPEED + EGO_SPEED_RANGE
        if (
            not targets
            or min(targets) < 0.0
            or any(b <= a for a, b in pairwise(targets))
            or not top_start <= targets[-1] <= MAX_SPEED
        ):
            raise ValueError(
                f"{name}: target_speeds must be increasing speeds >= 0 [m/s], the highest in"
                f" [{top_start:g}, {MAX_SPEED:g}] (at least the ego's highest initial speed, so"
                f" that it bounds the ego's speed), got {config['target_speeds']!r}"
            )
        frame = config["observation_frame"]
        if not isinstance(frame, str) or frame not in OBSERVATION_FRAMES:
            raise ValueError(
                f"{name}: unknown observation_frame {frame!r}; valid:"
                f" {', '.join(OBSERVATION_FRAMES)}"
            )
        for key in DENSE_REWARD_TERMS:
            if not _number(config[key]):
                raise ValueError(f"{name}: {key} must be a finite number, got {config[key]!r}")
        pool, seed = config["warmup_pool"], config["warmup_pool_seed"]
        for key, value, high in (("warmup_pool", pool, 10_000), ("warmup_pool_seed", seed, None)):
            integer = isinstance(value, (int, np.integer)) and not isinstance(value, np.bool_)
            if not integer or isinstance(value, bool) or value < 0 or value > (high or value):
                bound = f"in [0, {high}]" if high is not None else ">= 0"
                raise ValueError(f"{name}: {key} must be an integer {bound}, got {value!r}")
        jitter = config["warmup_pool_jitter"]
        if not (_number(jitter) and 0.0 <= jitter <= 600.0):
            raise ValueError(
                f"{name}: warmup_pool_jitter must be a number in [0, 600] [s], got {jitter!r}"
            )
        if pool and _number(config["warmup"]) and jitter > 2 * config["warmup"]:
            raise ValueError(
                f"{name}: warmup_pool_jitter ({jitter} s) must be at most 2 * warmup"
                f" ({config['warmup']} s): the pooled states run warmup - jitter / 2 seconds"
            )

    def _min_policy_frequency(self, config: Mapping[str, Any]) -> int:
        """1 Hz with the discrete action (a controller tracks it every frame), else 5 Hz."""
        return 1 if config.get("action_type") == "discrete" else 5

    def _policy_frequency_hint(self, config: Mapping[str, Any]) -> str:
        if config.get("action_type") == "discrete":
            return ""
        return " with the continuous action (action_type='discrete' allows down to 1 Hz)"

    def _make_network(self) -> RoadNetwork:
        return intersection_network()

    def _observation_rows(self) -> int:
        """Return the observation's row count: the ego's row plus ``observation_count`` rows."""
        return 1 + int(self.config["observation_count"])

    def _make_action_type(self) -> AccelerationAction | TargetSpeedAction:
        """Return the acceleration, or with ``action_type="discrete"`` the target speeds."""
        if self.config["action_type"] == "discrete":
            return TargetSpeedAction(
                self, self.config["target_speeds"], self.config["acceleration_range"]
            )
        return super()._make_action_type()

    def _make_observation_type(self) -> AgentRowsObservation:
        """Return the agent rows in ``observation_frame``, with the ego's features if asked."""
        config = self.config
        extra = bool(config["observation_ego_features"])
        return AgentRowsObservation(
            self,
            n_rows=self._observation_rows(),
            center=config["observation_center"],
            position_scale=config["observation_position_scale"],
            speed_scale=config["observation_speed_scale"],
            flatten=config["observation_flatten"],
            frame=config["observation_frame"],
            ego_feature_names=EGO_FEATURES if extra else (),
            ego_features=self.ego_features if extra else None,
            other_features=self.turn_signals if extra and config["observation_turns"] else None,
        )

    @staticmethod
    def turn_signals(vehicles: Sequence[Any]) -> NDArray[np.float64]:
        """Return every vehicle's turn (straight, left, right) as a one-hot ``(n, 3)``.

        Read off its route, from its entry ``ir{a}`` to its exit ``il{b}`` (approaches
        counted counter-clockwise from the south): ``b - a`` = 2 straight on, 1 left, 3 right.
        What a driver sees of another's intention (its turn signal, its lane); with
        ``observation_turns``, in the other rows' route columns (the ego's row has its own).
        """
        found = np.zeros((len(vehicles), 3))
        column = {2: 0, 1: 1, 3: 2}
        for k, vehicle in enumerate(vehicles):
            nodes = [edge[0] for edge in vehicle.track.route] + [vehicle.track.route[-1][1]]
            entry = next((n for n in nodes if n.startswith("ir")), None)
            exit_ = next((n for n in nodes if n.startswith("il")), None)
            if entry is None or exit_ is None:
                continue
            turn = (int(exit_[2:]) - int(entry[2:])) % 4
            if turn in column:
                found[k, column[turn]] = 1.0
        return found

    def ego_features(self) -> NDArray[np.float64]:
        """Return the ego's extra observation columns (:data:`EGO_FEATURES`), scaled.

        The route one-hot (straight, left, right), then the signed distances along the route
        [m] from the ego's centre to the stop line (where the entry lane ends, 45 m at the
        nominal start; negative once past it) and to the goal, both over
        ``observation_position_scale`` (the observation clips them into ``[-1, 1]``).
        """
        route = self._scenario.name
        ego = self.ego
        scale = float(self.config["observation_position_scale"])
        stop_line = ego.track.lane_starts[1]
        one_hot = [float(route == name) for name in EGO_ROUTES]
        return np.array(
            [*one_hot, (stop_line - ego.s) / scale, (self._scenario.goal - ego.s) / scale]
        )

    # -- scene -----------------------------------------------------------------------------

    def _reset(self) -> None:
        spec = self._scenario
        config = self.config
        tables = flow_tables()
        dt = 1.0 / config["simulation_frequency"]
        road = FlowRoad(
            self._network(),
            tables,
            flow_spec(config),
            dt,
            self.np_random,
            yield_to_ego=bool(config["others_yield_to_ego"]),
            ego_is_leader=bool(config["followers_respect_ego"]),
            neighbour_vehicles_connected_lanes=bool(config["neighbour_vehicles_connected_lanes"]),
        )
        if int(config["warmup_pool"]) > 0:
            road = self._pooled_road(road)
        else:
            for _ in range(round(float(config["warmup"]) / dt)):
                road.act()
                road.step(dt)
        start, speed, _ = self._draw(spec.ego)
        route = tables.routes.index(cast(tuple[str, str, str, str], spec.ego.route))
        ego = self.action_type.vehicle_class(road, tables.tracks[route], start, speed, spec.ego.id)
        if isinstance(self.action_type, TargetSpeedAction) and isinstance(ego, TargetSpeedEgo):
            self.action_type.attach(ego)
        road.insert_ego(ego, CLEAR_BEHIND, CLEAR_AHEAD)
        self.road = road
        self.controlled_vehicles = [ego]
        self._row_ids: tuple[str | None, ...] = (spec.ego.id,)
        self._start_s = ego.s
        self._acceleration = 0.0
        self._jerk = 0.0
        self._progress = 0.0
        self._goal_reached = False
        self._overlay_state = None
        if self.viewer is not None:
            self.viewer.overlay = type(self.viewer.overlay)()

    def _pooled_road(self, fresh: FlowRoad) -> FlowRoad:
        """Return a copy of a pooled warm state, run on for a random part of the jitter.

        The state (:func:`warm_state`, index uniform in ``[0, warmup_pool)``) and the extra
        time (a whole number of frames, uniform in ``[0, warmup_pool_jitter)``) are drawn
        from ``np_random``; the copy draws its later arrivals from ``np_random`` too and
        takes ``fresh``'s switches and road network.
        """
        config = self.config
        dt = fresh.dt
        jitter = float(config["warmup_pool_jitter"])
        index = int(self.np_random.integers(int(config["warmup_pool"])))
        extra = int(self.np_random.integers(max(round(jitter / dt), 1)))
        state = warm_state(
            fresh.flow,
            dt,
            float(config["warmup"]) - jitter / 2,
            int(config["warmup_pool_seed"]),
            index,
        )
        memo = _shared_memo(state)
        memo[id(state.network)] = fresh.network
        memo[id(state.np_random)] = self.np_random
        road = copy.deepcopy(state, memo)
        road.yield_to_ego = fresh.yield_to_ego
        road.ego_is_leader = fresh.ego_is_leader
        road.neighbour_vehicles_connected_lanes = fresh.neighbour_vehicles_connected_lanes
        for _ in range(extra):
            road.act()
            road.step(dt)
        return road

    def _rewards(self, action: Any = None) -> dict[str, float]:
        """Return the base terms plus ``time_reward`` and ``timeout_reward``.

        ``time_reward`` is the step's duration [s] (0 at reset), ``timeout_reward`` 1 at the
        step where the episode is truncated at ``duration`` without goal or collision.
        """
        rewards = super()._rewards(action)
        rewards["time_reward"] = 0.0 if self.time <= 0.0 else 1.0 / self._frequencies[1]
        rewards["timeout_reward"] = float(self._is_truncated() and not self._is_terminated())
        return rewards

    @property
    def flow_road(self) -> FlowRoad:
        """The episode's road: the ego and the background traffic."""
        return cast(FlowRoad, self.road)

    @property
    def ego(self) -> EgoVehicle:
        """The ego vehicle of the episode."""
        return cast(EgoVehicle, self.flow_road.ego)

    def _info(self, obs: NDArray[np.float32], action: Any = None) -> dict[str, Any]:
        info = super()._info(obs, action)
        info["agent_ids"] = self._row_ids
        info["agents_present"] = len(self.flow_road.background)
        info["background_collisions"] = len(self.flow_road.background_collisions)
        return info

    # -- what the filter and the planner see -----------------------------------------------

    def nearest(self, count: int | None = None) -> list[ScriptedCar]:
        """Return the ``count`` (default ``observation_count``) others nearest to the ego.

        Ordered by centre distance to the ego, nearest first (ties: the earlier arrival).
        """
        count = int(self.config["observation_count"]) if count is None else count
        others = self.flow_road.background
        if not others:
            return []
        xy = np.array([v.position for v in others])
        distance = np.hypot(*(xy - self.ego.position).T)
        order = np.argsort(distance, kind="stable")[:count]
        return [others[k] for k in order.tolist()]

    def observed_vehicles(self) -> list[Any]:
        """Return the vehicles of the observation rows: the ego, then the nearest others."""
        vehicles = [self.ego, *self.nearest()]
        rows = 1 + int(self.config["observation_count"])
        ids = tuple(v.agent_id for v in vehicles)
        self._row_ids = ids + (None,) * (rows - len(ids))
        return vehicles

    @property
    # Wider than RouteEnv's on purpose (hence ignore[override]): its rows are the scenario's
    # agents, these the ego and the nearest others, with None for an empty row.
    def agent_ids(self) -> tuple[str | None, ...]:  # type: ignore[override]
        """Agent ids of the observation rows (None for an empty row), as in ``info``."""
        return self._row_ids

    def _overlay_ids(self) -> tuple[str, ...]:
        return (self.ego.agent_id, *(v.agent_id for v in self.flow_road.background))

    def agents(self) -> tuple[Agent, list[Agent]]:
        """Return ``(ego, others)`` with EVERY other agent present (not only the observed).

        The others come in arrival order; the paths are the routes sampled once per process
        (:func:`envs.traffic.flow_tables`); ``acceleration`` is the one applied over the last
        simulation frame.
        """
        others = self.flow_road.background
        return self._dense_agent(self.ego), [self._dense_agent(v) for v in others]

    @staticmethod
    def _dense_agent(vehicle: EgoVehicle | ScriptedCar) -> Agent:
        return Agent(
            vehicle.agent_id,
            vehicle.track.path,
            s=float(vehicle.s),
            speed=max(float(vehicle.speed), 0.0),
            length=float(vehicle.LENGTH),
            width=float(vehicle.WIDTH),
            kind=getattr(vehicle, "KIND", "car"),
            acceleration=float(vehicle.applied_acceleration),
            body_margin=float(getattr(vehicle, "body_margin", 0.0)),  # the ego's slant
        )

    def simplify(self) -> DenseIntersectionEnv:
        """Return a copy of the environment (every agent kept; see :meth:`RouteEnv.simplify`)."""
        return cast(DenseIntersectionEnv, super().simplify())


class DenseIntersectionEnvV1(DenseIntersectionEnv):
    """``rs_gym/intersection-dense-v1``: the dense intersection as a task RL can learn.

    ## Description

    :class:`DenseIntersectionEnv` (same road, traffic, ego routes, goals, collisions and
    ``info``) with defaults chosen for learning (issue 29): standing costs time, the ego's
    route and its distances to the stop line and the goal are observed, the others are seen
    from the ego, the action is a target speed held for one second, and an episode starts
    from a pooled warmed-up traffic state instead of simulating 40 s of traffic at every
    reset. Every default can be changed as in v0 (``config={...}``).

    ## Action Space

    ``Discrete(5)`` (``action_type="discrete"``): target speeds 0, 3, 6, 9, 12 m/s
    (``target_speeds``), highway-env's ``DiscreteMetaAction`` convention with the target
    chosen directly; tracked every simulation frame by a proportional speed controller
    (highway-env's gain 1/0.6 s) whose acceleration is clipped to ``acceleration_range``
    (-6, 3) m/s^2. ``speed_bounds()`` = ``(3, 6, 12)``: what the risk shadowing wrapper
    assumes the ego can do, and a bound the controller never exceeds.

    Decisions: ``policy_frequency`` 1 Hz over ``simulation_frequency`` 20 Hz (v0's traffic
    step, so the background's no-collision rules hold as tested); an episode is at most 40
    decisions (``duration`` 40 s), highway-env's intersection rate (1 Hz).

    ## Observation Space

    ``Box(-1, 1, (16, 12), float32)``: v0's rows (the ego, then its 15 nearest others) with
    ``observation_frame="rotated"`` (the others' position and velocity relative to the
    ego's, in the ego's heading frame, their heading relative to the ego's; the ego's row
    absolute) and ``observation_ego_features=True``: columns ``presence, x, y, vx, vy, cos_h,
    sin_h, route_straight, route_left, route_right, stop_line_distance, goal_distance``, the
    last five in the ego's row only (0 elsewhere; distances along the route over 120 m,
    signed). An all-zero row is an absent (or blanked) agent; ``info["agent_ids"]`` names
    every row's agent. ``observation_flatten`` flattens it to ``(192,)``.

    ## Rewards

    Per step: ``progress_reward`` 1 per unit of progress (1 = start to goal),
    ``arrival_reward`` +1 once at the goal, ``collision_reward`` -5 once, ``time_reward``
    -0.05 per second (-2 for a whole 40 s episode standing, less than a collision so that
    crashing never pays), ``comfort_reward`` 0 (the comfort cost is still reported in
    ``info["rewards"]`` and by the evaluation), ``timeout_reward`` 0 (the clock is not
    observed: a time-out penalty would not be a function of the state). Driving to the goal
    at 9 m/s on an empty road returns about +1.5, standing -2.

    ## Starting State

    As v0 (the ego 45 m before the stop line at 8 m/s, with ``randomize`` shifted by up to
    5 m and 1 m/s; the traffic after 40 s from an empty map, on average), but the traffic
    comes from a pool of 256 warmed-up states (``warmup_pool``): state k is 39 s of traffic
    from an empty map with its own seed (``warmup_pool_seed``, k), built the first time it
    is drawn; each reset copies one drawn from ``np_random`` and runs it on for a random
    0-2 s (``warmup_pool_jitter``, whole frames) with arrivals from ``np_random``, so the ego
    enters after 40 s on average, and ``reset(seed=...)`` reproduces an episode exactly. A
    reset then costs a copy and 1 s of traffic on average instead of 40 s; the vehicles
    present and the queues at the ego's entry match v0's (measured over 100 seeds).
    ``warmup_pool_seed`` = 1 (or any other) gives disjoint starting states, e.g. for
    held-out evaluation.

    ## Episode End

    As v0: terminated at the goal or a collision, truncated at ``duration`` (40 s).

    ## Arguments

    Every key of :class:`DenseIntersectionEnv`; v1's defaults differ in ``action_type``,
    ``policy_frequency``, ``observation_frame``, ``observation_ego_features``,
    ``comfort_reward``, ``time_reward`` and ``warmup_pool``.

    ## Version History

    - v1: initial version of the RL task (issue 29).
    """

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """Return v0's configuration with the RL task's defaults (see the class docstring)."""
        config = super().default_config()
        config.update(
            {
                "action_type": "discrete",  # target speeds, tracked by a speed controller
                "policy_frequency": 1,  # [Hz] one decision per second
                "simulation_frequency": 20,  # [Hz] v0's traffic step
                "observation_frame": "rotated",  # others relative, in the ego's heading
                "observation_ego_features": True,  # route one-hot, stop line, goal
                "comfort_reward": 0.0,  # reported in info["rewards"], not rewarded
                "time_reward": -0.05,  # per second: standing costs
                "timeout_reward": 0.0,
                "warmup_pool": 256,  # warmed-up states (built when first drawn)
                "warmup_pool_jitter": 2.0,  # [s]
            }
        )
        return config
