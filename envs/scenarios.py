"""Scenarios as data: who drives where, how fast, and what scripted events happen.

A scenario is a :class:`ScenarioSpec`: the ego's and every other agent's :class:`AgentSpec`
(route as a node sequence of the env's road network, start as arc length along that route,
speed, kind, desired speed, scripted events) plus the ego's goal. The built-in scenarios are
the module constants :data:`INTERSECTION_SCENARIOS` and :data:`FOLLOWING_SCENARIOS`; a user
passes their own spec as ``config["scenario"]`` (a :class:`ScenarioSpec` or a mapping with the
same fields, see :func:`scenario_from_mapping`).

Randomization (``config["randomize"]``): each agent's start is shifted by
``U(-start_range, start_range)`` metres and its initial and desired speeds by
``U(-speed_range, speed_range)`` m/s (speeds clipped at 0), drawn from the env's
``np_random`` in spec order (ego first).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

__all__ = [
    "FOLLOWING_SCENARIOS",
    "INTERSECTION_SCENARIOS",
    "KINDS",
    "AgentSpec",
    "ScenarioSpec",
    "ScriptedEvent",
    "resolve_scenario",
    "scenario_from_mapping",
]

KINDS = ("car", "truck")

# Routes of the intersection (node sequences of envs.road.intersection_network()).
SOUTH_NORTH = ("o0", "ir0", "il2", "o2")
NORTH_SOUTH = ("o2", "ir2", "il0", "o0")
WEST_EAST = ("o1", "ir1", "il3", "o3")
EAST_WEST = ("o3", "ir3", "il1", "o1")
SOUTH_WEST = ("o0", "ir0", "il1", "o1")  # left turn
WEST_NORTH = ("o1", "ir1", "il2", "o2")  # left turn
NORTH_EAST = ("o2", "ir2", "il3", "o3")  # left turn
EAST_NORTH = ("o3", "ir3", "il2", "o2")  # right turn
NORTH_WEST = ("o2", "ir2", "il1", "o1")  # right turn
STRAIGHT_ROAD = ("a", "b")  # envs.road.straight_network()


def _finite(where: str, value: Any, *, minimum: float | None = None) -> float:
    if isinstance(value, (str, bytes, bool, np.bool_)):  # float("5") and float(True) work
        raise ValueError(f"{where} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{where} must be finite, got {value!r}")
    if minimum is not None and number < minimum:
        raise ValueError(f"{where} must be >= {minimum}, got {value!r}")
    return number


@dataclass(frozen=True)
class ScriptedEvent:
    """A scripted longitudinal manoeuvre of an agent (e.g. the middle car's strong braking).

    From simulation time ``time`` on, the agent accelerates with ``acceleration`` (still
    braking harder if a leader demands it) until its speed reaches ``until_speed``; from then
    on ``until_speed`` is its desired speed. Events of one agent run one after the other.

    Attributes:
        time: Start time [s] after reset.
        acceleration: Acceleration [m/s^2], negative to brake; not zero.
        until_speed: Speed [m/s] that ends the event and becomes the desired speed.
    """

    time: float
    acceleration: float
    until_speed: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "time", _finite("ScriptedEvent.time", self.time, minimum=0.0))
        acc = _finite("ScriptedEvent.acceleration", self.acceleration)
        if acc == 0.0:
            raise ValueError("ScriptedEvent.acceleration must not be 0")
        object.__setattr__(self, "acceleration", acc)
        object.__setattr__(
            self,
            "until_speed",
            _finite("ScriptedEvent.until_speed", self.until_speed, minimum=0.0),
        )


@dataclass(frozen=True)
class AgentSpec:
    """One agent of a scenario.

    Attributes:
        id: Unique agent id (``"ego"``, ``"car"``, ``"truck"``, ...).
        route: Node names of the env's road network, e.g. ``("o0", "ir0", "il2", "o2")``.
        start: Arc length of the vehicle's centre along the route at reset [m].
        speed: Initial speed [m/s], >= 0.
        kind: ``"car"`` (4.5 m x 1.8 m) or ``"truck"`` (12 m x 2.5 m); the ego is a car.
        desired_speed: IDM desired speed [m/s] of a scripted agent; None: its initial speed.
        events: Scripted events (other agents only).
        start_range: Randomization half-range of ``start`` [m], >= 0.
        speed_range: Randomization half-range of the speeds [m/s], >= 0.
    """

    id: str
    route: tuple[str, ...]
    start: float
    speed: float
    kind: str = "car"
    desired_speed: float | None = None
    events: tuple[ScriptedEvent, ...] = ()
    start_range: float = 0.0
    speed_range: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not self.id:
            raise ValueError(f"AgentSpec.id must be a non-empty string, got {self.id!r}")
        where = f"AgentSpec {self.id!r}"
        if isinstance(self.route, str) or len(tuple(self.route)) < 2:
            raise ValueError(f"{where}: route must be at least 2 node names, got {self.route!r}")
        object.__setattr__(self, "route", tuple(str(node) for node in self.route))
        object.__setattr__(self, "start", _finite(f"{where}: start", self.start))
        object.__setattr__(self, "speed", _finite(f"{where}: speed", self.speed, minimum=0.0))
        if self.kind not in KINDS:
            raise ValueError(f"{where}: unknown kind {self.kind!r}; valid: {', '.join(KINDS)}")
        if self.desired_speed is not None:
            object.__setattr__(
                self,
                "desired_speed",
                _finite(f"{where}: desired_speed", self.desired_speed, minimum=0.0),
            )
        if isinstance(self.events, (str, bytes, Mapping)) or not hasattr(self.events, "__iter__"):
            raise ValueError(
                f"{where}: events must be a list of ScriptedEvent or mappings of its fields"
                f" (time, acceleration, until_speed), got {self.events!r}"
            )
        events = []
        for k, event in enumerate(self.events):
            if isinstance(event, ScriptedEvent):
                events.append(event)
            elif isinstance(event, Mapping):
                try:
                    events.append(ScriptedEvent(**event))
                except TypeError as exc:
                    raise ValueError(f"{where}: events[{k}]: {exc}") from None
            else:
                raise ValueError(
                    f"{where}: events[{k}] must be a ScriptedEvent or a mapping of its fields"
                    f" (time, acceleration, until_speed), got {event!r}"
                )
        object.__setattr__(self, "events", tuple(events))
        for name in ("start_range", "speed_range"):
            value = _finite(f"{where}: {name}", getattr(self, name), minimum=0.0)
            object.__setattr__(self, name, value)


@dataclass(frozen=True)
class ScenarioSpec:
    """A scenario: the ego, the other agents and the ego's goal.

    Attributes:
        name: Scenario name.
        ego: The ego's spec (a car; no events).
        others: The other agents, in observation-row order.
        goal: Arc length along the ego's route at which the ego has arrived [m].
        description: One line for docs and plots.
    """

    name: str
    ego: AgentSpec
    others: tuple[AgentSpec, ...]
    goal: float
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.ego, AgentSpec):
            raise ValueError(f"ScenarioSpec.ego must be an AgentSpec, got {self.ego!r}")
        others = tuple(self.others)
        for k, other in enumerate(others):
            if not isinstance(other, AgentSpec):
                raise ValueError(f"ScenarioSpec.others[{k}] must be an AgentSpec, got {other!r}")
        object.__setattr__(self, "others", others)
        if self.ego.kind != "car":
            raise ValueError(f"ScenarioSpec.ego must be a car, got kind {self.ego.kind!r}")
        if self.ego.events:
            raise ValueError("ScenarioSpec.ego must not have scripted events (the policy drives)")
        ids = [self.ego.id] + [o.id for o in others]
        if len(set(ids)) != len(ids):
            raise ValueError(f"ScenarioSpec {self.name!r}: duplicate agent ids in {ids}")
        goal = _finite(f"ScenarioSpec {self.name!r}: goal", self.goal)
        if goal <= self.ego.start + self.ego.start_range:
            raise ValueError(
                f"ScenarioSpec {self.name!r}: goal ({goal}) must lie ahead of the ego's start"
                f" ({self.ego.start} + start_range {self.ego.start_range})"
            )
        object.__setattr__(self, "goal", goal)

    @property
    def agent_ids(self) -> tuple[str, ...]:
        """Ids in observation-row order, the ego first."""
        return (self.ego.id, *(o.id for o in self.others))


def _agent_from_mapping(data: Any, where: str) -> AgentSpec:
    if isinstance(data, AgentSpec):
        return data
    if not isinstance(data, Mapping):
        raise ValueError(f"{where} must be an AgentSpec or a mapping, got {data!r}")
    valid = {f.name for f in fields(AgentSpec)}
    unknown = sorted(set(data) - valid)
    if unknown:
        raise ValueError(f"{where}: unknown fields {unknown}; valid: {', '.join(sorted(valid))}")
    try:
        return AgentSpec(**data)
    except TypeError as exc:
        raise ValueError(f"{where}: {exc}") from None


def scenario_from_mapping(data: Mapping[str, Any]) -> ScenarioSpec:
    """Build a :class:`ScenarioSpec` from a plain mapping (e.g. loaded from YAML or JSON).

    Args:
        data: ``{"name", "ego", "others", "goal", "description"}``; ``ego`` and every entry of
            ``others`` are :class:`AgentSpec` or mappings of its fields.

    Returns:
        The validated spec.

    Raises:
        ValueError: If a field is unknown or missing, or a value is invalid.

    Examples:
        >>> spec = scenario_from_mapping({
        ...     "name": "solo", "goal": 300.0,
        ...     "ego": {"id": "ego", "route": ["a", "b"], "start": 50.0, "speed": 10.0},
        ...     "others": [{"id": "front", "route": ["a", "b"], "start": 80.0, "speed": 9.0}],
        ... })
        >>> spec.agent_ids
        ('ego', 'front')
    """
    valid = {f.name for f in fields(ScenarioSpec)}
    unknown = sorted(set(data) - valid)
    if unknown:
        raise ValueError(
            f"scenario spec: unknown fields {unknown}; valid: {', '.join(sorted(valid))}"
        )
    missing = sorted({"name", "ego", "others", "goal"} - set(data))
    if missing:
        raise ValueError(f"scenario spec: missing fields {missing}")
    others = data["others"]
    if isinstance(others, (str, bytes, Mapping)):
        raise ValueError("scenario spec: others must be a list of agent specs")
    return ScenarioSpec(
        name=str(data["name"]),
        ego=_agent_from_mapping(data["ego"], "scenario spec: ego"),
        others=tuple(
            _agent_from_mapping(o, f"scenario spec: others[{k}]") for k, o in enumerate(others)
        ),
        goal=data["goal"],
        description=str(data.get("description", "")),
    )


def resolve_scenario(value: Any, builtins: Mapping[str, ScenarioSpec]) -> ScenarioSpec:
    """Turn ``config["scenario"]`` into a :class:`ScenarioSpec`.

    Args:
        value: A built-in scenario name, a :class:`ScenarioSpec` or a mapping of its fields.
        builtins: The env's built-in scenarios by name.

    Returns:
        The scenario spec.

    Raises:
        ValueError: If the name is unknown (the message lists the valid ones) or the spec is
            invalid.
    """
    if isinstance(value, ScenarioSpec):
        return value
    if isinstance(value, str):
        if value not in builtins:
            raise ValueError(f"unknown scenario {value!r}; valid: {', '.join(builtins)}")
        return builtins[value]
    if isinstance(value, Mapping):
        return scenario_from_mapping(value)
    raise ValueError(
        f"config['scenario'] must be a scenario name ({', '.join(builtins)}), a ScenarioSpec"
        f" or a mapping, got {type(value).__name__}"
    )


# Intersection scenarios. Arc lengths along the straight routes: the approach lane ends at
# 100 m, the intersection centre is at 111 m, the crossing lanes (2 m either side of the
# centre) at 109 m and 113 m. Along the left turn (radius 13 m) the arc spans 100 ... 120.4 m,
# along the right turn (radius 9 m) 100 ... 114.1 m.
#
# Each scene is one of the paper's group interactions (Fig. 1, 5, 6): the fast car is held up by
# the truck before it reaches the ego's way (at reset the car's reachability area ends at its
# collision point with the truck, reason "shadowed"), and the truck itself moves toward the
# ego's way, so its reachability area touches the ego's (reason "relevant"): the filter keeps
# the truck and drops the car, a group interaction, not a reach filter. The truck reaches the
# ego's way only after the ego has passed it (but within the 8 s horizon), so the
# risk-shadowing ego, which plans with the truck, keeps its speed, while the baseline, which
# also sees the car at its current speed, changes its behaviour (tests/test_constellations.py).
# That window is narrow. Measured in crossing and following: 1 m more truck start or 0.2 m/s
# more truck speed and the truck makes the ego react (0.5 m/s^2); 1.5 m and 0.3 m/s less and
# the truck is out of reach at reset. truck_obstruction tolerates +-1 m and +0.2 m/s; at
# -0.2 m/s its truck is out of reach at reset.
#
# Randomization (``randomize=True``): ego start +-2 m, speed +-0.5 m/s (+-0.3 in turning: from
# about 5.2 m/s on, the planner's curve term brakes gently in the 13 m turn); car start +-3 m
# (+-4 in truck_obstruction), speed +-1 m/s; truck start +-1 m, speed +-0.2 or +-0.3 m/s. These
# ranges are wider than the nominal window above on purpose: the randomized suites test safety
# and goal rates over nearby scenes, where the truck may be out of reach or make the ego react.
INTERSECTION_SCENARIOS: dict[str, ScenarioSpec] = {
    "truck_obstruction": ScenarioSpec(
        name="truck_obstruction",
        description=(
            "The paper's introduction example (Fig. 1, 5): the ego crosses south to north; a"
            " fast car approaches from the west behind a truck that is already turning left"
            " (west to north, 1.1 m/s) on the intersection space and stands in the car's way;"
            " the truck merges into the ego's exit lane only after the ego has passed, so the"
            " ego can keep its speed and cross first."
        ),
        ego=AgentSpec("ego", SOUTH_NORTH, start=79.0, speed=8.0, start_range=2.0, speed_range=0.5),
        others=(
            AgentSpec("car", WEST_EAST, start=52.0, speed=14.0, start_range=4.0, speed_range=1.0),
            AgentSpec(
                "truck",
                WEST_NORTH,
                start=98.0,
                speed=1.1,
                kind="truck",
                start_range=1.0,
                speed_range=0.2,
            ),
        ),
        goal=141.0,
    ),
    "crossing": ScenarioSpec(
        name="crossing",
        description=(
            "Fig. 6, crossing: the ego crosses west to east; a fast car comes from the south"
            " (the ego's right) behind a truck that turns left (south to west) across the ego's"
            " way, so the car is held up by the truck before it reaches the ego's lane; the"
            " truck reaches the ego's lane only after the ego has crossed."
        ),
        ego=AgentSpec("ego", WEST_EAST, start=75.0, speed=10.0, start_range=2.0, speed_range=0.5),
        others=(
            AgentSpec("car", SOUTH_NORTH, start=55.0, speed=12.0, start_range=3.0, speed_range=1.0),
            AgentSpec(
                "truck",
                SOUTH_WEST,
                start=88.0,
                speed=1.9,
                kind="truck",
                start_range=1.0,
                speed_range=0.3,
            ),
        ),
        goal=141.0,
    ),
    "following": ScenarioSpec(
        name="following",
        description=(
            "Fig. 6, following: the ego drives straight south to north; a fast car from the"
            " east would turn right into the ego's exit lane (and end up in the same lane as"
            " the ego), but it is stuck behind a truck that creeps up to the intersection and"
            " across it (east to west, 2.5 m/s), reaching the ego's lane only after the ego has"
            " passed."
        ),
        ego=AgentSpec("ego", SOUTH_NORTH, start=79.0, speed=8.0, start_range=2.0, speed_range=0.5),
        others=(
            AgentSpec("car", EAST_NORTH, start=46.0, speed=12.5, start_range=3.0, speed_range=1.0),
            AgentSpec(
                "truck",
                EAST_WEST,
                start=84.0,
                speed=2.5,
                kind="truck",
                start_range=1.0,
                speed_range=0.3,
            ),
        ),
        goal=141.0,
    ),
    "turning": ScenarioSpec(
        name="turning",
        description=(
            "Fig. 6, turning: the ego turns left (south to west) across the oncoming lane at"
            " 5 m/s (1.9 m/s^2 lateral in the 13 m turn); the fast oncoming car is stuck behind"
            " a truck that turns right (north to west, 2 m/s) into the ego's exit lane, which it"
            " reaches only after the ego has passed."
        ),
        ego=AgentSpec("ego", SOUTH_WEST, start=89.0, speed=5.0, start_range=2.0, speed_range=0.3),
        others=(
            AgentSpec("car", NORTH_SOUTH, start=40.0, speed=13.0, start_range=3.0, speed_range=1.0),
            AgentSpec(
                "truck",
                NORTH_WEST,
                start=88.0,
                speed=2.0,
                kind="truck",
                start_range=1.0,
                speed_range=0.3,
            ),
        ),
        goal=140.0,
    ),
}

# Following scenarios on the straight road (x = arc length).
FOLLOWING_SCENARIOS: dict[str, ScenarioSpec] = {
    "strong_brake": ScenarioSpec(
        name="strong_brake",
        description=(
            "The ego follows a middle car that follows a front car; at 2 s the middle car brakes"
            " strongly (-6 m/s^2 down to 4 m/s) and accelerates back from 5 s on."
        ),
        ego=AgentSpec(
            "ego", STRAIGHT_ROAD, start=50.0, speed=15.0, start_range=2.0, speed_range=0.5
        ),
        others=(
            AgentSpec(
                "middle",
                STRAIGHT_ROAD,
                start=75.0,
                speed=15.0,
                start_range=2.0,
                speed_range=0.5,
                events=(ScriptedEvent(2.0, -6.0, 4.0), ScriptedEvent(5.0, 1.5, 15.0)),
            ),
            AgentSpec(
                "front", STRAIGHT_ROAD, start=125.0, speed=15.0, start_range=3.0, speed_range=0.5
            ),
        ),
        goal=350.0,
    ),
    "similar_speeds": ScenarioSpec(
        name="similar_speeds",
        description="Ego, middle and front car drive at similar speeds with ample gaps.",
        ego=AgentSpec(
            "ego", STRAIGHT_ROAD, start=50.0, speed=15.0, start_range=2.0, speed_range=0.3
        ),
        others=(
            AgentSpec(
                "middle", STRAIGHT_ROAD, start=75.0, speed=15.5, start_range=2.0, speed_range=0.3
            ),
            AgentSpec(
                "front", STRAIGHT_ROAD, start=115.0, speed=16.0, start_range=3.0, speed_range=0.3
            ),
        ),
        goal=350.0,
    ),
}
