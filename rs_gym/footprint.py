"""Vehicle shapes: footprints at predicted poses and areas swept along a path.

A footprint is the ``length x width`` rectangle centred on a pose and oriented by its heading.
All functions are vectorised: numpy for the corners, shapely 2's array functions for polygons.

Where a result is a polygon (an area to draw, a band to intersect) it is exact shapely geometry.
The filter's hot path measures rectangles in closed form instead
(:func:`rectangle_distances`, :func:`area_rectangles`): the distance between two oriented
rectangles is the smallest distance from a corner of one to the other (a point-to-box distance
in the other's frame) unless they overlap (separating axis test), which agrees with shapely's
distance to rounding (about 1e-15 of the coordinates). Callers that need shapely's exact
numbers use these values only to decide which entries to measure with shapely.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from rs_gym.agent import Agent
from rs_gym.path import Path, registry_rows

__all__ = [
    "AreaRectangles",
    "AreaScan",
    "agent_footprints",
    "area_rectangles",
    "area_scans",
    "band_table",
    "corner_polygons",
    "footprint_corners",
    "footprint_polygons",
    "half_diagonal",
    "path_bands",
    "rectangle_distances",
    "rectangle_gaps",
    "rectangles_of",
    "separation_gaps",
    "separation_lower_bound",
    "swept_areas",
    "swept_footprints",
    "swept_footprints_batch",
]

#: [m] Unused since the curve footprints sit at the turning vertices (:func:`swept_footprints`):
#: the default of the ``spacing`` arguments kept for the callers (it was their sampling step).
CURVE_SPACING = 0.5
_RAGGED_MIN = 16  # from this many footprints on, build them with shapely.from_ragged_array
MITRE_LIMIT = 5.0  # shapely.buffer's default: a mitred join reaches at most this x the width
BUFFER_SLACK = 0.05  # x half width: allowance for GEOS's buffer input simplification (1 %)
_DEGENERATE = 1e-9  # [m] band segments shorter than this have no reliable direction
_LEFT = np.array([-1.0, 1.0])  # (x, y) -> (-y, x) after swapping: the left normal
_FORWARD = np.array([[-1.0], [1.0], [1.0], [-1.0]])  # corner signs along the heading
_SIDEWAYS = np.array([[-1.0], [-1.0], [1.0], [1.0]])  # and along the left normal
SHARP_TURN = 0.5  # cos(60 deg): a band turning more sharply at a vertex is left to shapely
_FEW_VERTICES = 4  # a piece with at most this many inner vertices: its segments in Python
_COLLINEAR = 1e-12  # 1 - cos(theta) below this (theta < 1.4e-6 rad): a join of collinear lanes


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
    u = np.asarray(direction, dtype=float)
    fwd = u * (0.5 * np.asarray(length, dtype=float))[..., None]
    left = u[..., ::-1] * _LEFT * (0.5 * np.asarray(width, dtype=float))[..., None]  # (-uy, ux)
    # Corner k is (xy + sf * fwd) + sl * left: the same numbers as xy - fwd - left etc.
    corners: NDArray[np.float64] = (
        xy[..., None, :] + _FORWARD * fwd[..., None, :] + _SIDEWAYS * left[..., None, :]
    )
    return corners


def footprint_polygons(
    xy: ArrayLike, direction: ArrayLike, length: ArrayLike, width: ArrayLike
) -> NDArray[np.object_]:
    """Return shapely footprint polygons, an object array of shape ``xy.shape[:-1]``."""
    return corner_polygons(footprint_corners(xy, direction, length, width))


def corner_polygons(corners: NDArray[np.float64]) -> NDArray[np.object_]:
    """Return the shapely polygons of ``(..., 4, 2)`` corner rings, shape ``corners.shape[:-2]``."""
    count = math.prod(corners.shape[:-2])
    polygons: NDArray[np.object_]
    if count < _RAGGED_MIN:
        polygons = shapely.polygons(corners)
        return polygons
    # The same polygons (closed rings of the same coordinates), built faster in bulk.
    rings = np.concatenate([corners, corners[..., :1, :]], axis=-2).reshape(-1, 2)
    offsets = (np.arange(0, 5 * count + 1, 5), np.arange(count + 1))
    polygons = shapely.from_ragged_array(shapely.GeometryType.POLYGON, rings, offsets=offsets)
    return polygons.reshape(corners.shape[:-2])


def half_diagonal(length: ArrayLike, width: ArrayLike) -> NDArray[np.float64]:
    """Return the circumradius of a ``length x width`` rectangle (centre to corner) [m]."""
    radius: NDArray[np.float64] = 0.5 * np.hypot(
        np.asarray(length, dtype=float), np.asarray(width, dtype=float)
    )
    return radius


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
    half_a, half_b = 0.5 * np.asarray(size_a, dtype=float), 0.5 * np.asarray(size_b, dtype=float)
    return separation_gaps(
        _complex(xy_a),
        _complex(dir_a),
        half_a[:, 0],
        half_a[:, 1],
        _complex(xy_b),
        _complex(dir_b),
        half_b[:, 0],
        half_b[:, 1],
    )


def rectangle_distances(
    xy_a: NDArray[np.float64],
    dir_a: NDArray[np.float64],
    half_a: NDArray[np.float64],
    xy_b: NDArray[np.float64],
    dir_b: NDArray[np.float64],
    half_b: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Return the Euclidean distances between pairs of oriented rectangles (0 where they meet).

    Closed form, no polygons: two rectangles overlap iff no edge normal separates them (the
    separating axis test); otherwise the closest pair of points has a corner of one of them
    at one end, so the distance is the smallest of the eight corner-to-rectangle distances,
    each a point-to-box distance in the other rectangle's own frame. The value equals
    ``shapely.distance`` between the two polygons up to rounding (a few ulps of the
    coordinates), not bit for bit.

    Args:
        xy_a: Centres of the first rectangles ``(m, 2)``.
        dir_a: Their unit headings ``(m, 2)``.
        half_a: Their half ``(length, width)`` ``(m, 2)``.
        xy_b: Centres of the second rectangles ``(m, 2)``.
        dir_b: Their unit headings ``(m, 2)``.
        half_b: Their half ``(length, width)`` ``(m, 2)``.

    Returns:
        ``(m,)`` distances [m].

    Examples:
        >>> east, north = np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]])
        >>> half = np.array([[2.0, 1.0]])
        >>> rectangle_distances(np.zeros((1, 2)), east, half, np.array([[6.0, 0.0]]), north, half)
        array([3.])
    """
    half_a, half_b = np.asarray(half_a, dtype=float), np.asarray(half_b, dtype=float)
    return rectangle_gaps(
        _complex(xy_a),
        _complex(dir_a),
        half_a[:, 0],
        half_a[:, 1],
        _complex(xy_b),
        _complex(dir_b),
        half_b[:, 0],
        half_b[:, 1],
    )


