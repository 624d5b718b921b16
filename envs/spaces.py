"""Action and observation types of the environments.

They implement highway-env's ``ActionType`` and ``ObservationType`` interfaces, so that
highway-env's ``AbstractEnv`` machinery drives them: :class:`AccelerationAction` (the ego's
acceleration, a ``Box``), :class:`TargetSpeedAction` (a discrete meta-action: a target speed
tracked by :class:`TargetSpeedEgo`'s bounded speed controller) and
:class:`AgentRowsObservation` (one row per agent).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from itertools import pairwise
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.action import ActionType
from highway_env.envs.common.observation import ObservationType
from numpy.typing import ArrayLike, NDArray

from envs.track import Track
from envs.vehicles import EgoVehicle

if TYPE_CHECKING:
    from highway_env.envs.common.abstract import AbstractEnv
    from highway_env.road.road import Road
    from highway_env.vehicle.kinematics import Vehicle

__all__ = [
    "FEATURES",
    "OBSERVATION_FRAMES",
    "SPEED_GAIN",
    "AccelerationAction",
    "AgentRowsObservation",
    "TargetSpeedAction",
    "TargetSpeedEgo",
]

FEATURES = ("presence", "x", "y", "vx", "vy", "cos_h", "sin_h")
#: Frames of the other agents' rows (:class:`AgentRowsObservation`'s ``frame``).
OBSERVATION_FRAMES = ("absolute", "relative", "rotated")
ObservationFrame = Literal["absolute", "relative", "rotated"]
#: [1/s] Gain of :class:`TargetSpeedEgo`'s speed controller, highway-env's
#: ``ControlledVehicle.KP_A`` (``1 / TAU_ACC``, ``TAU_ACC`` = 0.6 s).
SPEED_GAIN = 1.0 / 0.6


class AccelerationAction(ActionType):
    """The ego's longitudinal acceleration, ``Box(-1, 1, (1,), float32)``.

    The action is mapped piecewise linearly: ``0 -> 0``, ``+1 -> a_max``, ``-1 -> a_min``
    (so that "no action" means "keep the speed" whatever the asymmetric limits).

    Accepted actions (:meth:`check`): one finite real number, as an array of shape ``(1,)``
    (what the space samples), a one-element list, a numpy scalar or a Python ``int``/``float``.
    Anything else raises ``ValueError`` naming the action: NaN or inf, ``None``, an empty or
    longer array, shape ``(1, 1)`` or ``(2, 2)``, strings, booleans, objects. Finite values
    outside ``[-1, 1]`` are clipped to the nearest bound (the command saturates at
    ``a_min``/``a_max``, as stable-baselines3 clips to the ``Box`` before stepping); the first
    one of an episode is reported with a ``UserWarning``, since it usually means an agent
    ignores the bounds. Wrap the env in ``gymnasium.wrappers.ClipAction`` to clip silently.

    Args:
        env: The environment.
        acceleration_range: ``(a_min, a_max)`` [m/s^2], ``a_min < 0 < a_max``.
    """

    def __init__(self, env: AbstractEnv, acceleration_range: Sequence[float]) -> None:
        super().__init__(env)
        self.a_min, self.a_max = (float(a) for a in acceleration_range)

    def space(self) -> spaces.Box:
        """Return ``Box(-1, 1, (1,), float32)``."""
        return spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    @property
    def vehicle_class(self) -> type[EgoVehicle]:
        """The ego's vehicle class."""
        return EgoVehicle

    def check(self, action: Any, *, warn: bool = False) -> float:
        """Validate an action and return its value (not clipped).

        Args:
            action: The action (see the class docstring for what is accepted).
            warn: Warn (once per action type, i.e. per episode) if the value lies outside
                ``[-1, 1]`` and will be clipped.

        Returns:
            The action's value as a float.

        Raises:
            ValueError: If the action is not one finite real number.
        """
        fix = "pass one finite number in [-1, 1], e.g. np.array([0.5], dtype=np.float32)"
        if action is None or isinstance(action, (str, bytes)):
            raise ValueError(f"action must be one number (Box(-1, 1, (1,))), got {action!r}; {fix}")
        try:
            array = np.asarray(action)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action must be one number, got {action!r} ({exc}); {fix}") from None
        if array.dtype.kind not in "iuf":
            raise ValueError(
                f"action must be a real number, got {action!r} (dtype {array.dtype}); {fix}"
            )
        if array.shape not in ((), (1,)):
            raise ValueError(
                f"action must have shape (1,) (or be a scalar), got shape {array.shape}: the"
                f" action is the ego's acceleration only; {fix}"
            )
        value = float(array.reshape(-1)[0])
        if not np.isfinite(value):
            raise ValueError(f"action must be finite, got {action!r}; {fix}")
        if warn and not -1.0 <= value <= 1.0 and not getattr(self, "_warned_clip", False):
            self._warned_clip = True
            warnings.warn(
                f"action {value!r} lies outside the action space [-1, 1] and is clipped to"
                f" {min(max(value, -1.0), 1.0)} (warned once per episode)",
                UserWarning,
                stacklevel=3,
            )
        return value

    def to_acceleration(self, action: ArrayLike) -> float:
        """Map an action to an acceleration [m/s^2] (values outside ``[-1, 1]`` are clipped).

        Raises:
            ValueError: If the action is not one finite real number (see :meth:`check`).
        """
        u = min(max(self.check(action), -1.0), 1.0)
        return u * self.a_max if u >= 0.0 else -u * self.a_min

    def from_acceleration(self, acceleration: float) -> NDArray[np.float32]:
        """Map an acceleration [m/s^2] to the action that commands it (clipped to the limits)."""
        a = float(acceleration)
        u = a / self.a_max if a >= 0.0 else -a / self.a_min
        return np.array([np.clip(u, -1.0, 1.0)], dtype=np.float32)

    def speed_bounds(self) -> tuple[float, float, float | None]:
        """Return what any sequence of actions can do to the ego's speed.

        ``(speed_up, braking, top_speed)``: the hardest acceleration and braking [m/s^2]
        (``a_max``, ``-a_min``) and the speed it never exceeds [m/s] (None: no bound; the
        :class:`envs.vehicles.EgoVehicle` only keeps its speed non-negative). Read by
        :func:`envs.ego.ego_speed_model`, the one rule for the wrapper's ego reach.
        """
        return self.a_max, -self.a_min, None

    def act(self, action: ArrayLike) -> None:
        """Command the acceleration of ``action`` to the ego."""
        self.controlled_vehicle.act({"acceleration": self.to_acceleration(action)})


