"""Road networks of the environments and the sampling of routes into polylines.

The intersection reuses the geometry of highway-env's stock ``intersection-v0`` (nodes
``o{k}`` outer, ``ir{k}`` entry, ``il{k}`` exit; k = 0 south, 1 west, 2 north, 3 east; lanes
4 m wide, 100 m approaches, right turns of radius 9 m, left turns of radius 13 m), built here
without the stock env so that no highway-env class is touched. Coordinates are highway-env's:
x to the right, y DOWN the screen, so "south" is at large y.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

import numpy as np
from highway_env.road.lane import AbstractLane, CircularLane, LineType, StraightLane
from highway_env.road.road import LaneIndex, RoadNetwork
from numpy.typing import NDArray

from rs_gym import Path

__all__ = [
    "APPROACH_LENGTH",
    "LANE_WIDTH",
    "ROUTE_SAMPLING",
    "intersection_network",
    "route_lanes",
    "route_points",
    "straight_network",
]

LANE_WIDTH = 4.0  # [m]
APPROACH_LENGTH = 100.0  # [m] length of every approach and exit lane of the intersection
RIGHT_TURN_RADIUS = LANE_WIDTH + 5.0  # [m]
LEFT_TURN_RADIUS = RIGHT_TURN_RADIUS + LANE_WIDTH  # [m]
SPEED_LIMIT = 15.0  # [m/s] (informative only: the scripted agents use their own speeds)
ROUTE_SAMPLING = 0.5  # [m] spacing of the polyline points sampled along curved lanes


def intersection_network() -> RoadNetwork:
    """Build the four-way intersection (the stock ``intersection-v0`` geometry).

    Returns:
        The road network; routes are node sequences such as ``("o0", "ir0", "il2", "o2")``
        (south to north, straight).
    """
    outer = RIGHT_TURN_RADIUS + LANE_WIDTH / 2
    half = LANE_WIDTH / 2
    net = RoadNetwork()
    n, c, s = LineType.NONE, LineType.CONTINUOUS, LineType.STRIPED
    for corner in range(4):
        angle = np.radians(90 * corner)
        priority = 3 if corner % 2 else 1
        rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        k, right = str(corner), str((corner - 1) % 4)
        left, ahead = str((corner + 1) % 4), str((corner + 2) % 4)
        net.add_lane(
            "o" + k,
            "ir" + k,
            StraightLane(
                rot @ np.array([half, APPROACH_LENGTH + outer]),
                rot @ np.array([half, outer]),
                line_types=[s, c],
                priority=priority,
                speed_limit=SPEED_LIMIT,
            ),
        )
        net.add_lane(
            "ir" + k,
            "il" + right,
            CircularLane(
                rot @ np.array([outer, outer]),
                RIGHT_TURN_RADIUS,
                angle + np.radians(180),
                angle + np.radians(270),
                line_types=[n, c],
                priority=priority,
                speed_limit=SPEED_LIMIT,
            ),
        )
        net.add_lane(
            "ir" + k,
            "il" + left,
            CircularLane(
                rot @ np.array([-LEFT_TURN_RADIUS + half, LEFT_TURN_RADIUS - half]),
                LEFT_TURN_RADIUS,
                angle,
                angle - np.radians(90),
                clockwise=False,
                line_types=[n, n],
                priority=priority - 1,
                speed_limit=SPEED_LIMIT,
            ),
        )
        net.add_lane(
            "ir" + k,
            "il" + ahead,
            StraightLane(
                rot @ np.array([half, outer]),
                rot @ np.array([half, -outer]),
                line_types=[s, n],
                priority=priority,
                speed_limit=SPEED_LIMIT,
            ),
        )
        net.add_lane(
            "il" + right,
            "o" + right,
            StraightLane(
                rot @ np.array([outer, half]),
                rot @ np.array([APPROACH_LENGTH + outer, half]),
                line_types=[n, c],
                priority=priority,
                speed_limit=SPEED_LIMIT,
            ),
        )
    return net


def straight_network(length: float) -> RoadNetwork:
    """Build a one-lane straight road from ``(0, 0)`` to ``(length, 0)``, nodes ``"a"``, ``"b"``.

    Args:
        length: Road length [m].

    Returns:
        The road network; the only route is ``("a", "b")``.
    """
    net = RoadNetwork()
    lines = [LineType.CONTINUOUS_LINE, LineType.CONTINUOUS_LINE]
    net.add_lane(
        "a",
        "b",
        StraightLane([0.0, 0.0], [length, 0.0], line_types=lines, speed_limit=SPEED_LIMIT),
    )
    return net


def _lane(network: RoadNetwork, start: str, end: str) -> AbstractLane:
    try:
        return network.get_lane((start, end, 0))
    except KeyError:
        valid = sorted(f"{a}->{b}" for a, ends in network.graph.items() for b in ends)
        raise ValueError(
            f"route: no lane from {start!r} to {end!r}; valid lanes: {', '.join(valid)}"
        ) from None


def route_points(network: RoadNetwork, route: Sequence[str]) -> NDArray[np.float64]:
    """Sample a route (a sequence of nodes) into polyline points, once per reset.

    Straight lanes contribute their end points, curved lanes a point every
    :data:`ROUTE_SAMPLING` metres (the lane queries of highway-env are scalar-only).

    Args:
        network: The road network.
        route: Node names, at least two, each consecutive pair a lane of ``network``.

    Returns:
        ``(N, 2)`` points along the lane centres (consecutive duplicates are merged by
        :class:`rs_gym.Path`).

    Raises:
        ValueError: If the route has fewer than two nodes or a pair is not a lane.
    """
    if isinstance(route, str) or len(route) < 2:
        raise ValueError(f"route must be a sequence of at least 2 node names, got {route!r}")
    chunks = []
    for start, end in pairwise(route):
        lane = _lane(network, start, end)
        if isinstance(lane, StraightLane):
            s = np.array([0.0, lane.length])
        else:
            s = np.linspace(0.0, lane.length, int(np.ceil(lane.length / ROUTE_SAMPLING)) + 1)
        chunks.append(np.array([lane.position(float(si), 0.0) for si in s]))
    return np.concatenate(chunks)


def route_lanes(
    network: RoadNetwork, route: Sequence[str], path: Path
) -> list[tuple[LaneIndex, AbstractLane, float]]:
    """Return the lanes of a route with the arc length along ``path`` where each begins.

    Args:
        network: The road network.
        route: Node names, as for :func:`route_points`.
        path: The route sampled by :func:`route_points` (its arc length is the reference).

    Returns:
        ``[(lane_index, lane, start), ...]`` in route order, the first ``start`` 0.

    Raises:
        ValueError: If a pair of nodes is not a lane.
    """
    lanes = []
    for k, (start, end) in enumerate(pairwise(route)):
        lane = _lane(network, start, end)
        begin = 0.0 if k == 0 else float(path.project(np.asarray(lane.position(0.0, 0.0))))
        lanes.append(((start, end, 0), lane, begin))
    return lanes
