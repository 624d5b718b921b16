"""Where two routes interact: shared stretches (car following) and conflict zones (crossings).

Computed once per pair of routes and vehicle sizes (shapely, at reset, cached) so that the
per-frame behaviour of the scripted agents is plain float comparisons:

- a :class:`SharedStretch` is where both centre lines coincide in the same direction (same
  lane); there the agent ahead is a leader to follow;
- a :class:`ConflictZone` is where the two corridors (centre line widened by half the vehicle
  width plus :data:`CLEARANCE`) overlap elsewhere: a crossing, or the converging part of a
  merge or the diverging part of a split. It is given, for both agents, as the interval of
  CENTRE positions along their own route over which the vehicle may overlap the other's
  corridor (the geometric overlap extended by half the vehicle length at both ends).

``pair_geometry(..., swept=True)`` (used by the dense intersection, :mod:`envs.dense`) builds
each corridor from the vehicle's real footprint swept along its route instead of the widened
centre line: a 12 m truck on the 9 m right turn swings its ends up to 2 m outside the widened
centre line, into the neighbouring lanes, which the centre-line corridor misses. Each zone's
interval is then the exact set of centre positions whose footprint touches the overlap,
sampled every :data:`SWEPT_STEP` metres and widened by one step. The default (``swept=False``)
is unchanged, so the scenario environments keep their episodes bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import shapely
from numpy.typing import NDArray

from rs_gym import Path

__all__ = [
    "CLEARANCE",
    "SWEPT_STEP",
    "ConflictZone",
    "PairGeometry",
    "SharedStretch",
    "footprints",
    "pair_geometry",
    "swept_corridor",
]

CLEARANCE = 0.3  # [m] lateral clearance added to each half width of a corridor
_SAMPLING = 0.5  # [m] spacing of the samples that detect shared stretches
_EXTENSION = 150.0  # [m] straight extension of every route beyond both ends
_SHARED_OFFSET = 0.3  # [m] max centre-line distance of a shared stretch
_SHARED_COS = float(np.cos(np.radians(15.0)))  # heading agreement of a shared stretch
_MIN_AREA = 0.05  # [m^2] smaller corridor overlaps are numerical crumbs
SWEPT_STEP = 0.25  # [m] spacing of the footprint samples of a swept corridor


@dataclass(frozen=True)
class SharedStretch:
    """A stretch where the other route runs along this one (same lane, same direction).

    Attributes:
        lo: Start on this route [m].
        hi: End on this route [m].
        offset: The other route's arc length minus this route's, along the stretch [m].
    """

    lo: float
    hi: float
    offset: float


@dataclass(frozen=True)
class ConflictZone:
    """Centre-position intervals over which two vehicles may overlap each other's corridor.

    Attributes:
        a_self: Entry on this agent's route [m].
        b_self: Exit on this agent's route [m].
        a_other: Entry on the other agent's route [m].
        b_other: Exit on the other agent's route [m].
    """

    a_self: float
    b_self: float
    a_other: float
    b_other: float

    def swapped(self) -> ConflictZone:
        """Return the same zone seen from the other agent."""
        return ConflictZone(self.a_other, self.b_other, self.a_self, self.b_self)


@dataclass(frozen=True)
class PairGeometry:
    """How the other agent's route interacts with this agent's route."""

    shared: tuple[SharedStretch, ...]
    zones: tuple[ConflictZone, ...]


def _extended(path: Path) -> NDArray[np.float64]:
    return path.piece(-_EXTENSION, path.length + _EXTENSION)


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Return ``(start, stop)`` index pairs of the True runs of ``mask`` (stop exclusive)."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def _shared_stretches(path: Path, other: Path) -> list[SharedStretch]:
    l_self = np.arange(-_EXTENSION, path.length + _EXTENSION + _SAMPLING, _SAMPLING)
    xy = path.position(l_self)
    other_line = shapely.LineString(_extended(other))
    dist = shapely.distance(shapely.points(xy), other_line)
    l_other = np.asarray(other.project(xy), dtype=float)
    cos = np.einsum("ij,ij->i", path.direction(l_self), other.direction(l_other))
    mask = (dist < _SHARED_OFFSET) & (cos > _SHARED_COS)
    stretches = []
    for start, stop in _runs(mask):
        offset = float(np.median(l_other[start:stop] - l_self[start:stop]))
        stretches.append(SharedStretch(float(l_self[start]), float(l_self[stop - 1]), offset))
    return stretches


def _interval(path: Path, geometry: shapely.Geometry, half_length: float) -> tuple[float, float]:
    coords = shapely.get_coordinates(geometry)
    l_vals = np.asarray(path.project(coords), dtype=float)
    return float(l_vals.min()) - half_length, float(l_vals.max()) + half_length


def footprints(
    path: Path, l_values: NDArray[np.float64], length: float, width: float
) -> NDArray[np.object_]:
    """Return the footprint rectangles of a vehicle centred at arc lengths ``l_values``.

    Each rectangle is ``length`` x ``width``, centred on the path, oriented by the path's
    (piecewise constant) heading there: exactly where a scripted vehicle of
    :class:`envs.vehicles.ScriptedCar` stands.

    Args:
        path: The route.
        l_values: ``(M,)`` arc lengths [m].
        length: Footprint length [m].
        width: Footprint width [m].

    Returns:
        ``(M,)`` shapely polygons.
    """
    centre, direction = path.pose(np.asarray(l_values, dtype=float))
    normal = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
    half_l = 0.5 * length * direction
    half_w = 0.5 * width * normal
    corners = np.stack(
        [
            centre - half_l - half_w,
            centre + half_l - half_w,
            centre + half_l + half_w,
            centre - half_l + half_w,
        ],
        axis=1,
    )
    return shapely.polygons(corners)


def swept_corridor(path: Path, length: float, width: float) -> shapely.Geometry:
    """Return the region a ``length`` x ``width`` footprint covers along the extended route.

    The widened centre line (flat caps, :data:`CLEARANCE` each side) plus, wherever the route
    turns, the union of the footprints (also widened by :data:`CLEARANCE` each side) sampled
    every :data:`SWEPT_STEP` metres from half a length before the first turning vertex to half
    a length after the last.

    Args:
        path: The route.
        length: Vehicle length [m].
        width: Vehicle width [m].

    Returns:
        A shapely polygon.
    """
    corridor = shapely.buffer(
        shapely.LineString(_extended(path)), width / 2 + CLEARANCE, cap_style="flat"
    )
    span = path.turning_span(-_EXTENSION, path.length + _EXTENSION)
    if span is None:
        return corridor
    lo, hi = span[0] - length / 2 - SWEPT_STEP, span[1] + length / 2 + SWEPT_STEP
    samples = np.unique(np.concatenate([np.arange(lo, hi, SWEPT_STEP), path.stations]))
    samples = samples[(samples >= lo) & (samples <= hi)]
    rects = footprints(path, samples, length, width + 2 * CLEARANCE)
    # at a vertex the heading jumps: stand there with the heading of the segment before too
    before = footprints(path, samples - 1e-6, length, width + 2 * CLEARANCE)
    return shapely.union_all(np.concatenate([[corridor], rects, before]))


@lru_cache(maxsize=128)
def _swept_parts(
    path: Path, length: float, width: float
) -> tuple[shapely.Geometry, NDArray[np.float64], NDArray[np.object_]]:
    """Return a route's swept corridor and its footprint samples (cached per route and size)."""
    l_values = np.arange(-_EXTENSION, path.length + _EXTENSION, SWEPT_STEP)
    rects = footprints(path, l_values, length, width + 2 * CLEARANCE)
    shapely.prepare(rects)
    return swept_corridor(path, length, width), l_values, rects


