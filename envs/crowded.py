"""Crowded intersection scenarios: queues on every approach, a car ahead of the ego, one behind.

The paper's scenes hold two other agents. These hold 10, 20 or 40 (``crowded_10``,
``crowded_20``, ``crowded_40``), built by one deterministic function, :func:`crowded_scenario`,
from a fixed slot table (no randomness at build time; ``config["randomize"]`` perturbs the
built spec per reset, as for every scenario):

- the ego drives straight south to north (``o0 -> o2``), 8 m/s from 60 m (its goal is 141 m,
  past the intersection);
- ``ahead``: a car 15 m ahead of the ego in its lane, slower (7 m/s), that turns right
  (south to east) at the intersection, so it leaves the ego's way;
- ``behind``: a car 15 m behind the ego in its lane at 8 m/s (desired 9 m/s);
- queues on the west, north and east approaches and behind ``behind`` on the south one, filled
  round robin (west, north, east, south) from the stop line backwards. Each queue's leader is
  moving at a staggered position and speed (west 92 m / 4 m/s, north 86 m / 5 m/s, east
  80 m / 4.5 m/s, south behind ``behind``), so the scripted conflict-zone priority of
  :mod:`envs.traffic` (arrival order) always has a first vehicle to let through and the traffic
  flows; the vehicles behind a leader start at its speed with IDM-consistent gaps (10 m car to
  car, 14 m next to a truck, centre to centre, see :data:`SPACING`); every fourth queue slot
  (index 2, 6, ...) is a truck. Routes cycle per approach through the movements of
  :data:`MOVEMENTS` (straight, left and right turns, some crossing the ego's way, some not).

Queued vehicles beyond the approach's start (negative arc length) stand on the straight
extension of the route before the map; they drive onto it.

Randomization (``randomize=True``), half ranges: ego start 2 m, speed 0.5 m/s; ``ahead`` and
``behind`` start 2 m, speed 0.5 m/s; queue vehicles start 1.5 m, speed 0.5 m/s (the initial
and the desired speed shift together). Neighbours in a lane keep >= 2 m bumper to bumper
(the tightest: ``behind`` and the first south queue car, 5.5 m nominal).

Observation: the row count is ``1 + len(others)`` of the scenario (41 rows in ``crowded_40``),
set per reset from the spec by :class:`envs.base.RouteEnv` (``AgentRowsObservation(n_rows=...)``);
nothing to configure, but a policy trained on one scenario cannot run on another with a
different count. Every vehicle lies within 111 m + the queue depth of the centre; positions are
clipped to ``[-1, 1]`` at ``observation_position_scale`` (120 m): in ``crowded_40`` the last
queued vehicles (up to about 150 m out) are clipped until they come closer; raise
``observation_position_scale`` to 160 to keep them unclipped.
"""

from __future__ import annotations

from envs.scenarios import AgentSpec, ScenarioSpec

__all__ = [
    "CROWDED_SCENARIOS",
    "CROWDED_SIZES",
    "MOVEMENTS",
    "SPACING",
    "crowded_scenario",
    "intersection_route",
]

CROWDED_SIZES = (10, 20, 40)  # numbers of other agents of the built-in crowded scenarios
SOUTH, WEST, NORTH, EAST = 0, 1, 2, 3
# [m] keyed by the sorted pair of kinds (looked up with tuple(sorted(...)))
SPACING: dict[tuple[str, ...], float] = {
    ("car", "car"): 10.0,
    ("car", "truck"): 14.0,
    ("truck", "truck"): 18.0,
}


def intersection_route(origin: int, destination: int) -> tuple[str, str, str, str]:
    """Return the route from approach ``origin`` to exit ``destination`` (0 S, 1 W, 2 N, 3 E).

    Args:
        origin: Approach index.
        destination: Exit index, not ``origin``.

    Returns:
        The node sequence, e.g. ``("o0", "ir0", "il2", "o2")`` (south to north).

    Raises:
        ValueError: If an index is out of range or both are equal (no U-turns).
    """
    if origin not in range(4) or destination not in range(4) or origin == destination:
        raise ValueError(f"no route from approach {origin!r} to exit {destination!r}")
    return (f"o{origin}", f"ir{origin}", f"il{destination}", f"o{destination}")


def _turn(origin: int, turn: str) -> int:
    return (origin + {"straight": 2, "left": 1, "right": -1}[turn]) % 4


