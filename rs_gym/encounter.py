"""The closest encounter model: collision points between pairs of agents (paper, II-A).

Both agents of a pair are predicted at constant speed along their own paths over
``t = 0, dt, ..., horizon``. ``d(t)`` is the Euclidean distance between their footprints
(0 when they touch or overlap). ``DCE = min_t d(t)``, ``TCE`` is the first ``t`` attaining it,
and ``PCE_a = l_a(TCE)``, ``PCE_b = l_b(TCE)``. A collision point exists iff ``DCE < d_thr``;
it is recorded for both agents of the pair.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from rs_gym.agent import Agent
from rs_gym.config import ShadowingConfig
from rs_gym.footprint import footprint_corners, half_diagonal, separation_lower_bound
from rs_gym.prediction import predict_poses

__all__ = ["CollisionPoint", "Encounter", "closest_encounter", "collision_encounters"]


@dataclass(frozen=True)
class CollisionPoint:
    """A predicted collision point on one agent's path.

    Attributes:
        other: Id of the agent this one is predicted to (nearly) collide with.
        l: Arc length on this agent's own path where its centre is at the closest encounter
            (its PCE) [m].
        xy: ``(x, y)`` of that point [m].
        tce: Time of closest encounter [s].
        dce: Distance of closest encounter between the footprints [m] (< ``d_thr``).
    """

    other: str
    l: float  # noqa: E741  (name fixed by the design contract)
    xy: tuple[float, float]
    tce: float
    dce: float


@dataclass(frozen=True)
class Encounter:
    """The closest encounter of an (unordered) pair of agents ``a`` and ``b``.

    Attributes:
        a: Id of the first agent.
        b: Id of the second agent.
        dce: Distance of closest encounter between the footprints [m].
        tce: Time of closest encounter [s], the first time attaining ``dce``.
        l_a: ``a``'s arc length at ``tce`` (PCE along its path) [m].
        l_b: ``b``'s arc length at ``tce`` [m].
        xy_a: ``a``'s centre at ``tce``.
        xy_b: ``b``'s centre at ``tce``.
        collision: Whether ``dce < d_thr``: the pair has a collision point.
    """

    a: str
    b: str
    dce: float
    tce: float
    l_a: float
    l_b: float
    xy_a: tuple[float, float]
    xy_b: tuple[float, float]
    collision: bool

    def points(self) -> tuple[CollisionPoint, CollisionPoint]:
        """Return the collision points of ``a`` and of ``b`` (in that order).

        Raises:
            ValueError: If the pair has no collision point (``collision`` is False).
        """
        if not self.collision:
            raise ValueError(
                f"agents {self.a!r} and {self.b!r} have no collision point"
                f" (DCE {self.dce:.2f} m is not below d_thr)"
            )
        return (
            CollisionPoint(self.b, self.l_a, self.xy_a, self.tce, self.dce),
            CollisionPoint(self.a, self.l_b, self.xy_b, self.tce, self.dce),
        )


def _encounter(
    a: Agent,
    b: Agent,
    dist: NDArray[np.float64],
    times: NDArray[np.float64],
    arclength: NDArray[np.float64],
    xy: NDArray[np.float64],
    d_thr: float,
) -> Encounter:
    """Build an :class:`Encounter` from ``d(t)`` (``arclength``/``xy`` stacked for a and b)."""
    k = int(np.argmin(dist))  # argmin returns the FIRST minimum: TCE
    return Encounter(
        a=a.id,
        b=b.id,
        dce=float(dist[k]),
        tce=float(times[k]),
        l_a=float(arclength[0, k]),
        l_b=float(arclength[1, k]),
        xy_a=(float(xy[0, k, 0]), float(xy[0, k, 1])),
        xy_b=(float(xy[1, k, 0]), float(xy[1, k, 1])),
        collision=bool(dist[k] < d_thr),
    )


def closest_encounter(a: Agent, b: Agent, config: ShadowingConfig | None = None) -> Encounter:
    """Compute the closest encounter of one pair of agents, at every time step.

    Args:
        a: The first agent.
        b: The second agent.
        config: Horizon, time step and ``d_thr``; defaults to ``ShadowingConfig()``.

    Returns:
        The pair's :class:`Encounter` (DCE, TCE, PCEs, and whether it is a collision point).

    Raises:
        ValueError: If an argument is not an :class:`Agent` or both have the same id.

    Example:
        >>> from rs_gym import Path
        >>> ew = Agent("ew", Path([[-50.0, 0.0], [50.0, 0.0]]), s=30.0, speed=10.0)
        >>> ns = Agent("ns", Path([[0.0, -50.0], [0.0, 50.0]]), s=30.0, speed=10.0)
        >>> enc = closest_encounter(ew, ns)
        >>> enc.collision, round(enc.tce, 1), enc.dce
        (True, 1.7, 0.0)
    """
    config = ShadowingConfig() if config is None else config
    for name, agent in (("a", a), ("b", b)):
        if not isinstance(agent, Agent):
            raise ValueError(f"{name} must be an rs_gym.Agent, got {type(agent).__name__}")
    if a.id == b.id:
        raise ValueError(f"a and b must be different agents, both have id {a.id!r}")
    times = config.times
    arclength, xy, direction = predict_poses((a, b), times)
    size = np.array([[a.length, a.width], [b.length, b.width]])
    corners = footprint_corners(xy, direction, size[:, 0, None], size[:, 1, None])
    polygons = shapely.polygons(corners)
    dist = shapely.distance(polygons[0], polygons[1])
    return _encounter(a, b, dist, times, arclength, xy, config.d_thr)


def _candidate_pairs(
    xy: NDArray[np.float64], radius: NDArray[np.float64], d_thr: float
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Return the pairs ``(i < j)`` whose predicted footprints may come within ``d_thr``.

    Every footprint at a prediction time lies in the axis-aligned box of the agent's predicted
    centres padded by its half diagonal; two agents whose boxes, padded by ``d_thr / 2`` more,
    do not intersect cannot come within ``d_thr``. The box pairs come from a shapely
    ``STRtree`` (envelope queries only, no exact geometry), so this scales to large scenes.
    """
    pad = (radius + 0.5 * d_thr)[:, None]
    lo, hi = xy.min(axis=1) - pad, xy.max(axis=1) + pad
    boxes = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    left, right = shapely.STRtree(boxes).query(boxes)
    keep = left < right
    left, right = left[keep], right[keep]
    order = np.lexsort((right, left))
    return left[order], right[order]


