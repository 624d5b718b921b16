"""Traffic participants: a vehicle on its driving path."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rs_gym._validation import (
    MAX_ARC_LENGTH,
    MAX_SIZE,
    MAX_SPEED,
    check_at_most,
    check_finite,
    check_non_negative,
    check_positive,
)
from rs_gym.path import Path

__all__ = [
    "CAR_LENGTH",
    "CAR_WIDTH",
    "TRUCK_LENGTH",
    "TRUCK_WIDTH",
    "Agent",
    "check_agents",
    "slip_body_margin",
]

CAR_LENGTH = 4.5  # [m]
CAR_WIDTH = 1.8  # [m]
TRUCK_LENGTH = 12.0  # [m]
TRUCK_WIDTH = 2.5  # [m]


@dataclass(frozen=True)
class Agent:
    """A vehicle on its driving path, as the filter and the planner see it.

    The vehicle is a ``length x width`` rectangle centred on ``path.position(s)`` and oriented
    by ``path.heading(s)``; it drives along the path with ``speed``.

    Attributes:
        id: Unique name of the agent (e.g. ``"ego"``, ``"car"``, ``"truck"``).
        path: The agent's driving path.
        s: Arc length of the vehicle's centre along ``path`` [m], ``|s| <= MAX_ARC_LENGTH``
            (1e7 m).
        speed: Speed along the path [m/s], ``0 <= speed <= MAX_SPEED`` (150 m/s).
        length: Vehicle length [m], ``0 < length <= MAX_SIZE`` (100 m).
        width: Vehicle width [m], ``0 < width <= MAX_SIZE`` (100 m).
        kind: Free-form vehicle class, e.g. ``"car"`` or ``"truck"``.
        acceleration: Current acceleration along the path [m/s^2] (0: unknown or steady).
            Only a behaviour model with ``keep_acceleration`` uses it
            (:class:`rs_gym.behaviour.BehaviourModel`); the paper's prediction ignores it.
        body_margin: How far the vehicle's real body may reach beyond its rectangle [m], >= 0
            (0: it drives on rails, as the paper's agents). The filter inflates this agent's
            reachability areas by it (on top of ``ShadowingConfig.margin``), so they hold the
            body wherever the rectangle is; the closest-encounter distances still use the
            rectangle. For a kinematic bicycle whose body turns off its path's direction by a
            slip angle on curves, :func:`slip_body_margin` gives it.

    The bounds (:mod:`rs_gym._validation`) are generous for any real vehicle and keep every
    intermediate of the filter representable.

    Raises:
        ValueError: If a field is NaN/inf, ``speed`` is negative or above ``MAX_SPEED``,
            ``length``/``width`` is not positive or above ``MAX_SIZE``, ``|s|`` is above
            ``MAX_ARC_LENGTH``, ``id`` is empty or ``path`` is not a :class:`Path`.

    Examples:
        >>> road = Path([[0.0, 0.0], [100.0, 0.0]])
        >>> truck = Agent("truck", road, s=20.0, speed=5.0, length=12.0, width=2.5, kind="truck")
        >>> truck.position.tolist()
        [20.0, 0.0]
    """

    id: str
    path: Path
    s: float
    speed: float
    length: float = CAR_LENGTH
    width: float = CAR_WIDTH
    kind: str = "car"
    acceleration: float = 0.0
    body_margin: float = 0.0

    def __post_init__(self) -> None:
        # The common case in one test (an env builds every agent at every step): plain floats,
        # finite, in range; anything else goes through the checks below, which name the field.
        s, speed, length, width, accel, body = (
            self.s,
            self.speed,
            self.length,
            self.width,
            self.acceleration,
            self.body_margin,
        )
        if (
            type(s) is float
            and type(speed) is float
            and type(length) is float
            and type(width) is float
            and type(accel) is float
            and type(body) is float
            and math.isfinite(s + speed + length + width + accel + body)
            and 0.0 <= speed <= MAX_SPEED
            and 0.0 < length <= MAX_SIZE
            and 0.0 < width <= MAX_SIZE
            and 0.0 <= body <= MAX_SIZE
            and -MAX_ARC_LENGTH <= s <= MAX_ARC_LENGTH
            and type(self.id) is str
            and self.id
            and type(self.path) is Path
            and type(self.kind) is str
        ):
            return
        if not isinstance(self.id, str) or not self.id:
            raise ValueError(f"Agent.id must be a non-empty string, got {self.id!r}")
        if not isinstance(self.path, Path):
            raise ValueError(
                f"Agent.path of {self.id!r} must be an rs_gym.Path, got {type(self.path).__name__}"
                " (wrap the points: Path(points))"
            )
        where = f"Agent {self.id!r}"
        s = check_finite(f"{where}: s", self.s)
        check_at_most(f"{where}: |s|", abs(s), MAX_ARC_LENGTH, "m", "MAX_ARC_LENGTH")
        speed = check_non_negative(f"{where}: speed", self.speed)
        length = check_positive(f"{where}: length", self.length)
        width = check_positive(f"{where}: width", self.width)
        object.__setattr__(self, "s", s)
        object.__setattr__(
            self, "speed", check_at_most(f"{where}: speed", speed, MAX_SPEED, "m/s", "MAX_SPEED")
        )
        object.__setattr__(
            self, "length", check_at_most(f"{where}: length", length, MAX_SIZE, "m", "MAX_SIZE")
        )
        object.__setattr__(
            self, "width", check_at_most(f"{where}: width", width, MAX_SIZE, "m", "MAX_SIZE")
        )
        acceleration = check_finite(f"{where}: acceleration", self.acceleration)
        object.__setattr__(self, "acceleration", acceleration)
        body = check_non_negative(f"{where}: body_margin", self.body_margin)
        object.__setattr__(
            self,
            "body_margin",
            check_at_most(f"{where}: body_margin", body, MAX_SIZE, "m", "MAX_SIZE"),
        )
        if not isinstance(self.kind, str):
            raise ValueError(f"{where}: kind must be a string, got {self.kind!r}")

    @property
    def position(self) -> NDArray[np.float64]:
        """Centre position ``(x, y)`` [m]."""
        return self.path.position(self.s)

    @property
    def heading(self) -> float:
        """Heading [rad] of the path at the centre."""
        return float(self.path.heading(self.s))


def check_agents(ego: Agent, others: Sequence[Agent]) -> tuple[Agent, ...]:
    """Validate the ego and the other agents of a scene and return ``others`` as a tuple.

    Args:
        ego: The ego agent.
        others: The other agents.

    Returns:
        ``others`` as a tuple.

    Raises:
        ValueError: If an entry is not an :class:`Agent`, ids are duplicated, or the ego is
            among the others.
    """
    if not isinstance(ego, Agent):
        raise ValueError(f"ego must be an rs_gym.Agent, got {type(ego).__name__}")
    if isinstance(others, (str, bytes, Agent)) or not isinstance(others, Sequence):
        raise ValueError(
            f"others must be a sequence of rs_gym.Agent, got {type(others).__name__}"
            " (pass a list, e.g. [car, truck])"
        )
    others = tuple(others)
    seen = set()
    for k, agent in enumerate(others):
        if not isinstance(agent, Agent):
            raise ValueError(f"others[{k}] must be an rs_gym.Agent, got {type(agent).__name__}")
        if agent.id == ego.id:
            raise ValueError(
                f"others[{k}] has the ego's id {ego.id!r}: the ego must not be among the others"
            )
        if agent.id in seen:
            raise ValueError(f"others: duplicate agent id {agent.id!r}; ids must be unique")
        seen.add(agent.id)
    return others


def slip_body_margin(
    length: float,
    width: float,
    curvature: float,
    *,
    slant_allowance: float = 0.0,
    lateral: float = 0.0,
) -> float:
    """Return how far a kinematic bicycle's body reaches beyond its path-aligned rectangle [m].

    A kinematic bicycle (highway-env's vehicle model, its reference point at the centre) that
    follows a path of curvature ``k`` turns at ``speed * k`` with its velocity ``beta`` off its
    body's heading, ``sin(beta) = k * length / 2``: its body is rotated by
    ``slant = asin(|k| * length / 2)`` against the path's direction (the feedforward of
    :class:`envs.vehicles.EgoVehicle`'s steering), plus ``slant_allowance`` for the
    controller's overshoot and the polyline's heading steps, and its centre may sit
    ``lateral`` off the path. A ``length x width`` rectangle rotated by ``slant`` lies in the
    box ``(l cos + w sin) x (l sin + w cos)`` (``l``, ``w``: half sizes) around its centre, so
    the rectangle inflated by the larger excess of that box (sideways plus ``lateral``) holds
    the body. Take ``curvature`` as the path's largest ``|k|``: the bound then holds on the
    whole path (it is one number per agent, :attr:`Agent.body_margin`).

    Args:
        length: Vehicle length [m].
        width: Vehicle width [m].
        curvature: The largest path curvature [1/m] (its sign is ignored).
        slant_allowance: Extra slant [rad], >= 0.
        lateral: Largest offset of the centre from the path [m], >= 0.

    Returns:
        The margin [m], >= ``lateral``.

    Examples:
        >>> round(slip_body_margin(4.5, 1.8, 1.0 / 9.0), 3)  # a car on a 9 m radius
        0.534
        >>> slip_body_margin(4.5, 1.8, 0.0, lateral=0.2)  # straight: only the offset
        0.2
    """
    slant = math.asin(min(abs(curvature) * 0.5 * length, 1.0)) + slant_allowance
    slant = min(slant, 0.5 * math.pi)
    half_l, half_w = 0.5 * length, 0.5 * width
    cos, sin = math.cos(slant), math.sin(slant)
    along = half_l * cos + half_w * sin - half_l
    across = half_l * sin + half_w * cos - half_w + lateral
    return max(along, across, 0.0)
