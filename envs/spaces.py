"""Action and observation types of the environments.

Both implement highway-env's ``ActionType`` and ``ObservationType`` interfaces, so that
highway-env's ``AbstractEnv`` machinery drives them.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.action import ActionType
from highway_env.envs.common.observation import ObservationType
from numpy.typing import ArrayLike, NDArray

from envs.vehicles import EgoVehicle

if TYPE_CHECKING:
    from highway_env.envs.common.abstract import AbstractEnv
    from highway_env.vehicle.kinematics import Vehicle

__all__ = ["FEATURES", "AccelerationAction", "AgentRowsObservation"]

FEATURES = ("presence", "x", "y", "vx", "vy", "cos_h", "sin_h")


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


class AgentRowsObservation(ObservationType):
    """One row per agent, the ego first, then the others in scenario order.

    Columns (:data:`FEATURES`): ``presence`` (1 for a present agent; a wrapper may blank a row
    to all zeros), ``x, y`` (position minus ``center``, over ``position_scale``), ``vx, vy``
    (velocity over ``speed_scale``), ``cos_h, sin_h`` (heading). Every value is clipped into
    ``[-1, 1]``; an all-zero row is a valid observation ("no agent").

    Args:
        env: The environment (must provide ``observed_vehicles()``).
        n_rows: Number of rows (1 + number of other agents).
        center: ``(x, y)`` [m] subtracted from positions.
        position_scale: [m] positions are divided by it.
        speed_scale: [m/s] velocities are divided by it.
        flatten: Return the rows concatenated into one vector ``(n_rows * 7,)`` (what
            stable-baselines3's MLP policies expect without a warning) instead of
            ``(n_rows, 7)``.
    """

    def __init__(
        self,
        env: AbstractEnv,
        n_rows: int,
        center: Sequence[float],
        position_scale: float,
        speed_scale: float,
        flatten: bool = False,
    ) -> None:
        super().__init__(env)
        self.flatten = bool(flatten)
        self.n_rows = n_rows
        self.cx, self.cy = (float(c) for c in center)
        self.position_scale = float(position_scale)
        self.speed_scale = float(speed_scale)

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of an observation: ``(n_rows, 7)``, or ``(n_rows * 7,)`` when flattened."""
        rows = (self.n_rows, len(FEATURES))
        return (rows[0] * rows[1],) if self.flatten else rows

    def space(self) -> spaces.Box:
        """Return ``Box(-1, 1, shape, float32)``."""
        return spaces.Box(-1.0, 1.0, shape=self.shape, dtype=np.float32)

    def observe(self) -> NDArray[np.float32]:
        """Return the observation of the current state."""
        vehicles: list[Vehicle] = self.env.observed_vehicles()
        rows = np.zeros((self.n_rows, len(FEATURES)), dtype=np.float64)
        for k, v in enumerate(vehicles[: self.n_rows]):
            cos_h, sin_h = np.cos(v.heading), np.sin(v.heading)
            rows[k] = (
                1.0,
                (v.position[0] - self.cx) / self.position_scale,
                (v.position[1] - self.cy) / self.position_scale,
                v.speed * cos_h / self.speed_scale,
                v.speed * sin_h / self.speed_scale,
                cos_h,
                sin_h,
            )
        return np.clip(rows, -1.0, 1.0).astype(np.float32).reshape(self.shape)
