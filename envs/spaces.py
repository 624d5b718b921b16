"""Action and observation types of the environments.

Both implement highway-env's ``ActionType`` and ``ObservationType`` interfaces, so that
highway-env's ``AbstractEnv`` machinery drives them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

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
    (so that "no action" means "keep the speed" whatever the asymmetric limits). Values
    outside ``[-1, 1]`` are clipped.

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

    def to_acceleration(self, action: ArrayLike) -> float:
        """Map an action to an acceleration [m/s^2]."""
        u = float(np.clip(np.asarray(action, dtype=float).reshape(-1)[0], -1.0, 1.0))
        return u * self.a_max if u >= 0.0 else -u * self.a_min

    def from_acceleration(self, acceleration: float) -> NDArray[np.float32]:
        """Map an acceleration [m/s^2] to the action that commands it (clipped to the limits)."""
        a = float(acceleration)
        u = a / self.a_max if a >= 0.0 else -a / self.a_min
        return np.array([np.clip(u, -1.0, 1.0)], dtype=np.float32)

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
