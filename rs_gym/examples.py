"""The paper's example scenes built from straight paths, for demos, docs and tests.

These are scenes for the filter alone (one snapshot each, no simulation); the simulated
scenarios live in the ``envs`` package.
"""

from __future__ import annotations

import numpy as np

from rs_gym.agent import TRUCK_LENGTH, TRUCK_WIDTH, Agent
from rs_gym.path import Path

__all__ = [
    "crossing_example",
    "following_example",
    "grid_paths",
    "paper_examples",
    "random_scene",
    "straight_path",
    "truck_example",
    "turning_example",
]


def straight_path(start: tuple[float, float], end: tuple[float, float]) -> Path:
    """Return the straight path from ``start`` to ``end``."""
    return Path(np.array([start, end], dtype=float))


def truck_example(*, truck_passed: bool = False) -> tuple[Agent, list[Agent]]:
    """Return the introduction example (paper Fig. 1): ``(ego, [car, truck])``.

    The ego drives north through the origin at 8 m/s. A fast car (16 m/s) approaches from the
    west on the east-west road. A slow truck (2 m/s) crosses diagonally from the north-west: it
    stands across the car's road now, so the car runs into it long before it could reach the
    ego, and it will cross the ego's path later. Risk shadowing keeps the truck and filters the
    car.

    Args:
        truck_passed: Put the truck 20 m further along its path, beyond the car's road: the car
            and the truck have already passed each other, so nothing blocks the car any more
            and it must be kept.

    Returns:
        The ego and the other agents.
    """
    ego = Agent("ego", straight_path((0.0, -60.0), (0.0, 60.0)), s=30.0, speed=8.0)
    car = Agent("car", straight_path((-80.0, 0.0), (80.0, 0.0)), s=20.0, speed=16.0)
    truck = Agent(
        "truck",
        straight_path((-28.0, 20.0), (28.0, -36.0)),
        s=48.0 if truck_passed else 28.0,
        speed=2.0,
        length=TRUCK_LENGTH,
        width=TRUCK_WIDTH,
        kind="truck",
    )
    return ego, [car, truck]


def following_example(*, middle_speed: float) -> tuple[Agent, list[Agent]]:
    """Return the longitudinal following example: ``(ego, [middle, front])`` on one lane.

    The ego (12 m/s) follows a middle car 25 m ahead, which follows a front car (12 m/s) 25 m
    further ahead. A middle car much slower than the ego (it brakes strongly) stops the ego
    from ever reaching the front car, which is filtered; at similar speeds all three are kept.

    Args:
        middle_speed: Speed of the middle car [m/s].

    Returns:
        The ego and the other agents.
    """
    road = straight_path((0.0, 0.0), (400.0, 0.0))
    ego = Agent("ego", road, s=20.0, speed=12.0)
    middle = Agent("middle", road, s=45.0, speed=middle_speed)
    front = Agent("front", road, s=70.0, speed=12.0)
    return ego, [middle, front]


def crossing_example(*, truck_late: bool = False) -> tuple[Agent, list[Agent]]:
    """Return a crossing scene (paper Fig. 6 and 7, crossing): ``(ego, [car, truck])``.

    Lanes 4 m apart around a crossing at the origin, right-hand traffic. The ego drives east
    (8 m/s) on ``y = -2``. A fast car (12 m/s) comes from the north on ``x = -2``. A slow truck
    (2 m/s) drives west on ``y = +2``, the lane beside the ego's: it crosses the car's lane now,
    so the car runs into it before the car can reach the ego's lane (the car is shadowed); the
    truck itself never comes within ``d_thr`` of the ego's lane (out of reach).

    Args:
        truck_late: Put the truck 18 m further back: the car passes in front of it, nothing
            blocks the car's way to the ego, and the areas overlap (the car is kept).

    Returns:
        The ego and the other agents.
    """
    ego = Agent("ego", straight_path((-60.0, -2.0), (60.0, -2.0)), s=45.0, speed=8.0)
    car = Agent("car", straight_path((-2.0, 60.0), (-2.0, -60.0)), s=35.0, speed=12.0)
    truck = Agent(
        "truck",
        straight_path((60.0, 2.0), (-60.0, 2.0)),
        s=40.0 if truck_late else 58.0,
        speed=2.0,
        length=TRUCK_LENGTH,
        width=TRUCK_WIDTH,
        kind="truck",
    )
    return ego, [car, truck]


def turning_example() -> tuple[Agent, list[Agent]]:
    """Return a turning scene (paper Fig. 6, turning): ``(ego, [car, truck])``.

    The ego (6 m/s) turns left from the south (``x = +2``, northbound) into the west
    (``y = +2``, westbound) on a 13 m arc, across the oncoming lane ``x = -2``. A truck stands
    in the oncoming lane at the stop line (waiting to turn); a fast oncoming car (13 m/s) comes
    up behind it. The car runs into the truck's back before it can reach the ego's arc
    (shadowed); the standing truck's area is its footprint, clear of the ego's (out of reach).

    Returns:
        The ego and the other agents.
    """
    theta = np.linspace(0.0, np.pi / 2, 40)
    arc = np.c_[-11.0 + 13.0 * np.cos(theta), -11.0 + 13.0 * np.sin(theta)]
    ego_path = Path(np.vstack([[[2.0, -60.0]], arc, [[-60.0, 2.0]]]))
    ego = Agent("ego", ego_path, s=40.0, speed=6.0)
    oncoming = straight_path((-2.0, 60.0), (-2.0, -60.0))
    truck = Agent(
        "truck",
        oncoming,
        s=41.0,  # front bumper at y = 13: the stop line, 2 m before the crossing lane
        speed=0.0,
        length=TRUCK_LENGTH,
        width=TRUCK_WIDTH,
        kind="truck",
    )
    car = Agent("car", oncoming, s=20.0, speed=13.0)
    return ego, [car, truck]