def _complex(xy: ArrayLike) -> NDArray[np.complex128]:
    """Return ``(..., 2)`` points as complex ``x + iy``, shape ``(...)`` (a view where it can)."""
    return np.ascontiguousarray(xy, dtype=float).view(np.complex128)[..., 0]


def separation_gaps(
    z_a: NDArray[np.complex128],
    u_a: NDArray[np.complex128],
    length_a: NDArray[np.float64],
    width_a: NDArray[np.float64],
    z_b: NDArray[np.complex128],
    u_b: NDArray[np.complex128],
    length_b: NDArray[np.float64],
    width_b: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Return the separating-axis gaps of pairs of rectangles in complex form (the hot path).

    Centres ``z`` and unit headings ``u`` are complex numbers ``x + iy``; ``length`` and
    ``width`` are HALF sizes. Multiplying by ``conj(u)`` rotates into a rectangle's frame, so
    the other's centre and its turn there are one product each. Gap ``<= 0``: the rectangles
    overlap; else it is a lower bound on their distance (:func:`separation_lower_bound`).
    """
    delta = z_b - z_a
    back_a, back_b = u_a.conjugate(), u_b.conjugate()
    turn = u_b * back_a
    cos, sin = np.abs(turn.real), np.abs(turn.imag)
    in_a = delta * back_a  # b's centre in a's frame
    in_b = delta * back_b  # a's centre in b's frame (negated: the gaps take absolute values)
    return np.maximum(
        np.maximum(
            np.abs(in_a.real) - length_a - length_b * cos - width_b * sin,
            np.abs(in_a.imag) - width_a - length_b * sin - width_b * cos,
        ),
        np.maximum(
            np.abs(in_b.real) - length_b - length_a * cos - width_a * sin,
            np.abs(in_b.imag) - width_b - length_a * sin - width_a * cos,
        ),
    )


_SIGNS = np.array([1.0 + 1.0j, 1.0 - 1.0j, -1.0 + 1.0j, -1.0 - 1.0j])  # the corners of a box


def rectangle_gaps(
    z_a: NDArray[np.complex128],
    u_a: NDArray[np.complex128],
    length_a: NDArray[np.float64],
    width_a: NDArray[np.float64],
    z_b: NDArray[np.complex128],
    u_b: NDArray[np.complex128],
    length_b: NDArray[np.float64],
    width_b: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Return :func:`rectangle_distances` in the complex form of :func:`separation_gaps`."""
    delta = z_b - z_a
    back_a, back_b = u_a.conjugate(), u_b.conjugate()
    turn = u_b * back_a
    in_a, in_b = delta * back_a, delta * back_b
    squares: list[NDArray[np.float64]] = []
    for centre, rotate, length, width, box_l, box_w in (
        (in_a, turn, length_b, width_b, length_a, width_a),  # b's corners in a's frame
        (in_b, turn.conjugate(), length_a, width_a, length_b, width_b),
    ):
        corners = centre[:, None] + (
            (length[:, None] * _SIGNS.real + 1j * (width[:, None] * _SIGNS.imag)) * rotate[:, None]
        )
        out_x = np.maximum(np.abs(corners.real) - box_l[:, None], 0.0)
        out_y = np.maximum(np.abs(corners.imag) - box_w[:, None], 0.0)
        squares.append((out_x * out_x + out_y * out_y).min(axis=1))
    least = np.minimum(squares[0], squares[1])
    gap = separation_gaps(z_a, u_a, length_a, width_a, z_b, u_b, length_b, width_b)
    return np.where(gap <= 0.0, 0.0, np.sqrt(least))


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
    (square instead of rounded corners), so a margin never makes an area smaller. An agent's
    :attr:`rs_gym.Agent.body_margin` (how far its real body may reach beyond its rectangle)
    adds to ``margin`` for its own area.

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
    grown = [margin + a.body_margin for a in agents]
    start = [lo[k] - 0.5 * a.length - grown[k] for k, a in enumerate(agents)]
    end = [hi[k] + 0.5 * a.length + grown[k] for k, a in enumerate(agents)]
    return path_bands(agents, start, end, [0.5 * a.width + grown[k] for k, a in enumerate(agents)])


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
    bands: NDArray[np.object_] = shapely.buffer(
        lines, half_width, cap_style="flat", join_style="mitre"
    )
    return bands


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
    (for a 12 m truck on a 13 m radius turn by about 1.5 m). The footprint's heading is the
    heading of its centre's segment: within a segment the body only slides along its own axis,
    and at a vertex its heading jumps by the path's turn there. So the area it sweeps while its
    centre moves over ``[lo, hi]`` is exactly the band plus the footprints at both ends of the
    interval and, at every turning vertex within it, the footprints with the headings of BOTH
    segments that meet there: the slide between two consecutive ones is their convex hull, which
    the two footprints and the band's segment rectangle cover. Each is grown by ``margin`` (plus
    the agent's :attr:`rs_gym.Agent.body_margin`) on every side. Nothing is returned where no
    turning vertex lies within half a length of the interval (the band is exact there).

    Args:
        agent: The agent.
        lo: Start of the centre interval [m].
        hi: End of the centre interval [m], ``hi >= lo``.
        margin: Extra safety margin [m], >= 0.
        spacing: Unused: the footprints sit at the turning vertices, which cover the swept
            area exactly (kept for the callers' signatures; the former sampling interval).

    Returns:
        Object array of shapely polygons (empty on straight stretches): the ends first, then
        each turning vertex's two footprints in path order.
    """
    return swept_footprints_batch([agent], [lo], [hi], margin, spacing)[0]


def _curve_poses(
    agent: Agent, lo: float, hi: float
) -> tuple[NDArray[np.float64], NDArray[np.intp]] | None:
    """Return the arc lengths and segments of :func:`swept_footprints`, or None if straight.

    ``(arc, segment)``: ``lo`` and ``hi`` on their own segments (:meth:`Path.pose`'s), then
    every turning vertex in ``[lo, hi]`` twice, on the segment before and after it.
    """
    path = agent.path
    half = 0.5 * agent.length
    if path.turning_span(lo - half, hi + half) is None:
        return None
    ends = np.array([lo, hi])
    band = _band(path)
    first = bisect.bisect_left(band.turning, lo)
    stop = bisect.bisect_right(band.turning, hi)
    vertices = np.array(band.turning_index[first:stop], dtype=np.intp)
    arc = np.concatenate([ends, np.repeat(path.stations[vertices], 2)])
    segment = np.concatenate(
        [path._segment(ends), np.stack([vertices - 1, vertices], axis=1).ravel()]
    )
    return arc, segment


def swept_footprints_batch(
    agents: Sequence[Agent],
    lo: ArrayLike,
    hi: ArrayLike,
    margin: float = 0.0,
    spacing: float = CURVE_SPACING,
) -> list[NDArray[np.object_]]:
    """Return :func:`swept_footprints` of every agent, with one shapely call for all of them.

    The poses and corners are the same numbers as agent by agent (elementwise arithmetic), so
    the polygons are the same. ``spacing`` is unused (see :func:`swept_footprints`).
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    empty = np.empty(0, dtype=object)
    xy, direction, size, counts = [], [], [], []
    for k, agent in enumerate(agents):
        poses = _curve_poses(agent, float(lo[k]), float(hi[k]))
        if poses is None:
            counts.append(0)
            continue
        arc, segment = poses
        count = len(arc)
        counts.append(count)
        path = agent.path
        unit = path._dirs[segment]
        xy.append(path._points[segment] + (arc - path._stations[segment])[:, None] * unit)
        direction.append(unit)
        grown = margin + agent.body_margin
        size.append(np.full((count, 2), (agent.length + 2.0 * grown, agent.width + 2.0 * grown)))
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


@dataclass(frozen=True)
class AreaRectangles:
    """Rectangles that cover agents' swept areas, for closed-form distance bounds.

    An agent's area (:func:`swept_areas` plus :func:`swept_footprints`) is, up to the slacks
    below, the union of its rectangles: one per segment of its band's path piece (the segment
    widened by the half width, flat ends: shapely's band of a single segment exactly) and its
    curve footprints (exactly). For the distance ``D`` between two agents' areas and ``d``
    between two of their rectangles ``p`` and ``q``:

    - ``D >= min over all pairs of (d - grow_p - grow_q)``: a band reaches beyond its segment
      rectangles only by its mitred joins, ``tan(theta / 2)`` half widths at a turn by
      ``theta`` (a join past the mitre limit is cut within ``MITRE_LIMIT`` half widths of the
      vertex), and by GEOS's buffer input simplification (1 % of the half width, allowed:
      ``BUFFER_SLACK``);
    - ``D <= d + shrink_p + shrink_q`` for any pair: a rectangle lies within its area but for
      ``shrink``: 0 for a footprint and a single-segment band, ``BUFFER_SLACK`` half widths
      for a band along collinear segments, and a whole half width (its centre line, which
      the band contains unless it turns sharply) for a band that turns, where GEOS's joins
      and caps of short segments may leave parts of the segment rectangles out.

    These hold for bands that turn by at most 60 degrees at any vertex (roads sampled along
    their curves; checked against GEOS on random curves, lanes and zigzags in
    ``tests/test_fast_paths.py``); a sharper band is not ``exact``.

    Attributes:
        xy: Rectangle centres ``(k,)`` as complex numbers ``x + iy``.
        direction: Unit headings ``(k,)``, complex.
        length: Half lengths ``(k,)`` [m].
        width: Half widths ``(k,)`` [m].
        radius: Half diagonals ``(k,)`` (centre to corner) [m].
        owner: Index of the agent of every rectangle ``(k,)``.
        grow: How far the agent's area may reach beyond the rectangle ``(k,)`` [m].
        shrink: How much of the rectangle the agent's area may miss ``(k,)`` [m].
        exact: Per agent ``(n,)``, False where a band segment is too short to give its
            direction or the band turns sharply (:attr:`AreaScan.sharp`): the bounds do not
            hold there, measure that agent with shapely.
    """

    xy: NDArray[np.complex128]
    direction: NDArray[np.complex128]
    length: NDArray[np.float64]
    width: NDArray[np.float64]
    radius: NDArray[np.float64]
    owner: NDArray[np.intp]
    grow: NDArray[np.float64]
    shrink: NDArray[np.float64]
    exact: NDArray[np.bool_]


@dataclass(frozen=True)
class _Band:
    """A path's data for :func:`area_scans` and :func:`rectangles_of`.

    Python lists for scalar look-ups, and the segments as rectangles' centres, headings and
    half lengths for slicing.
    """

    stations: list[float]
    x: list[float]
    y: list[float]
    dx: list[float]  # per vertex: its segment's direction (the last vertex: the last segment's)
    dy: list[float]
    turning: list[float]  # arc lengths of the turning vertices (Path.turning_stations)
    turning_index: list[int]  # and their vertex indices
    wedge: list[float]  # per vertex: how far a mitred join there reaches [half widths]
    bends: list[int]  # per vertex: how many non-collinear joins come before it
    sharps: list[int]  # per vertex: how many sharp joins (SHARP_TURN) come before it
    centre: NDArray[np.complex128]  # per segment: the midpoint
    heading: NDArray[np.complex128]  # per segment: the unit direction
    half: NDArray[np.float64]  # per segment: half its length
    # The same per vertex as one (N + 1, 9) array for the compiled kernels: station, x, y, dx,
    # dy, wedge, bends, sharps, turning (1.0 at a turning vertex); the extra last row holds
    # bends and sharps after the last vertex.
    table: NDArray[np.float64]


def _band(path: Path) -> _Band:
    """Return ``path``'s :class:`_Band`, built on first use and kept on the path."""
    band = path.__dict__.get("_band")
    if band is None:
        points, heading = path._complex
        cos, sin = path.joins[:, 0], path.joins[:, 1]
        within = 1.0 + cos >= 2.0 / MITRE_LIMIT**2  # mitre ratio 1 / cos(theta / 2) <= the limit
        wedge = np.where(within, sin / np.where(within, 1.0 + cos, 1.0), MITRE_LIMIT)
        stations, x, y, dx, dy = path.lists
        bends = np.concatenate([[0], np.cumsum(1.0 - cos > _COLLINEAR)]).astype(int)
        sharps = np.concatenate([[0], np.cumsum(cos < SHARP_TURN)]).astype(int)
        count = len(stations)
        table = np.zeros((count + 1, 9))
        table[:count, :5] = np.c_[stations, x, y, dx, dy]
        table[count, :5] = table[count - 1, :5]
        table[:count, 5] = wedge
        table[:, 6], table[:, 7] = bends, sharps
        table[:count, 8] = np.isin(path.stations, path.turning_stations)
        band = _Band(
            stations=stations,
            x=x,
            y=y,
            dx=dx,
            dy=dy,
            turning=path.turning_list,
            turning_index=np.flatnonzero(np.isin(path.stations, path.turning_stations)).tolist(),
            wedge=wedge.tolist(),
            bends=bends.tolist(),
            sharps=sharps.tolist(),
            centre=0.5 * (points[:-1] + points[1:]),
            heading=heading[:-1],
            half=0.5 * np.abs(points[1:] - points[:-1]),
            table=table,
        )
        path.__dict__["_band"] = band
    return band


def area_rectangles(
    agents: Sequence[Agent],
    lo: ArrayLike,
    hi: ArrayLike,
    margin: float = 0.0,
    spacing: float = CURVE_SPACING,
) -> AreaRectangles:
    """Return the rectangles covering every agent's area over ``[lo, hi]`` (see the class).

    The band segments are those of the path piece :func:`swept_areas` buffers and the curve
    footprints those of :func:`swept_footprints_batch` (the same centres, to rounding,
    duplicates kept), so the bounds are about the areas of
    :attr:`rs_gym.ShadowingResult.area_parts`. The per-agent work is scalar Python
    (:func:`area_scans`); a piece's inner segments are slices of its path's segments, built
    once per path, and the curve footprints are placed for all agents in one gather.

    Args:
        agents: The agents.
        lo: ``(n,)`` start of each centre interval [m].
        hi: ``(n,)`` end of each centre interval [m], ``hi >= lo``.
        margin: Extra safety margin [m], >= 0.
        spacing: Unused (see :func:`swept_footprints`).

    Returns:
        The :class:`AreaRectangles`.
    """
    return rectangles_of(agents, area_scans(agents, lo, hi, margin, spacing))


class AreaScan(NamedTuple):
    """One agent's area in a few numbers (:func:`area_scans`), for a cheap cull and its rectangles.

    Attributes:
        tail: The band's path piece starts here (complex ``x + iy``).
        head: And ends here.
        first: Its inner vertices are the path's vertices ``first ... stop - 1``.
        stop: See ``first``.
        grown: Half length of its curve footprints (half the length plus the margin) [m].
        width: Half width of its band and footprints (plus the margin) [m].
        grow: How far the band may reach beyond its segment rectangles [m].
        shrink: How much of its segment rectangles the band may miss [m].
        box: ``(x_min, y_min, x_max, y_max)`` that contains the whole area.
        curve: ``(first, stop, lo, hi)`` of the curve footprints (:func:`swept_footprints`):
            at ``lo`` and ``hi``, and twice at each of the path's turning vertices
            ``_Band.turning_index[first:stop]`` (those in ``[lo, hi]``); or None.
        sharp: The piece turns by more than 60 degrees at a vertex (``SHARP_TURN``), where
            GEOS's buffer leaves even parts of the centre line out: no bounds from its
            rectangles (measure it with shapely).
    """

    tail: complex
    head: complex
    first: int
    stop: int
    grown: float
    width: float
    grow: float
    shrink: float
    box: tuple[float, float, float, float]
    curve: tuple[int, int, float, float] | None
    sharp: bool


def area_scans(
    agents: Sequence[Agent],
    lo: ArrayLike,
    hi: ArrayLike,
    margin: float = 0.0,
    spacing: float = CURVE_SPACING,
) -> list[AreaScan]:
    """Return every agent's :class:`AreaScan` over ``[lo, hi]``: scalar Python, no numpy calls.

    The box holds the band (a single segment's rectangle exactly; else the piece's vertices
    padded by how far the mitred joins and the buffer slack reach) and the curve footprints
    (centres on the piece, padded by their half diagonal). ``spacing`` is unused (see
    :func:`swept_footprints`); each agent's :attr:`rs_gym.Agent.body_margin` adds to ``margin``.
    """
    scans = []
    bisect_left, bisect_right, hypot = bisect.bisect_left, bisect.bisect_right, math.hypot
    for agent, low, high in zip(
        agents,
        np.asarray(lo, dtype=float).tolist(),
        np.asarray(hi, dtype=float).tolist(),
        strict=True,
    ):
        band = agent.path.__dict__.get("_band") or _band(agent.path)
        stations, px, py, dx, dy = band.stations, band.x, band.y, band.dx, band.dy
        half = 0.5 * agent.length
        extra = margin + agent.body_margin
        grown = half + extra
        width = 0.5 * agent.width + extra
        start, end = low - grown, high + grown
        top = len(stations) - 2  # the last segment
        i = bisect_right(stations, start)  # the piece's inner vertices: i ... stop - 1
        stop = bisect_left(stations, end)
        g = i - 1 if 0 < i <= top else (0 if i <= 0 else top)  # the segment of `start`
        off = start - stations[g]  # (as Path.position)
        ax, ay = px[g] + off * dx[g], py[g] + off * dy[g]
        g = bisect_right(stations, end) - 1
        g = g if 0 <= g <= top else (0 if g < 0 else top)
        off = end - stations[g]
        bx, by = px[g] + off * dx[g], py[g] + off * dy[g]
        sharp = False
        if stop <= i:  # one segment: the band is exactly this rectangle
            grow = shrink = 0.0
            ux, uy = bx - ax, by - ay
            norm = hypot(ux, uy)
            ox, oy = (
                (width * abs(uy) / norm, width * abs(ux) / norm) if norm > 0.0 else (width, width)
            )
            x0, x1 = (ax, bx) if ax < bx else (bx, ax)
            y0, y1 = (ay, by) if ay < by else (by, ay)
        else:  # its vertices, and how far the joins reach out of them
            reach = max(band.wedge[i:stop])
            grow = width * (reach + BUFFER_SLACK)
            straight = band.bends[stop] == band.bends[i]
            shrink = width * (BUFFER_SLACK if straight else 1.0)
            sharp = band.sharps[stop] != band.sharps[i]
            xs, ys = px[i:stop], py[i:stop]
            x0, x1 = min(ax, bx, min(xs)), max(ax, bx, max(xs))
            y0, y1 = min(ay, by, min(ys)), max(ay, by, max(ys))
            ox = oy = width + grow
        curve = None
        turning = band.turning  # curve footprints, as _curve_poses
        if turning and bisect_right(turning, high + half) > bisect_left(turning, low - half):
            curve = (bisect_left(turning, low), bisect_right(turning, high), low, high)
            pad = 0.5 * hypot(agent.length + 2.0 * extra, agent.width + 2.0 * extra)
            ox, oy = max(ox, pad), max(oy, pad)  # footprints centred on the piece
        scans.append(
            AreaScan(
                complex(ax, ay),
                complex(bx, by),
                i,
                stop,
                grown,
                width,
                grow,
                shrink,
                (x0 - ox, y0 - oy, x1 + ox, y1 + oy),
                curve,
                sharp,
            )
        )
    return scans


def band_table(
    agents: Sequence[Agent], lo: NDArray[np.float64], hi: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return the inputs of :func:`rs_gym._kernels.areas_near`: the agents and their paths' bands.

    ``(agents, band)``: per agent ``lo``, ``hi``, length, width, its path's first row in
    ``band``, vertex count and :attr:`rs_gym.Agent.body_margin`; and the paths' :class:`_Band`
    tables laid end to end (each path once).
    """
    tables: list[NDArray[np.float64]] = []
    first: dict[int, tuple[int, int]] = {}  # id(path): (first row, vertex count)
    rows, total = [], 0
    for agent, low, high in zip(agents, lo.tolist(), hi.tolist(), strict=True):
        path = agent.path
        place = first.get(id(path))
        if place is None:
            table = _band(path).table
            place = first[id(path)] = (total, len(table) - 1)
            tables.append(table)
            total += len(table)
        rows.append((low, high, agent.length, agent.width, *place, agent.body_margin))
    return np.array(rows, dtype=float), np.concatenate(tables)


def rectangles_of(agents: Sequence[Agent], scans: Sequence[AreaScan]) -> AreaRectangles:
    """Return the :class:`AreaRectangles` of ``agents`` from their :func:`area_scans`."""
    n = len(agents)
    # Rectangles from Python numbers: (centre, heading, half length, half width, owner, grow,
    # shrink); and slices of the paths' segments with their owner's half width, grow, shrink.
    single: list[tuple[complex, complex, float, float, int, float, float]] = []
    inner_centre, inner_heading, inner_half = [], [], []
    inner_info: list[tuple[float, int, int, float, float]] = []  # width, owner, count, grow, shrink
    arcs, rows, row_paths = [], [], []
    curve_info: list[tuple[float, float, int, int]] = []  # half length, width, owner, count
    exact = np.ones(n, dtype=bool)
    for k, (agent, scan) in enumerate(zip(agents, scans, strict=True)):
        path = agent.path
        tail, head, i, stop, grown, width, grow, shrink, _, curve, sharp = scan
        if sharp:
            exact[k] = False
        if stop <= i:  # one segment: the band is exactly its rectangle
            pieces: list[tuple[complex, complex]] = [(tail, head)]
        elif stop - i <= _FEW_VERTICES:  # a few segments: as Python numbers too
            band = _band(path)
            corners = [tail, *map(complex, band.x[i:stop], band.y[i:stop]), head]
            pieces = list(itertools.pairwise(corners))
        else:
            band = _band(path)
            first, last = complex(band.x[i], band.y[i]), complex(band.x[stop - 1], band.y[stop - 1])
            pieces = [(tail, first), (last, head)]
            inner_centre.append(band.centre[i : stop - 1])
            inner_heading.append(band.heading[i : stop - 1])
            inner_half.append(band.half[i : stop - 1])
            inner_info.append((width, k, stop - 1 - i, grow, shrink))
        for a, b in pieces:
            delta = b - a
            length = abs(delta)
            if length < _DEGENERATE:
                exact[k] = False
                length = 1.0
            single.append((0.5 * (a + b), delta / length, 0.5 * length, width, k, grow, shrink))
        if curve is not None:  # as _curve_poses: the ends, then each turning vertex twice
            first_turn, stop_turn, low, high = curve
            band = _band(path)
            vertices = band.turning_index[first_turn:stop_turn]
            ends = [low, high]
            arc = np.array(ends + [band.stations[v] for v in vertices for _ in (0, 1)])
            segment = np.concatenate(
                [path._segment(np.array(ends)), np.array([(v - 1, v) for v in vertices]).ravel()]
            ).astype(np.intp)
            arcs.append(arc)
            rows.append(segment)  # the segments' rows in the registry added below
            row_paths.append(path)
            curve_info.append((grown, width, k, len(arc)))
    table = np.array(single)  # complex: (centre, heading, half length, half width, owner, ...)
    real = table.real
    parts = [
        (
            table[:, 0],
            table[:, 1],
            real[:, 2],
            real[:, 3],
            real[:, 4].astype(np.intp),
            real[:, 5],
            real[:, 6],
        )
    ]
    if inner_info:
        w, o, c, g, sh = (np.array(column) for column in zip(*inner_info, strict=True))
        parts.append(
            (
                np.concatenate(inner_centre),
                np.concatenate(inner_heading),
                np.concatenate(inner_half),
                np.repeat(w, c),
                np.repeat(o, c),
                np.repeat(g, c),
                np.repeat(sh, c),
            )
        )
    if curve_info:  # Path.pose of every footprint centre at once, in complex numbers
        firsts, (points, directions, stations) = registry_rows(row_paths)
        arc = np.concatenate(arcs)
        seg = np.concatenate([local + first for local, first in zip(rows, firsts, strict=True)])
        unit = directions[seg]
        centres = points[seg] + (arc - stations[seg]) * unit
        h, w, o, c = (np.array(column) for column in zip(*curve_info, strict=True))
        zeros = np.zeros(len(arc))
        parts.append(
            (centres, unit, np.repeat(h, c), np.repeat(w, c), np.repeat(o, c), zeros, zeros)
        )
    # New names: length, width, grow and shrink above are one piece's Python floats.
    if len(parts) > 1:
        centre, heading, half_length, half_width, owner, grows, shrinks = (
            np.concatenate(column) for column in zip(*parts, strict=True)
        )
    else:
        centre, heading, half_length, half_width, owner, grows, shrinks = parts[0]
    return AreaRectangles(
        xy=centre,
        direction=heading,
        length=half_length,
        width=half_width,
        radius=np.hypot(half_length, half_width),
        owner=owner,
        grow=grows,
        shrink=shrinks,
        exact=exact,
    )
