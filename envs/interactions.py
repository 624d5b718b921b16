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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from rs_gym import Path

__all__ = ["CLEARANCE", "ConflictZone", "PairGeometry", "SharedStretch", "pair_geometry"]

CLEARANCE = 0.3  # [m] lateral clearance added to each half width of a corridor
_SAMPLING = 0.5  # [m] spacing of the samples that detect shared stretches
_EXTENSION = 150.0  # [m] straight extension of every route beyond both ends
_SHARED_OFFSET = 0.3  # [m] max centre-line distance of a shared stretch
_SHARED_COS = float(np.cos(np.radians(15.0)))  # heading agreement of a shared stretch
_MIN_AREA = 0.05  # [m^2] smaller corridor overlaps are numerical crumbs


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


def pair_geometry(
    path_a: Path,
    size_a: tuple[float, float],
    path_b: Path,
    size_b: tuple[float, float],
) -> tuple[PairGeometry, PairGeometry]:
    """Compute how two routes interact, from both sides.

    Args:
        path_a: Route of agent a.
        size_a: ``(length, width)`` of agent a [m].
        path_b: Route of agent b.
        size_b: ``(length, width)`` of agent b [m].

    Returns:
        ``(seen_from_a, seen_from_b)``.
    """
    (len_a, wid_a), (len_b, wid_b) = size_a, size_b
    shared_a = _shared_stretches(path_a, path_b)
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