def _swept_interval(
    path: Path, l_values: NDArray[np.float64], rects: NDArray[np.object_], part: shapely.Geometry
) -> tuple[float, float]:
    """Return the centre positions whose footprint touches ``part``, widened by one step."""
    touching = l_values[shapely.intersects(rects, part)]
    if touching.size == 0:  # a sliver between samples: fall back to the projection
        return _interval(path, part, SWEPT_STEP)
    return float(touching.min()) - SWEPT_STEP, float(touching.max()) + SWEPT_STEP


def pair_geometry(
    path_a: Path,
    size_a: tuple[float, float],
    path_b: Path,
    size_b: tuple[float, float],
    *,
    swept: bool = False,
) -> tuple[PairGeometry, PairGeometry]:
    """Compute how two routes interact, from both sides.

    Args:
        path_a: Route of agent a.
        size_a: ``(length, width)`` of agent a [m].
        path_b: Route of agent b.
        size_b: ``(length, width)`` of agent b [m].
        swept: Build the corridors from the footprints swept along the routes (see the
            module docstring); False: the widened centre lines (the scenario environments).

    Returns:
        ``(seen_from_a, seen_from_b)``.
    """
    (len_a, wid_a), (len_b, wid_b) = size_a, size_b
    shared_a = _shared_stretches(path_a, path_b)
    if swept:
        corridor_a, l_a, rects_a = _swept_parts(path_a, float(len_a), float(wid_a))
        corridor_b, l_b, rects_b = _swept_parts(path_b, float(len_b), float(wid_b))
    else:
        corridor_a = shapely.buffer(
            shapely.LineString(_extended(path_a)), wid_a / 2 + CLEARANCE, cap_style="flat"
        )
        corridor_b = shapely.buffer(
            shapely.LineString(_extended(path_b)), wid_b / 2 + CLEARANCE, cap_style="flat"
        )
    overlap = shapely.intersection(corridor_a, corridor_b)
    cut = (wid_a + wid_b) / 2 + 2 * CLEARANCE + 0.1
    for stretch in shared_a:
        band = shapely.buffer(
            shapely.LineString(path_a.piece(stretch.lo, stretch.hi)), cut, cap_style="flat"
        )
        overlap = shapely.difference(overlap, band)
    zones = []
    for part in shapely.get_parts(overlap):
        if part.area < _MIN_AREA:
            continue
        if swept:
            a_lo, a_hi = _swept_interval(path_a, l_a, rects_a, part)
            b_lo, b_hi = _swept_interval(path_b, l_b, rects_b, part)
        else:
            a_lo, a_hi = _interval(path_a, part, len_a / 2)
            b_lo, b_hi = _interval(path_b, part, len_b / 2)
        zones.append(ConflictZone(a_lo, a_hi, b_lo, b_hi))
    zones.sort(key=lambda z: z.a_self)
    shared_b = [SharedStretch(s.lo + s.offset, s.hi + s.offset, -s.offset) for s in shared_a]
    seen_from_a = PairGeometry(tuple(shared_a), tuple(zones))
    seen_from_b = PairGeometry(
        tuple(shared_b), tuple(sorted((z.swapped() for z in zones), key=lambda z: z.a_self))
    )
    return seen_from_a, seen_from_b
