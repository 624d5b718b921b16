"""Vehicle shapes: footprints at predicted poses and areas swept along a path.

A footprint is the ``length x width`` rectangle centred on a pose and oriented by its heading.
All functions are vectorised: numpy for the corners, shapely 2's array functions for polygons.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from rs_gym.agent import Agent

__all__ = [
    "agent_footprints",
    "footprint_corners",
    "footprint_polygons",
    "half_diagonal",
    "path_bands",
    "separation_lower_bound",
    "swept_areas",
    "swept_footprints",
    "swept_footprints_batch",
]

CURVE_SPACING = 0.5  # [m] spacing of the footprints added to a swept area along a curve
_RAGGED_MIN = 16  # from this many footprints on, build them with shapely.from_ragged_array


def footprint_corners(
    xy: ArrayLike, direction: ArrayLike, length: ArrayLike, width: ArrayLike
) -> NDArray[np.float64]:
    """Return the four corners of oriented rectangles, counter-clockwise, shape ``(..., 4, 2)``.

    Args:
        xy: Centres ``(..., 2)``.
        direction: Unit heading vectors ``(..., 2)``.
        length: Lengths, broadcastable to ``xy.shape[:-1]``.
        width: Widths, broadcastable to ``xy.shape[:-1]``.
    """
    xy = np.asarray(xy, dtype=float)
    fwd = np.asarray(direction, dtype=float) * (0.5 * np.asarray(length, dtype=float))[..., None]
    u = np.asarray(direction, dtype=float)
    left = (
        np.stack([-u[..., 1], u[..., 0]], axis=-1)
        * (0.5 * np.asarray(width, dtype=float))[..., None]
    )
    return np.stack([xy - fwd - left, xy + fwd - left, xy + fwd + left, xy - fwd + left], axis=-2)


def footprint_polygons(
    xy: ArrayLike, direction: ArrayLike, length: ArrayLike, width: ArrayLike
) -> NDArray[np.object_]:
    """Return shapely footprint polygons, an object array of shape ``xy.shape[:-1]``."""
    corners = footprint_corners(xy, direction, length, width)
    count = int(np.prod(corners.shape[:-2]))
    if count < _RAGGED_MIN:
        return shapely.polygons(corners)
    # The same polygons (closed rings of the same coordinates), built faster in bulk.
    rings = np.concatenate([corners, corners[..., :1, :]], axis=-2).reshape(-1, 2)
    offsets = (np.arange(0, 5 * count + 1, 5), np.arange(count + 1))
    polygons = shapely.from_ragged_array(shapely.GeometryType.POLYGON, rings, offsets=offsets)
    return polygons.reshape(corners.shape[:-2])


def half_diagonal(length: ArrayLike, width: ArrayLike) -> NDArray[np.float64]:
    """Return the circumradius of a ``length x width`` rectangle (centre to corner) [m]."""
    return 0.5 * np.hypot(np.asarray(length, dtype=float), np.asarray(width, dtype=float))


def separation_lower_bound(
    xy_a: NDArray[np.float64],
    dir_a: NDArray[np.float64],
    size_a: NDArray[np.float64],
    xy_b: NDArray[np.float64],
    dir_b: NDArray[np.float64],
    size_b: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Return a lower bound on the distance between pairs of footprints, for cheap culling.

    The largest gap between the two rectangles' projections onto their four edge normals
    (the separating axis test): projecting onto a unit axis never increases a distance, so the
    gap is at most the true footprint distance. It is <= 0 when the rectangles overlap.

    Args:
        xy_a: Centres of the first footprints ``(m, 2)``.
        dir_a: Their unit headings ``(m, 2)``.
        size_a: Their ``(length, width)`` ``(m, 2)``.
        xy_b: Centres of the second footprints ``(m, 2)``.
        dir_b: Their unit headings ``(m, 2)``.
        size_b: Their ``(length, width)`` ``(m, 2)``.

    Returns:
        ``(m,)`` lower bounds [m] (negative when the projections overlap on every axis).
    """
    ax, ay = dir_a[:, 0], dir_a[:, 1]  # a's heading; its normal is (-ay, ax)
    bx, by = dir_b[:, 0], dir_b[:, 1]
    dx, dy = xy_b[:, 0] - xy_a[:, 0], xy_b[:, 1] - xy_a[:, 1]
    la, wa = 0.5 * size_a[:, 0], 0.5 * size_a[:, 1]
    lb, wb = 0.5 * size_b[:, 0], 0.5 * size_b[:, 1]
    cos_ab = np.abs(ax * bx + ay * by)  # |heading_a . heading_b| = |normal_a . normal_b|
    sin_ab = np.abs(ax * by - ay * bx)  # |heading_a . normal_b| = |normal_a . heading_b|
    # Gap along each axis: |delta . axis| minus both rectangles' half extents on it.
    along_a = np.abs(dx * ax + dy * ay) - la - lb * cos_ab - wb * sin_ab
    across_a = np.abs(dy * ax - dx * ay) - wa - lb * sin_ab - wb * cos_ab
    along_b = np.abs(dx * bx + dy * by) - lb - la * cos_ab - wa * sin_ab
    across_b = np.abs(dy * bx - dx * by) - wb - la * sin_ab - wa * cos_ab
    return np.maximum(np.maximum(along_a, across_a), np.maximum(along_b, across_b))