def paper_examples() -> dict[str, tuple[bool, tuple[Agent, list[Agent]]]]:
    """Return the paper's reachability examples (Fig. 7): name -> (filter example?, scene).

    Four filter examples, where a third vehicle obstructs the way of another agent, which is
    then filtered (``"shadowed"``), and four non-filter examples, where the areas overlap or
    the agents have already passed each other; two of each are longitudinal following:

    - ``intro``: :func:`truck_example`, the truck stands in the fast car's way;
    - ``crossing``: :func:`crossing_example`, a crossing truck blocks the car;
    - ``following_strong_brake``: the middle car brakes strongly (2 m/s), the ego cannot reach
      the front car;
    - ``following_stopped``: the middle car stands;
    - ``intro_passed``: the truck has already passed the car's road;
    - ``crossing_free``: the truck is still too far back to block the car;
    - ``following_similar``: all three at 12 m/s;
    - ``following_slower_middle``: the middle car slightly slower (11 m/s).
    """
    return {
        "intro": (True, truck_example()),
        "crossing": (True, crossing_example()),
        "following_strong_brake": (True, following_example(middle_speed=2.0)),
        "following_stopped": (True, following_example(middle_speed=0.0)),
        "intro_passed": (False, truck_example(truck_passed=True)),
        "crossing_free": (False, crossing_example(truck_late=True)),
        "following_similar": (False, following_example(middle_speed=12.0)),
        "following_slower_middle": (False, following_example(middle_speed=11.0)),
    }


def grid_paths(blocks: int = 3, spacing: float = 80.0, lane: float = 2.0) -> list[Path]:
    """Return the driving paths of an urban grid: straight roads in both directions and turns.

    The grid has ``blocks + 1`` north-south and east-west two-way roads ``spacing`` apart,
    right-hand traffic with lanes ``lane`` from the road centre. Besides every straight lane,
    it has, at every crossing, a right turn from each approach (a quarter circle, radius
    ``spacing / 10``, sampled every ~0.5 m).

    Args:
        blocks: Number of blocks along each axis.
        spacing: Distance between parallel roads [m].
        lane: Lateral offset of a lane from its road's centre line [m].

    Returns:
        The paths (deterministic order).
    """
    extent = blocks * spacing
    coords = np.arange(blocks + 1) * spacing
    paths = []
    for c in coords:
        paths.append(straight_path((-20.0, c - lane), (extent + 20.0, c - lane)))  # east
        paths.append(straight_path((extent + 20.0, c + lane), (-20.0, c + lane)))  # west
        paths.append(straight_path((c + lane, -20.0), (c + lane, extent + 20.0)))  # north
        paths.append(straight_path((c - lane, extent + 20.0), (c - lane, -20.0)))  # south
    radius = spacing / 10.0
    theta = np.linspace(0.0, np.pi / 2, max(3, int(np.pi / 2 * radius / 0.5)))
    quarter = np.pi / 2 * np.arange(4)
    rotations = [np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]) for a in quarter]
    # A northbound right turn into eastbound, in a local frame: approach, arc, exit.
    approach = np.array([[lane, -spacing / 2], [lane, -lane - radius]])
    arc = np.c_[lane + radius - radius * np.cos(theta), -lane - radius + radius * np.sin(theta)]
    exit_ = np.array([[lane + radius, -lane], [spacing / 2, -lane]])
    local = np.concatenate([approach, arc[1:-1], exit_])
    for cx in coords:
        for cy in coords:
            for rot in rotations:
                paths.append(Path(local @ rot.T + np.array([cx, cy])))
    return paths


def random_scene(
    n: int,
    rng: np.random.Generator,
    *,
    paths: list[Path] | None = None,
    truck_fraction: float = 0.2,
    max_speed: float = 15.0,
) -> tuple[Agent, list[Agent]]:
    """Return a random scene of ``n`` agents (ego + ``n - 1`` others) on an urban grid.

    Every agent drives on a path drawn from ``paths`` (default: :func:`grid_paths`), at a
    uniform position along it and a uniform speed in ``[0, max_speed]``; a ``truck_fraction``
    of the others are trucks. Overlapping start positions are allowed (they are valid input).

    Args:
        n: Number of agents, ego included (>= 1).
        rng: The random generator (the only source of randomness).
        paths: Paths to draw from.
        truck_fraction: Probability that another agent is a truck.
        max_speed: Largest speed [m/s].

    Returns:
        ``(ego, others)``; ids are ``"ego"`` and ``"a1"`` ... ``"a{n-1}"``.
    """
    if n < 1:
        raise ValueError(f"n must be >= 1 (the ego), got {n}")
    paths = grid_paths() if paths is None else paths
    agents = []
    for k in range(n):
        path = paths[int(rng.integers(len(paths)))]
        truck = k > 0 and rng.random() < truck_fraction
        agents.append(
            Agent(
                "ego" if k == 0 else f"a{k}",
                path,
                s=float(rng.uniform(0.0, path.length)),
                speed=float(rng.uniform(0.0, max_speed)),
                length=TRUCK_LENGTH if truck else 4.5,
                width=TRUCK_WIDTH if truck else 1.8,
                kind="truck" if truck else "car",
            )
        )
    return agents[0], agents[1:]