# Movements per approach, cycled over the queue slots (trucks always go straight and never
# come from the north). No left turns and no north-south crossing traffic: in the scripted
# zone priority of envs.traffic, vehicles standing in one conflict zone while yielding at
# another lock each other (and the ego) in a cycle (see the module docstring). The ego drives
# south to north.
MOVEMENTS: dict[int, tuple[str, ...]] = {
    WEST: ("straight", "right"),  # W->E crosses the ego's way, W->S does not
    NORTH: ("right",),  # N->W merges with E->W only
    EAST: ("right", "straight"),  # E->N merges into the ego's exit, E->W crosses its way
    SOUTH: ("straight", "right"),  # behind the ego's follower (S->E leaves the ego's lane)
}
# (leader start [m], queue speed [m/s], desired speed [m/s]) per approach (south: behind
# ``behind``).
_QUEUES: dict[int, tuple[float, float, float]] = {
    WEST: (92.0, 4.0, 8.0),
    NORTH: (86.0, 5.0, 9.0),
    EAST: (80.0, 4.5, 8.0),
    SOUTH: (35.0, 8.0, 9.0),
}
_ORDER = (WEST, NORTH, EAST, SOUTH)
_NAMES = {SOUTH: "s", WEST: "w", NORTH: "n", EAST: "e"}

EGO_START, EGO_SPEED = 60.0, 8.0
GOAL = 141.0


def crowded_scenario(n_others: int, name: str | None = None) -> ScenarioSpec:
    """Build the crowded intersection scenario with ``n_others`` other agents (deterministic).

    Args:
        n_others: Number of other agents, >= 2 (``ahead`` and ``behind``, then queue vehicles
            round robin over the west, north, east and south approaches).
        name: Scenario name (default ``f"crowded_{n_others}"``).

    Returns:
        The spec; ids are ``ahead``, ``behind`` and ``<approach><k>`` (``w0`` the west queue's
        leader, ``n1`` second in the north queue, ...), in that order.

    Raises:
        ValueError: If ``n_others`` < 2.
    """
    if n_others < 2:
        raise ValueError(f"crowded_scenario: n_others must be >= 2, got {n_others!r}")
    ego = AgentSpec(
        "ego",
        intersection_route(SOUTH, NORTH),
        start=EGO_START,
        speed=EGO_SPEED,
        start_range=2.0,
        speed_range=0.5,
    )
    others = [
        AgentSpec(
            "ahead",
            intersection_route(SOUTH, NORTH),
            start=EGO_START + 15.0,
            speed=7.0,
            start_range=2.0,
            speed_range=0.5,
        ),
        AgentSpec(
            "behind",
            intersection_route(SOUTH, NORTH),
            start=EGO_START - 15.0,
            speed=8.0,
            desired_speed=9.0,
            start_range=2.0,
            speed_range=0.5,
        ),
    ]
    counts = dict.fromkeys(_ORDER, 0)
    last: dict[int, tuple[float, str]] = {SOUTH: (EGO_START - 15.0, "car")}
    for slot in range(n_others - 2):
        origin = _ORDER[slot % len(_ORDER)]
        k = counts[origin]
        counts[origin] += 1
        kind = "truck" if k % 4 == 2 and origin != NORTH else "car"
        lead, speed, desired = _QUEUES[origin]
        if origin in last:
            previous, previous_kind = last[origin]
            key = tuple(sorted((kind, previous_kind)))
            start = previous - SPACING[key]
        else:
            start = lead
        if origin == SOUTH and k == 0:
            start = min(start, lead)
        last[origin] = (start, kind)
        movements = MOVEMENTS[origin]
        movement = "straight" if kind == "truck" else movements[k % len(movements)]
        others.append(
            AgentSpec(
                f"{_NAMES[origin]}{k}",
                intersection_route(origin, _turn(origin, movement)),
                start=start,
                speed=speed,
                kind=kind,
                desired_speed=desired,
                start_range=1.5,
                speed_range=0.5,
            )
        )
    return ScenarioSpec(
        name=name or f"crowded_{n_others}",
        description=(
            f"Crowded intersection, {n_others} other agents: the ego crosses south to north"
            " behind a slower car that turns right and ahead of a follower; moving queues on"
            " the west, north and east approaches (cars and trucks, straight and turning)"
            " and behind the follower."
        ),
        ego=ego,
        others=tuple(others),
        goal=GOAL,
    )


#: The built-in crowded scenarios, merged into ``IntersectionEnv.SCENARIOS``.
CROWDED_SCENARIOS: dict[str, ScenarioSpec] = {
    f"crowded_{n}": crowded_scenario(n) for n in CROWDED_SIZES
}
