"""Fast scalar queries on a route polyline, for the per-frame simulation loop.

:class:`rs_gym.Path` is vectorised (numpy, shapely): ideal for the filter and the planner, but
each scalar call costs microseconds of numpy overhead. The simulation asks a handful of scalar
questions per vehicle and frame, so :class:`Track` answers them with plain Python floats over
the same vertices (identical geometry, straight extension beyond both ends).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from typing import Any

from rs_gym import Path

__all__ = ["Track"]

_SEARCH_BACK = 2  # segments searched behind the hint in :meth:`Track.locate`
_SEARCH_AHEAD = 6  # segments searched ahead of the hint


class Track:
    """A route polyline with fast scalar pose and projection queries.

    Args:
        path: The route as an :class:`rs_gym.Path` (its vertices are used as they are).
        lanes: The highway-env lanes the route runs on, in order, as
            ``(lane_index, lane, start)`` with ``start`` the arc length along ``path`` where the
            lane begins (the first at 0). Empty: :meth:`lane_at` returns ``(None, None)``.

    Examples:
        >>> track = Track(Path([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]))
        >>> track.pose(15.0)
        (10.0, 5.0, 1.5707963267948966)
    """

    def __init__(self, path: Path, lanes: Sequence[tuple[Any, Any, float]] = ()) -> None:
        self.path = path
        self.lanes = tuple((index, lane) for index, lane, _ in lanes)
        self._lane_starts = [float(start) for _, _, start in lanes]
        pts = path.points
        self._x = [float(v) for v in pts[:, 0]]
        self._y = [float(v) for v in pts[:, 1]]
        self._st = [float(v) for v in path.stations]
        self._ux = []
        self._uy = []
        self._h = []
        for k in range(len(pts) - 1):
            dx, dy = self._x[k + 1] - self._x[k], self._y[k + 1] - self._y[k]
            norm = math.hypot(dx, dy)
            self._ux.append(dx / norm)
            self._uy.append(dy / norm)
            self._h.append(math.atan2(dy, dx))
        self._last = len(self._h) - 1
        self.length = path.length

    def segment(self, s: float) -> int:
        """Return the index of the segment holding arc length ``s`` (clipped to the ends)."""
        k = bisect_right(self._st, s) - 1
        return 0 if k < 0 else (self._last if k > self._last else k)

    def pose(self, s: float) -> tuple[float, float, float]:
        """Return ``(x, y, heading)`` at arc length ``s`` [m] (extrapolated beyond the ends)."""
        k = self.segment(s)
        off = s - self._st[k]
        return self._x[k] + off * self._ux[k], self._y[k] + off * self._uy[k], self._h[k]

    def lane_at(self, s: float) -> tuple[Any, Any]:
        """Return ``(lane_index, lane)`` of the highway-env lane that holds arc length ``s``.

        Before the route's start the first lane, beyond its end the last one (the straight
        extensions); ``(None, None)`` for a track built without lanes.
        """
        if not self.lanes:
            return None, None
        k = bisect_right(self._lane_starts, s) - 1
        return self.lanes[k if k > 0 else 0]

    @property
    def lane_starts(self) -> tuple[float, ...]:
        """Arc length along the path where each lane of :attr:`lanes` begins [m]."""
        return tuple(self._lane_starts)

    @property
    def route(self) -> list[Any]:
        """The route as highway-env lane indices ``[(from, to, id), ...]`` (a new list)."""
        return [index for index, _ in self.lanes]

    def heading(self, s: float) -> float:
        """Return the heading [rad] of the segment holding ``s``."""
        return self._h[self.segment(s)]

    def locate(self, x: float, y: float, hint: float) -> tuple[float, float]:
        """Project a point near arc length ``hint`` onto the track.

        Only the segments around ``hint`` are searched (a vehicle moves well under one
        segment per frame); the first and last segments extend to infinity.

        Args:
            x: Point x [m].
            y: Point y [m].
            hint: Arc length near the point [m], e.g. the previous projection.

        Returns:
            ``(s, lateral)``: the arc length of the closest point and the signed lateral
            offset [m] (positive to the left of the driving direction, i.e. ``+90 deg`` from
            the heading in highway-env's coordinates).
        """
        k0 = self.segment(hint)
        best = (math.inf, hint, 0.0)
        for k in range(max(0, k0 - _SEARCH_BACK), min(self._last, k0 + _SEARCH_AHEAD) + 1):
            rx, ry = x - self._x[k], y - self._y[k]
            t = rx * self._ux[k] + ry * self._uy[k]
            seg = self._st[k + 1] - self._st[k]
            if k > 0 and t < 0.0:
                t = 0.0
            if k < self._last and t > seg:
                t = seg
            px, py = rx - t * self._ux[k], ry - t * self._uy[k]
            dist = px * px + py * py
            if dist < best[0]:
                lat = self._ux[k] * ry - self._uy[k] * rx
                best = (dist, self._st[k] + t, lat)
        return best[1], best[2]