class TargetSpeedEgo(EgoVehicle):
    """The ego with a bounded speed controller: it tracks a target speed along its route.

    Every simulation frame the acceleration is highway-env's proportional speed control,
    ``gain * (target_speed - speed)`` (``ControlledVehicle.speed_control``, ``gain``
    :data:`SPEED_GAIN` = 1 / 0.6 s), clipped to ``acceleration_range``: the ego never speeds
    up harder than ``a_max`` nor brakes harder than ``-a_min``, and, since ``gain * dt <= 1``,
    never overshoots its target (so it never exceeds the highest target speed once it has
    reached it, nor starts above it: :class:`TargetSpeedAction` checks that). Steering is
    :class:`~envs.vehicles.EgoVehicle`'s. The target is set by :class:`TargetSpeedAction`;
    it starts at the initial speed (the ego keeps its speed until the first decision).

    Args:
        road: The road.
        track: The ego's route.
        s: Initial arc length of the centre along the route [m].
        speed: Initial speed [m/s].
        agent_id: The ego's id.
    """

    def __init__(self, road: Road, track: Track, s: float, speed: float, agent_id: str) -> None:
        super().__init__(road, track, s, speed, agent_id)
        self.target_speed = float(speed)
        self.speed_gain = SPEED_GAIN
        #: [m/s^2] ``(a_min, a_max)``, set by :meth:`TargetSpeedAction.attach`.
        self.acceleration_limits = (-math.inf, math.inf)

    def act(self, action: dict | str | None = None) -> None:
        """Track the target speed (``{"target_speed": v}`` sets a new one) and steer.

        Args:
            action: ``{"target_speed": v}`` [m/s], or None to keep the target.
        """
        if isinstance(action, dict) and "target_speed" in action:
            self.target_speed = float(action["target_speed"])
        super().act({"acceleration": self.control(self.target_speed)})

    def control(self, target_speed: float) -> float:
        """Return the controller's acceleration [m/s^2] toward ``target_speed`` now."""
        low, high = self.acceleration_limits
        return min(max(self.speed_gain * (target_speed - self.speed), low), high)


