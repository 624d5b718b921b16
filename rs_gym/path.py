"""Driving paths: polylines parametrised by arc length."""

from __future__ import annotations

import threading
from collections.abc import Sequence
from functools import cached_property
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from rs_gym._validation import MAX_ARC_LENGTH, MAX_COORDINATE, check_at_most

__all__ = ["Path"]

_DUPLICATE_TOL = 1e-9  # [m] consecutive points closer than this are merged
_STRAIGHT_TOL = 1e-9  # [1/m] smaller vertex curvatures are rounding noise of a straight line


class Path:
    """A driving path: a polyline through ``(N, 2)`` points, parametrised by arc length ``l``.

    ``l = 0`` is the first point and ``l = length`` the last. Beyond either end the path is
    extended straight along the end segment's direction, so a constant-velocity prediction may
    run past the map. The heading is the direction of the segment that contains ``l``
    (piecewise constant; sample arcs finely, e.g. every 0.5 m). Consecutive duplicate points
    are merged.

    All queries accept scalars and arrays; a scalar input gives a scalar (or a single ``(2,)``
    point), an array input gives an array of matching shape.

    Args:
        points: ``(N, 2)`` array-like of x, y in metres, N >= 2 distinct points, all finite,
            with ``|x|, |y| <= MAX_COORDINATE`` (1e6 m) and a total length of at most
            ``MAX_ARC_LENGTH`` (1e7 m) (:mod:`rs_gym._validation`: the bounds that keep every
            intermediate of the filter representable).

    Raises:
        ValueError: If ``points`` is not ``(N, 2)``, holds NaN/inf, has fewer than two
            distinct points, or exceeds the coordinate or length bound.

    Examples:
        >>> p = Path([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
        >>> p.length
        20.0
        >>> p.position(15.0).tolist()
        [10.0, 5.0]
        >>> float(p.project([3.0, 1.0]))
        3.0
    """

    # (registry generation, first row), set by _Registry.add on first use (see path_rows).
    _rows: tuple[object, int]

    def __init__(self, points: ArrayLike) -> None:
        try:
            pts = np.array(points, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"Path.points must be an (N, 2) array of numbers: {exc}") from None
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"Path.points must have shape (N, 2), got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("Path.points must be finite (found NaN or inf)")
        largest = float(np.abs(pts).max()) if pts.size else 0.0
        if largest > MAX_COORDINATE:
            raise ValueError(
                f"Path.points: every |x|, |y| must be <= {MAX_COORDINATE:g} m"
                f" (rs_gym._validation.MAX_COORDINATE), got {largest:g}: shift the scene's"
                " origin near the agents"
            )
        if len(pts) >= 2:
            step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            pts = np.concatenate([pts[:1], pts[1:][step > _DUPLICATE_TOL]])
        if len(pts) < 2:
            raise ValueError("Path.points must hold at least 2 distinct points")
        delta = np.diff(pts, axis=0)
        seg_len = np.linalg.norm(delta, axis=1)
        self._points = pts
        self._points.setflags(write=False)
        self._seg_len = seg_len
        self._dirs: NDArray[np.float64] = delta / seg_len[:, None]
        self._stations = np.concatenate([[0.0], np.cumsum(seg_len)])
        check_at_most("Path.length", self.length, MAX_ARC_LENGTH, "m", "MAX_ARC_LENGTH")

    def __repr__(self) -> str:
        return f"Path(n_points={len(self._points)}, length={self.length:.2f})"

    @property
    def points(self) -> NDArray[np.float64]:
        """The ``(N, 2)`` polyline vertices (read-only, duplicates merged)."""
        return self._points

    @property
    def stations(self) -> NDArray[np.float64]:
        """Arc length of every vertex, ``(N,)``, from 0 to ``length``."""
        return self._stations

    @property
    def length(self) -> float:
        """Total arc length [m]."""
        return float(self._stations[-1])

    @property
    def segment_count(self) -> int:
        """Number of segments, ``N - 1``."""
        return len(self._seg_len)

    @property
    def directions(self) -> NDArray[np.float64]:
        """Unit direction of every segment, ``(N - 1, 2)`` (read-only)."""
        return self._dirs

    @cached_property
    def joins(self) -> NDArray[np.float64]:
        """``(cos, |sin|)`` of the turn at every vertex, ``(N, 2)``; ``(1, 0)`` at both ends.

        The turn between the segments before and after an inner vertex (dot and absolute cross
        product of their directions), built once.
        """
        joins = np.zeros((len(self._points), 2))
        joins[:, 0] = 1.0
        before, after = self._dirs[:-1], self._dirs[1:]
        joins[1:-1, 0] = before[:, 0] * after[:, 0] + before[:, 1] * after[:, 1]
        joins[1:-1, 1] = np.abs(before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0])
        joins.setflags(write=False)
        return joins

    @property
    def turning_stations(self) -> NDArray[np.float64]:
        """Arc lengths of the turning vertices (see :meth:`turning_span`), increasing."""
        return self._turning_stations

    @cached_property
    def lists(self) -> tuple[list[float], list[float], list[float], list[float], list[float]]:
        """``(stations, x, y, dx, dy)`` as Python lists, built once.

        For scalar queries in Python (``bisect`` on the stations, then the same arithmetic as
        :meth:`position`), which beat numpy calls on one value.
        """
        d = np.concatenate([self._dirs, self._dirs[-1:]])  # the last vertex: its segment's
        return (
            self._stations.tolist(),
            self._points[:, 0].tolist(),
            self._points[:, 1].tolist(),
            d[:, 0].tolist(),
            d[:, 1].tolist(),
        )

    @cached_property
    def _complex(self) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
        # Vertices and segment directions (the last vertex repeats the last) as x + iy: the
        # same bits, reinterpreted (no arithmetic, so even the signs of zeros are kept).
        points = np.ascontiguousarray(self._points).view(np.complex128)[:, 0]
        directions = np.concatenate([self._dirs, self._dirs[-1:]]).view(np.complex128)[:, 0]
        return points, directions

    @cached_property
    def turning_list(self) -> list[float]:
        """:attr:`turning_stations` as a Python list, built once."""
        turning: list[float] = self._turning_stations.tolist()
        return turning

    @cached_property
    def line(self) -> shapely.LineString:
        """The path as a shapely ``LineString`` (built once)."""
        return shapely.LineString(self._points)

    @cached_property
    def _vertex_curvature(self) -> NDArray[np.float64]:
        turn = np.zeros(len(self._points))
        if len(self._points) > 2:
            heading = np.arctan2(self._dirs[:, 1], self._dirs[:, 0])
            dtheta = np.angle(np.exp(1j * np.diff(heading)))
            mean_len = 0.5 * (self._seg_len[:-1] + self._seg_len[1:])
            turn[1:-1] = dtheta / mean_len
        return turn

    @cached_property
    def _inner_stations(self) -> NDArray[np.float64]:
        # Arc lengths of the inner vertices (all but the first and last), built once.
        return self._stations[1:-1]

    @cached_property
    def _turning_stations(self) -> NDArray[np.float64]:
        # Arc lengths of the turning vertices (see turning_span), built once.
        return self._stations[np.abs(self._vertex_curvature) > _STRAIGHT_TOL]

    def _segment(self, l_arr: NDArray[np.floating[Any]]) -> NDArray[np.intp]:
        # The segment containing l, clamped to the end segments beyond the ends: the number of
        # inner vertices at or before l. Equal to clip(searchsorted(stations, l, "right") - 1,
        # 0, n_segments - 1) (the stations increase strictly), without np.clip's overhead.
        return self._inner_stations.searchsorted(l_arr, side="right")

    def position(self, l: ArrayLike) -> NDArray[np.float64]:  # noqa: E741
        """Return the point at arc length ``l``.

        Args:
            l: Arc length(s) [m]; any real values (extrapolated beyond the ends).

        Returns:
            ``(..., 2)`` positions, the shape of ``l`` plus a trailing 2.
        """
        l_arr = np.asarray(l, dtype=float)
        idx = self._segment(l_arr)
        offset = (l_arr - self._stations[idx])[..., None]
        position: NDArray[np.float64] = self._points[idx] + offset * self._dirs[idx]
        return position

    def heading(self, l: ArrayLike) -> NDArray[np.float64] | float:  # noqa: E741
        """Return the heading [rad], ``atan2(dy, dx)``, of the segment containing ``l``.

        Args:
            l: Arc length(s) [m].

        Returns:
            Heading(s) in ``(-pi, pi]``, the shape of ``l``.
        """
        l_arr = np.asarray(l, dtype=float)
        d = self._dirs[self._segment(l_arr)]
        result = np.arctan2(d[..., 1], d[..., 0])
        return float(result) if result.ndim == 0 else result

    def direction(self, l: ArrayLike) -> NDArray[np.float64]:  # noqa: E741
        """Return the unit tangent ``(cos, sin)`` of the heading at ``l``, shape ``(..., 2)``."""
        return self._dirs[self._segment(np.asarray(l, dtype=float))]

    def pose(self, l: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:  # noqa: E741
        """Return ``(position(l), direction(l))`` with one segment look-up (the hot path)."""
        l_arr = np.asarray(l, dtype=float)
        idx = self._segment(l_arr)
        direction = self._dirs[idx]
        return self._points[idx] + (l_arr - self._stations[idx])[..., None] * direction, direction

    def curvature(self, l: ArrayLike) -> NDArray[np.float64] | float:  # noqa: E741
        """Return the signed curvature [1/m] at ``l`` (positive turning left).

        The curvature is the turning angle at each vertex over the mean length of its two
        segments (exact for a finely sampled circular arc), linearly interpolated in between;
        it is 0 at and beyond the ends.

        Args:
            l: Arc length(s) [m].

        Returns:
            Curvature(s), the shape of ``l``.
        """
        result = np.interp(np.asarray(l, dtype=float), self._stations, self._vertex_curvature)
        return float(result) if np.ndim(result) == 0 else result

    def turning_span(self, start: float, end: float) -> tuple[float, float] | None:
        """Return the arc lengths of the first and last turning vertex in ``[start, end]``.

        A turning vertex is one where the heading changes (a curve's sample point; rounding noise
        of collinear points does not count). Returns None
        when the path is straight over ``[start, end]`` (then a footprint moving along it stays
        inside a band of the footprint's width).
        """
        turning = self._turning_stations
        inside = turning[(turning >= start) & (turning <= end)]
        return (float(inside[0]), float(inside[-1])) if inside.size else None

    def project(self, xy: ArrayLike) -> NDArray[np.float64] | float:
        """Return the arc length of the path point closest to ``xy``.

        Points beyond either end map onto the straight extension there (a negative ``l`` before
        the start, ``l > length`` past the end), consistent with :meth:`position`.

        Args:
            xy: A point ``(2,)`` or points ``(..., 2)``.

        Returns:
            Arc length(s), the shape of ``xy`` without its last axis.

        Raises:
            ValueError: If ``xy`` is not ``(..., 2)`` or not finite.
        """
        pts = np.asarray(xy, dtype=float)
        if pts.shape[-1:] != (2,):
            raise ValueError(f"Path.project: xy must have shape (..., 2), got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("Path.project: xy must be finite")
        l_arr = shapely.line_locate_point(self.line, shapely.points(pts))
        before = np.einsum("...i,i->...", pts - self._points[0], self._dirs[0])
        after = np.einsum("...i,i->...", pts - self._points[-1], self._dirs[-1])
        l_arr = np.where((l_arr <= 0.0) & (before < 0.0), before, l_arr)
        l_arr = np.where((l_arr >= self.length) & (after > 0.0), self.length + after, l_arr)
        return float(l_arr) if np.ndim(l_arr) == 0 else l_arr

    def piece(self, start: float, end: float) -> NDArray[np.float64]:
        """Return the polyline vertices of the sub-path ``[start, end]`` (``start <= end``).

        Args:
            start: Arc length where the piece starts [m] (may be negative).
            end: Arc length where it ends [m] (may exceed ``length``).

        Returns:
            ``(M, 2)`` vertices, M >= 2 (two equal points when ``start == end``).
        """
        stations = self._stations
        first = stations.searchsorted(start, "right")  # the vertices strictly inside
        stop = stations.searchsorted(end, "left")
        ends = self.position(np.array([start, end]))
        return np.concatenate([ends[:1], self._points[first:stop], ends[1:]])


class _Registry:
    """Every path's vertices, directions and stations laid end to end (see :func:`path_rows`).

    One gather then serves many agents on different paths. Paths are added on first use and
    keep their rows; past ``_REGISTRY_LIMIT`` rows the registry starts afresh (a new
    generation) and paths add themselves again when next used.
    """

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.restart()

    def restart(self) -> None:
        """Start a new generation with new arrays (earlier tables stay valid for their users)."""
        self.points = np.empty(0, dtype=np.complex128)
        self.directions = np.empty(0, dtype=np.complex128)
        self.stations = np.empty(0)
        self.size = 0
        self.generation = object()  # a new token per generation (a pickled copy never matches)

    def add(self, path: Path) -> int:
        """Append ``path`` and return its first row."""
        points, directions = path._complex
        count = len(points)
        with self.lock:
            if self.size and self.size + count > _REGISTRY_LIMIT:
                self.restart()
            end = self.size + count
            if end > len(self.points):
                capacity = max(2 * len(self.points), end, 1024)
                for name in ("points", "directions", "stations"):
                    old = getattr(self, name)
                    new = np.empty(capacity, dtype=old.dtype)
                    new[: self.size] = old[: self.size]
                    setattr(self, name, new)
            row = self.size
            self.points[row:end] = points
            self.directions[row:end] = directions
            self.stations[row:end] = path.stations
            self.size = end
            path._rows = (self.generation, row)
            return row


_REGISTRY_LIMIT = 1 << 20  # rows (16 + 16 + 8 bytes each): about 40 MB at most
_REGISTRY = _Registry()


RegistryTables = tuple[NDArray[np.complex128], NDArray[np.complex128], NDArray[np.float64]]


def registry_rows(paths: Sequence[Path]) -> tuple[list[int], RegistryTables]:
    """Return every path's first registry row, all of one generation, and the tables they index.

    The tables are ``(points, directions, stations)`` as described in :func:`path_rows`. A
    generation that starts while the rows are collected (the registry was full) would leave
    the earlier paths' rows pointing into the old tables, so the rows are then collected
    again; a restart replaces the arrays, so tables once returned are never overwritten.

    Raises:
        RuntimeError: If the paths alone hold more than ``_REGISTRY_LIMIT`` vertices.
    """
    for _ in range(2):
        generation = _REGISTRY.generation
        rows = [path_rows(path) for path in paths]
        with _REGISTRY.lock:
            if _REGISTRY.generation is generation:
                return rows, (_REGISTRY.points, _REGISTRY.directions, _REGISTRY.stations)
    raise RuntimeError(
        f"the paths of one computation hold more than {_REGISTRY_LIMIT} vertices"
        " (rs_gym.path._REGISTRY_LIMIT)"
    )


def path_rows(path: Path) -> int:
    """Return the registry row of ``path``'s first vertex (adding the path on first use).

    Use :func:`registry_rows` for the paths of one computation: it makes sure that all rows
    belong to the same tables. Given those, ``_REGISTRY.points[row + k]``
    is vertex ``k`` of that path (complex ``x + iy``), ``_REGISTRY.directions[row + k]`` the
    direction of its segment ``k`` (the last row repeats the last segment's) and
    ``_REGISTRY.stations[row + k]`` its arc length: the same numbers as the path's own arrays.
    """
    rows: tuple[object, int] | None = path.__dict__.get("_rows")
    if rows is not None and rows[0] is _REGISTRY.generation:
        return rows[1]
    return _REGISTRY.add(path)