def swept_areas(
    agents: Sequence[Agent],
    lo: ArrayLike,
    hi: ArrayLike,
    margin: float = 0.0,
) -> NDArray[np.object_]:
    """Return the areas swept by each agent's footprint while its centre moves over ``[lo, hi]``.

    Each area is the path piece ``[lo - length/2, hi + length/2]`` widened by ``width/2`` on
    each side (flat ends, mitred joins). A ``margin`` > 0 extends the piece by ``margin`` at both
    ends and widens it by ``margin`` more: a superset of the area inflated by ``margin``
    (square instead of rounded corners), so a margin never makes an area smaller.

    Args:
        agents: The agents.
        lo: ``(n,)`` start of each centre interval [m] along the agent's own path.
        hi: ``(n,)`` end of each centre interval [m], ``hi >= lo``.
        margin: Extra safety margin [m], >= 0.

    Returns:
        ``(n,)`` object array of shapely polygons.
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    start = [lo[k] - 0.5 * a.length - margin for k, a in enumerate(agents)]
    end = [hi[k] + 0.5 * a.length + margin for k, a in enumerate(agents)]
    return path_bands(agents, start, end, [0.5 * a.width + margin for a in agents])


def path_bands(
    agents: Sequence[Agent], start: ArrayLike, end: ArrayLike, half_width: ArrayLike
) -> NDArray[np.object_]:
    """Return each agent's path piece ``[start, end]`` widened by ``half_width`` on each side.

    Flat ends, mitred joins (``shapely.buffer``). :func:`swept_areas` is the band of a moving
    footprint; this is the band itself, e.g. the way just ahead of a vehicle.

    Args:
        agents: The agents (their paths).
        start: ``(n,)`` start of each piece [m] along the agent's own path.
        end: ``(n,)`` end of each piece [m], ``end > start``.
        half_width: ``(n,)`` half widths [m], > 0.

    Returns:
        ``(n,)`` object array of shapely polygons.
    """
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    lines = [shapely.LineString(a.path.piece(start[k], end[k])) for k, a in enumerate(agents)]
    half_width = np.asarray(half_width, dtype=float)
    return shapely.buffer(lines, half_width, cap_style="flat", join_style="mitre")


def agent_footprints(agents: Sequence[Agent]) -> NDArray[np.object_]:
    """Return the footprint polygon of every agent where it is now, ``(n,)``."""
    xy = np.array([a.position for a in agents])
    direction = np.array([a.path.direction(a.s) for a in agents])
    return footprint_polygons(
        xy, direction, np.array([a.length for a in agents]), np.array([a.width for a in agents])
    )


def swept_footprints(
    agent: Agent, lo: float, hi: float, margin: float = 0.0, spacing: float = CURVE_SPACING
) -> NDArray[np.object_]:
    """Return the footprints that complete a swept area where the path curves.

    On a curve a rectangle's corners stick out of the band that :func:`swept_areas` builds
    (for a 12 m truck on a 13 m radius turn by about 1.5 m). The area swept by the footprint is
    the band plus the footprints whose centre lies on ``[lo, hi]`` near a turning vertex
    (within half a length of one): they are sampled every ``spacing`` metres and at both ends
    of the interval, each grown by ``margin`` on every side. On a straight stretch the band is
    exact and nothing is returned.

    Args:
        agent: The agent.
        lo: Start of the centre interval [m].
        hi: End of the centre interval [m], ``hi >= lo``.
        margin: Extra safety margin [m], >= 0.
        spacing: Largest distance between sampled centres [m].

    Returns:
        Object array of shapely polygons (empty on straight stretches).
    """
    return swept_footprints_batch([agent], [lo], [hi], margin, spacing)[0]


def _curve_centres(
    agent: Agent, lo: float, hi: float, spacing: float
) -> NDArray[np.float64] | None:
    """Return the centres [m] of :func:`swept_footprints`, or None on a straight stretch."""
    half = 0.5 * agent.length
    span = agent.path.turning_span(lo - half, hi + half)
    if span is None:
        return None
    start, end = max(lo, span[0] - half), min(hi, span[1] + half)
    count = max(2, int(np.ceil((end - start) / spacing)) + 1)
    return np.unique(np.concatenate([np.linspace(start, end, count), [lo, hi]]))


def swept_footprints_batch(
    agents: Sequence[Agent],
    lo: ArrayLike,
    hi: ArrayLike,
    margin: float = 0.0,
    spacing: float = CURVE_SPACING,
) -> list[NDArray[np.object_]]:
    """Return :func:`swept_footprints` of every agent, with one shapely call for all of them.

    The centres, poses and corners are the same numbers as agent by agent (elementwise
    arithmetic), so the polygons are the same.
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    empty = np.empty(0, dtype=object)
    xy, direction, size, counts = [], [], [], []
    for k, agent in enumerate(agents):
        centres = _curve_centres(agent, lo[k], hi[k], spacing)
        count = 0 if centres is None else len(centres)
        counts.append(count)
        if count:
            pos, heading = agent.path.pose(centres)
            xy.append(pos)
            direction.append(heading)
            size.append(
                np.full((count, 2), (agent.length + 2.0 * margin, agent.width + 2.0 * margin))
            )
    if not xy:
        return [empty] * len(agents)
    size_all = np.concatenate(size)
    polygons = footprint_polygons(
        np.concatenate(xy), np.concatenate(direction), size_all[:, 0], size_all[:, 1]
    )
    return [
        polygons[end - count : end] if count else empty
        for count, end in zip(counts, np.cumsum(counts), strict=True)
    ]
