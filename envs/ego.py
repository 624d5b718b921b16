"""What any policy can do to the ego's speed: one rule for every env the wrapper filters.

:func:`ego_speed_model` reads the env's action type and returns a
:class:`rs_gym.behaviour.BehaviourModel` whose hypotheses bound every motion a sequence of
actions can give the ego along its path within the filter's horizon: its speed-up (and pull-away
from standstill) at the hardest acceleration up to its top speed, its braking at the hardest
deceleration, and constant speed. The fastest of them, full acceleration from the current speed
to the top speed, covers at least as much ground at every time as any other admissible speed
profile, so the ego's reachability area under it contains every position the ego can reach: a
wrapper that filters with it (and never cuts the ego's area at a collision point, see
:func:`rs_gym.multipath.risk_shadowing_hypotheses`'s ``ego_stops``) hides no agent that a
policy, however it drives, can still meet.

The same function serves the rs-gym envs (``rs_gym/intersection-v0`` and the others:
``env.unwrapped.ego_speed_model()``) and the stock highway-env envs (:mod:`envs.stock`):

- an action type with a ``speed_bounds()`` method (the rs-gym ones,
  :meth:`envs.spaces.AccelerationAction.speed_bounds`): its ``(speed_up, braking, top_speed)``;
- highway-env's ``DiscreteMetaAction`` with ``longitudinal`` (``intersection-v0``,
  ``roundabout-v0``, ``highway-v0``, ``merge-v0``): the ego tracks a target speed with
  highway-env's speed controller, acceleration ``KP_A * (target - speed)`` (``KP_A`` = 1/0.6 s),
  and FASTER (SLOWER) sets the target to the one above (below) the target speed *nearest the
  current speed* (``MDPVehicle.act``, ``speed_to_index``), so a target up to one and a half
  steps above the speed (just past halfway to the next target: 6.75 m/s above 2.25 m/s on
  ``intersection-v0``'s 0 / 4.5 / 9 m/s). Between decisions the gap to the target only closes,
  so the ego never speeds up harder than ``KP_A`` times the largest gap FASTER can open at a
  speed between 0 and the highest target, nor brakes harder than ``KP_A`` times the largest
  SLOWER can, and never goes beyond the highest target (``top_speed``): ``intersection-v0``
  11.25 m/s^2 (braking too) up to 9 m/s, ``roundabout-v0`` (0 / 8 / 16) 20 up to 16,
  ``highway-v0`` and ``merge-v0`` (20 / 25 / 30) 41.7 up to 30, braking 12.5: a standstill is
  nearest the lowest target, 20 m/s, so FASTER there sets 25 m/s (their egos stay above 20 m/s
  unless they crash; from 25 m/s the speed-up reaches 30 m/s in 0.12 s, 0.7 m ahead of
  12.5 m/s^2). Every hypothesis starts at the current speed, so the speed-up runs ahead of every
  sequence of actions a policy can send (test: ``tests/test_stock.py``, highway-env's
  ``MDPVehicle`` stepped as its envs step it);
- highway-env's ``ContinuousAction`` (and ``DiscreteAction``) with ``longitudinal``
  (``intersection-v1``): the acceleration is the action, within ``acceleration_range`` (-5 to
  5 m/s^2 by default), up to ``speed_range``'s top or else the vehicle class's ``MAX_SPEED``
  (40 m/s);
- any other action type, or one without longitudinal control: ``fallback`` (the stock adapter
  passes highway-env's IDM limits, :data:`envs.stock.STOCK_BEHAVIOUR`); without one, a
  ``ValueError``: a filter that does not know what the ego can do must not guess.

With ``MultiAgentAction`` the first controlled vehicle's type counts. The model is read from
the action type the env has when it is called (the wrappers call it once, at construction).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from highway_env.envs.common.action import (
    ContinuousAction,
    DiscreteMetaAction,
    MultiAgentAction,
)
from highway_env.vehicle.kinematics import Vehicle
from numpy.typing import NDArray

from rs_gym.behaviour import BehaviourModel

__all__ = ["DEFAULT_HORIZON", "ego_action_type", "ego_speed_model", "speed_model"]

#: [s] The horizon an unbounded speed-up is sized for when none is given (the filter's default).
DEFAULT_HORIZON = 8.0


def ego_action_type(env: gym.Env) -> Any:
    """The env's action type, or with ``MultiAgentAction`` the first controlled vehicle's."""
    action_type = getattr(env.unwrapped, "action_type", None)
    if isinstance(action_type, MultiAgentAction):
        action_type = action_type.agents_action_types[0]
    return action_type


def ego_speed_model(
    env: gym.Env,
    *,
    horizon: float = DEFAULT_HORIZON,
    fallback: BehaviourModel | None = None,
) -> BehaviourModel:
    """Return the ego's speed hypotheses from the env's action type (module docstring).

    Args:
        env: The environment (wrapped or not).
        horizon: The filter's horizon [s]: an ego without a top speed may gain
            ``speed_up * horizon`` within it.
        fallback: The model for an action type that sets no longitudinal acceleration the
            rule knows; None: raise.

    Raises:
        ValueError: If the action type is unknown and no ``fallback`` is given.

    Examples:
        >>> import gymnasium as gym
        >>> import rs_gym
        >>> model = ego_speed_model(gym.make("rs_gym/intersection-v0"))
        >>> model.speed_up, model.brake  # acceleration_range (-6, 3)
        (3.0, 6.0)
    """
    action_type = ego_action_type(env)
    bounds = getattr(action_type, "speed_bounds", None)
    if callable(bounds):
        up, brake, top = bounds()
        return speed_model(up, brake, top, horizon=horizon)
    if isinstance(action_type, DiscreteMetaAction) and action_type.longitudinal:
        targets = np.asarray(action_type.target_speeds, dtype=float)
        vehicle_class = action_type.vehicle_class
        kp_a = float(getattr(vehicle_class, "func", vehicle_class).KP_A)
        up, down = _target_steps(targets)
        return speed_model(kp_a * up, kp_a * down, float(np.max(targets)), horizon=horizon)
    if isinstance(action_type, ContinuousAction) and action_type.longitudinal:
        low, high = (float(x) for x in action_type.acceleration_range)
        if action_type.speed_range:
            top = float(action_type.speed_range[1])
        else:
            vehicle_class = action_type.vehicle_class
            top = float(getattr(vehicle_class, "MAX_SPEED", Vehicle.MAX_SPEED))
        return speed_model(high, -low, top, horizon=horizon)
    if fallback is not None:
        return fallback
    raise ValueError(
        f"cannot bound the ego's motion under the action type {type(action_type).__name__}:"
        " give the action type a speed_bounds() -> (speed_up, braking, top_speed) method, or"
        " pass ego_behaviour= (a rs_gym.behaviour.BehaviourModel) to the wrapper"
    )


def _target_steps(targets: NDArray[np.float64]) -> tuple[float, float]:
    """The largest ``target - speed`` FASTER and ``speed - target`` SLOWER can set [m/s].

    ``MDPVehicle.speed_to_index`` rounds ``(speed - targets[0]) / (targets[-1] - targets[0])``
    times ``n - 1`` to the nearest index (treating the list as uniform); FASTER sets the
    target one index above it, SLOWER one below (clipped to the list). Over speeds from 0 to
    the highest target the gaps peak where the rounding changes index (FASTER: from above,
    SLOWER: from below) and at the range's ends.
    """
    n = targets.size
    if n < 2 or targets[-1] == targets[0]:
        return 0.0, 0.0
    edges = targets[0] + (np.arange(1, n) - 0.5) / (n - 1) * (targets[-1] - targets[0])
    top = float(np.max(targets))
    speeds = np.clip(np.concatenate(([0.0, top], edges)), 0.0, top)
    nearest = np.clip(
        np.round((speeds - targets[0]) / (targets[-1] - targets[0]) * (n - 1)), 0, n - 1
    ).astype(int)
    above = np.concatenate((nearest[:2], np.arange(1, n)))  # at an edge: the index above it
    below = np.concatenate((nearest[:2], np.arange(0, n - 1)))  # ... and just under it
    up = targets[np.minimum(above + 1, n - 1)] - speeds
    down = speeds - targets[np.maximum(below - 1, 0)]
    return max(float(np.max(up)), 0.0), max(float(np.max(down)), 0.0)


def speed_model(
    up: float, brake: float, top: float | None, *, horizon: float = DEFAULT_HORIZON
) -> BehaviourModel:
    """Speed up and pull away at ``up`` up to ``top``, brake at ``brake`` [m/s^2, m/s].

    ``top`` None: no top speed; the speed-up may gain ``up * horizon`` (all it can within the
    horizon).

    Examples:
        >>> model = speed_model(3.0, 6.0, None, horizon=8.0)
        >>> model.speed_gain, model.top_speed
        (24.0, None)
    """
    brake = max(float(brake), 0.0)
    if top is None:
        gain = max(float(up), 0.0) * float(horizon)
        if gain <= BehaviourModel.stopped:
            return BehaviourModel(brake=brake)
        return BehaviourModel(
            pull_away=up, pull_away_speed=gain, brake=brake, speed_up=up, speed_gain=gain
        )
    top = max(float(top), 0.0)
    if up <= 0.0 or top <= BehaviourModel.stopped:  # it cannot speed up (one target speed)
        return BehaviourModel(brake=brake, top_speed=top)
    return BehaviourModel(
        pull_away=up, pull_away_speed=top, brake=brake, speed_up=up, speed_gain=top, top_speed=top
    )