def collision_encounters(agents: Sequence[Agent], config: ShadowingConfig) -> list[Encounter]:
    """Return the encounters of every pair of ``agents`` that has a collision point.

    Gives the same encounters as :func:`closest_encounter` on every pair (i < j, in input
    order), but culls cheaply first, exactly (no encounter with ``DCE < d_thr`` is lost):

    1. pairs whose padded bounding boxes of predicted footprints do not meet
       (:func:`_candidate_pairs`);
    2. (pair, time) entries whose centre distance minus both half diagonals is at least
       ``d_thr``;
    3. entries whose separating-axis gap (:func:`rs_gym.footprint.separation_lower_bound`) is
       at least ``d_thr``.

    Every culled entry is at least ``d_thr`` away, so the shapely footprint distance is needed
    only at the remaining entries: if their minimum is below ``d_thr`` it is the true DCE, and
    the first entry attaining it is the true TCE.

    Args:
        agents: All agents of the scene (ego included), unique ids.
        config: Horizon, time step and ``d_thr``.

    Returns:
        The colliding pairs' encounters, ordered by (i, j).
    """
    if len(agents) < 2:
        return []
    times = config.times
    d_thr = config.d_thr
    arclength, xy, direction = predict_poses(agents, times)
    size = np.array([[a.length, a.width] for a in agents])
    radius = half_diagonal(size[:, 0], size[:, 1])

    pi, pj = _candidate_pairs(xy, radius, d_thr)
    centre = np.linalg.norm(xy[pi] - xy[pj], axis=-1)  # (pairs, T)
    rows, cols = np.nonzero(centre - (radius[pi] + radius[pj])[:, None] < d_thr)
    a, b = pi[rows], pj[rows]
    bound = separation_lower_bound(
        xy[a, cols], direction[a, cols], size[a], xy[b, cols], direction[b, cols], size[b]
    )
    near = bound < d_thr
    rows, cols, a, b = rows[near], cols[near], a[near], b[near]
    if len(rows) == 0:
        return []

    # One polygon per distinct (agent, time) footprint needed.
    n_times = len(times)
    keys, inverse = np.unique(
        np.concatenate([a * n_times + cols, b * n_times + cols]), return_inverse=True
    )
    corners = footprint_corners(
        xy.reshape(-1, 2)[keys],
        direction.reshape(-1, 2)[keys],
        size[keys // n_times, 0],
        size[keys // n_times, 1],
    )
    polygons = shapely.polygons(corners)
    dist = np.full((len(pi), n_times), np.inf)
    dist[rows, cols] = shapely.distance(
        polygons[inverse[: len(rows)]], polygons[inverse[len(rows) :]]
    )
    colliding = np.nonzero(dist.min(axis=1) < d_thr)[0]
    return [
        _encounter(
            agents[pi[p]],
            agents[pj[p]],
            dist[p],
            times,
            arclength[[pi[p], pj[p]]],
            xy[[pi[p], pj[p]]],
            d_thr,
        )
        for p in colliding
    ]