class TargetSpeedAction(ActionType):
    """A discrete meta-action: ``Discrete(n)``, action ``k`` sets the target speed ``targets[k]``.

    highway-env's ``DiscreteMetaAction`` convention (a decision sets a target speed, held
    until the next decision, tracked by a speed controller), with the targets chosen
    directly (no SLOWER/FASTER steps: every action means the same speed wherever the ego
    is). The ego is a :class:`TargetSpeedEgo`: acceleration ``gain * (target - speed)``
    clipped to ``acceleration_range``, every simulation frame.

    Accepted actions (:meth:`check`): one integer in ``[0, n)``, as a Python or numpy
    integer or an integer array of shape ``()`` or ``(1,)`` (what ``Discrete.sample()`` and
    SB3's DQN give). Anything else raises ``ValueError`` naming the action: floats (also
    integral ones), booleans, out-of-range integers, ``None``, strings, other shapes.

    Args:
        env: The environment.
        target_speeds: The target speeds [m/s], increasing, >= 0.
        acceleration_range: ``(a_min, a_max)`` [m/s^2], ``a_min < 0 < a_max``: the
            controller's limits.
        gain: The controller's gain [1/s] (default :data:`SPEED_GAIN`).

    Raises:
        ValueError: If ``target_speeds`` is empty, not increasing or has a negative or
            non-finite speed.
    """

    def __init__(
        self,
        env: AbstractEnv,
        target_speeds: Sequence[float],
        acceleration_range: Sequence[float],
        gain: float = SPEED_GAIN,
    ) -> None:
        super().__init__(env)
        targets = [float(v) for v in target_speeds]
        if not targets or not all(math.isfinite(v) and v >= 0.0 for v in targets):
            raise ValueError(
                f"target_speeds must be one or more finite speeds >= 0 [m/s], got {target_speeds!r}"
            )
        if any(b <= a for a, b in pairwise(targets)):
            raise ValueError(f"target_speeds must be increasing, got {target_speeds!r}")
        self.target_speeds = tuple(targets)
        self.a_min, self.a_max = (float(a) for a in acceleration_range)
        self.gain = float(gain)

    def space(self) -> spaces.Discrete:
        """Return ``Discrete(len(target_speeds))``."""
        return spaces.Discrete(len(self.target_speeds))

    @property
    def vehicle_class(self) -> type[TargetSpeedEgo]:
        """The ego's vehicle class (the speed controller)."""
        return TargetSpeedEgo

    def check(self, action: Any, *, warn: bool = False) -> int:
        """Validate an action and return its index.

        Args:
            action: The action (see the class docstring for what is accepted).
            warn: Unused (nothing is clipped); the signature of
                :meth:`AccelerationAction.check`.

        Returns:
            The action's index.

        Raises:
            ValueError: If the action is not one integer in ``[0, n)``.
        """
        n = len(self.target_speeds)
        fix = f"pass one integer in [0, {n}) (the index of a target speed {self.target_speeds})"
        if action is None or isinstance(action, (str, bytes, bool, np.bool_)):
            raise ValueError(f"action must be one integer (Discrete({n})), got {action!r}; {fix}")
        try:
            array = np.asarray(action)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action must be one integer, got {action!r} ({exc}); {fix}") from None
        if array.dtype.kind not in "iu":
            raise ValueError(
                f"action must be an integer, got {action!r} (dtype {array.dtype}); {fix}"
            )
        if array.shape not in ((), (1,)):
            raise ValueError(f"action must be one integer, got shape {array.shape}; {fix}")
        index = int(array.reshape(-1)[0])
        if not 0 <= index < n:
            raise ValueError(f"action {index} lies outside Discrete({n}); {fix}")
        return index

    def to_acceleration(self, action: ArrayLike) -> float:
        """Return the acceleration [m/s^2] the action commands now (the controller's output).

        Raises:
            ValueError: If the action is invalid (see :meth:`check`).
        """
        target = self.target_speeds[self.check(action)]
        return self._ego().control(target)

    def from_acceleration(self, acceleration: float) -> NDArray[np.int64]:
        """Return the action whose target is nearest ``speed + acceleration / gain``.

        The target speed at which the controller would command ``acceleration`` now (the
        acceleration clipped to the limits first); ties go to the lower target.
        """
        a = min(max(float(acceleration), self.a_min), self.a_max)
        wanted = self._ego().speed + a / self.gain
        return np.asarray(
            np.argmin(np.abs(np.asarray(self.target_speeds) - wanted)), dtype=np.int64
        )

    def speed_bounds(self) -> tuple[float, float, float | None]:
        """Return what any sequence of actions can do to the ego's speed.

        ``(speed_up, braking, top_speed)``: ``a_max``, ``-a_min`` (the controller's output is
        clipped to them) and the highest target speed (never exceeded: the controller does
        not overshoot, and the env checks that the ego does not start above it). Read by
        :func:`envs.ego.ego_speed_model`, as :meth:`AccelerationAction.speed_bounds`.
        """
        return self.a_max, -self.a_min, self.target_speeds[-1]

    def act(self, action: ArrayLike) -> None:
        """Set the ego's target speed to that of ``action``."""
        self._ego().target_speed = self.target_speeds[self.check(action)]

    def attach(self, ego: TargetSpeedEgo) -> None:
        """Give a new ego this action's controller gain and acceleration limits.

        The env calls it when it builds the ego (before its first frame), so that the bound
        of :meth:`speed_bounds` holds from the start.
        """
        ego.speed_gain = self.gain
        ego.acceleration_limits = (self.a_min, self.a_max)

    def _ego(self) -> TargetSpeedEgo:
        ego = self.controlled_vehicle
        if not isinstance(ego, TargetSpeedEgo):
            raise TypeError(
                f"TargetSpeedAction drives a TargetSpeedEgo, got {type(ego).__name__}: build the"
                " ego from action_type.vehicle_class and attach() it"
            )
        return ego


class AgentRowsObservation(ObservationType):
    """One row per agent, the ego first, then the others in scenario order.

    Columns (:data:`FEATURES`): ``presence`` (1 for a present agent; a wrapper may blank a row
    to all zeros), ``x, y`` (position minus ``center``, over ``position_scale``), ``vx, vy``
    (velocity over ``speed_scale``), ``cos_h, sin_h`` (heading). Every value is clipped into
    ``[-1, 1]``; an all-zero row is a valid observation ("no agent").

    ``frame`` sets the coordinates of the OTHER agents' rows (the ego's row is always the
    absolute one above, so the policy knows where it is):

    - ``"absolute"``: as above;
    - ``"relative"``: ``x, y`` the position minus the ego's (over ``position_scale``),
      ``vx, vy`` the velocity minus the ego's (over ``speed_scale``), the heading absolute
      (highway-env's ``Kinematics`` with ``absolute=False``);
    - ``"rotated"``: the relative position and velocity rotated into the ego's heading
      (``x`` ahead of the ego, ``y`` along ``(-sin h, cos h)``: to the ego's right, since
      highway-env's y axis points down the screen), and the heading relative to the ego's
      (``cos, sin`` of the difference).

    ``ego_features`` appends columns (``ego_feature_names``) that only the ego's row fills:
    the others' are 0, so "an all-zero row means absent" and the presence column 0 still hold
    and a wrapper blanks a row by its agent id as before.

    Args:
        env: The environment (must provide ``observed_vehicles()``).
        n_rows: Number of rows (1 + number of other agents).
        center: ``(x, y)`` [m] subtracted from positions.
        position_scale: [m] positions are divided by it.
        speed_scale: [m/s] velocities are divided by it.
        flatten: Return the rows concatenated into one vector ``(n_rows * columns,)`` (what
            stable-baselines3's MLP policies expect without a warning) instead of
            ``(n_rows, columns)``.
        frame: The others' coordinates: ``"absolute"``, ``"relative"`` or ``"rotated"``.
        ego_feature_names: Names of the extra columns of the ego's row.
        ego_features: Returns their values (already scaled; clipped into ``[-1, 1]`` here);
            needed with ``ego_feature_names``.
        other_features: Optional: returns, for the observed other vehicles (rows 1 to n),
            the values of the first extra columns of their rows, ``(n, k)`` with ``k`` at
            most ``len(ego_feature_names)`` (e.g. their turn, as the ego's route one-hot);
            the rest of their extra columns stay 0.

    Raises:
        ValueError: On an unknown ``frame``, or extra column names without ``ego_features``.
    """

    def __init__(
        self,
        env: AbstractEnv,
        n_rows: int,
        center: Sequence[float],
        position_scale: float,
        speed_scale: float,
        flatten: bool = False,
        frame: ObservationFrame = "absolute",
        ego_feature_names: Sequence[str] = (),
        ego_features: Callable[[], ArrayLike] | None = None,
        other_features: Callable[[Sequence[Vehicle]], ArrayLike] | None = None,
    ) -> None:
        super().__init__(env)
        if frame not in OBSERVATION_FRAMES:
            raise ValueError(
                f"unknown observation frame {frame!r}; valid: {', '.join(OBSERVATION_FRAMES)}"
            )
        if ego_feature_names and ego_features is None:
            raise ValueError("ego_feature_names needs ego_features (the function of their values)")
        self.flatten = bool(flatten)
        self.n_rows = n_rows
        self.cx, self.cy = (float(c) for c in center)
        self.position_scale = float(position_scale)
        self.speed_scale = float(speed_scale)
        self.frame = frame
        self.columns = (*FEATURES, *ego_feature_names)
        self.ego_features = ego_features
        self.other_features = other_features

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of an observation: ``(n_rows, columns)``, or ``(n_rows * columns,)`` flattened."""
        rows = (self.n_rows, len(self.columns))
        return (rows[0] * rows[1],) if self.flatten else rows

    def space(self) -> spaces.Box:
        """Return ``Box(-1, 1, shape, float32)``."""
        return spaces.Box(-1.0, 1.0, shape=self.shape, dtype=np.float32)

    def observe(self) -> NDArray[np.float32]:
        """Return the observation of the current state."""
        vehicles: list[Vehicle] = self.env.observed_vehicles()
        rows = np.zeros((self.n_rows, len(self.columns)), dtype=np.float64)
        for k, v in enumerate(vehicles[: self.n_rows]):
            cos_h, sin_h = np.cos(v.heading), np.sin(v.heading)
            rows[k, : len(FEATURES)] = (
                1.0,
                (v.position[0] - self.cx) / self.position_scale,
                (v.position[1] - self.cy) / self.position_scale,
                v.speed * cos_h / self.speed_scale,
                v.speed * sin_h / self.speed_scale,
                cos_h,
                sin_h,
            )
        if self.frame != "absolute" and len(vehicles) > 1:
            self._to_ego_frame(rows, vehicles[: self.n_rows])
        if self.ego_features is not None and vehicles:
            rows[0, len(FEATURES) :] = self.ego_features()
        others = vehicles[1 : self.n_rows]
        if self.other_features is not None and others:
            values = np.asarray(self.other_features(others), dtype=float)
            rows[1 : 1 + len(others), len(FEATURES) : len(FEATURES) + values.shape[1]] = values
        return np.clip(rows, -1.0, 1.0).astype(np.float32).reshape(self.shape)

    def _to_ego_frame(self, rows: NDArray[np.float64], vehicles: Sequence[Vehicle]) -> None:
        """Rewrite the others' rows (1 to n) relative to the ego (row 0), in place."""
        ego = vehicles[0]
        n = len(vehicles)
        xy = np.array([v.position for v in vehicles[1:]], dtype=float) - np.asarray(ego.position)
        speed = np.array([v.speed for v in vehicles], dtype=float)
        heading = np.array([v.heading for v in vehicles], dtype=float)
        velocity = speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        dv = velocity[1:] - velocity[0]
        if self.frame == "rotated":
            c, s = math.cos(ego.heading), math.sin(ego.heading)
            xy = np.stack([c * xy[:, 0] + s * xy[:, 1], -s * xy[:, 0] + c * xy[:, 1]], axis=1)
            dv = np.stack([c * dv[:, 0] + s * dv[:, 1], -s * dv[:, 0] + c * dv[:, 1]], axis=1)
            rows[1:n, 5] = np.cos(heading[1:] - ego.heading)
            rows[1:n, 6] = np.sin(heading[1:] - ego.heading)
        rows[1:n, 1:3] = xy / self.position_scale
        rows[1:n, 3:5] = dv / self.speed_scale
