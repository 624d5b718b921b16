"""The closest encounter model: collision points between pairs of agents (paper, II-A).

Both agents of a pair are predicted at constant speed along their own paths over
``t = 0, dt, ..., horizon``. ``d(t)`` is the Euclidean distance between their footprints
(0 when they touch or overlap). ``DCE = min_t d(t)``, ``TCE`` is the first ``t`` with
``d(t) <= DCE + TCE_TOLERANCE`` (1e-6 m), and ``PCE_a = l_a(TCE)``, ``PCE_b = l_b(TCE)``.
A collision point exists iff ``DCE < d_thr``.

Why a tolerance: where ``d(t)`` is flat over a stretch (equal-speed following, two agents side
by side, passing a stopped vehicle), the plain argmin picks whichever step float rounding makes
a few ulps smaller, so shifting a start by 1 mm or rotating the scene moved an equal-speed
follower's TCE anywhere between 1.3 and 7.8 s. The first step within 1e-6 m of the minimum is
the start of the flat stretch: the first time the pair is (nearly) that close, and invariant
under a rigid motion of the whole scene.

Rear ends: an encounter is a *rear end* when, at TCE, both agents head the same way (headings
within ``REAR_END_ANGLE`` = 45 degrees) and one, the follower, has its centre behind the
other's rear bumper line and within their two half widths sideways (its contact is on the
leader's rear, not its side). :attr:`Encounter.follower`
names it. Whether the leader gets a collision point too is a rule of the reachability step
(``ShadowingConfig.rear_end``, :func:`rs_gym.reachability.collision_points_by_agent`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from rs_gym.agent import Agent
from rs_gym.config import ShadowingConfig
from rs_gym.footprint import (
    footprint_corners,
    footprint_polygons,
    half_diagonal,
    separation_lower_bound,
)
from rs_gym.prediction import predict_poses

__all__ = [
    "REAR_END_ANGLE",
    "TCE_TOLERANCE",
    "CollisionPoint",
    "Encounter",
    "closest_encounter",
    "collision_encounters",
]

TCE_TOLERANCE = 1e-6  # [m] TCE: the first step with d(t) <= DCE + TCE_TOLERANCE
REAR_END_ANGLE = 45.0  # [deg] headings this close at TCE count as the same direction of travel
_SAME_DIRECTION = float(np.cos(np.radians(REAR_END_ANGLE)))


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
        tce: Time of closest encounter [s], the first time with ``d(t) <= dce + 1e-6 m``.
        l_a: ``a``'s arc length at ``tce`` (PCE along its path) [m].
        l_b: ``b``'s arc length at ``tce`` [m].
        xy_a: ``a``'s centre at ``tce``.
        xy_b: ``b``'s centre at ``tce``.
        collision: Whether ``dce < d_thr``: the pair has a collision point.
        follower: For a rear end (same direction of travel at TCE, one agent's centre behind
            the other's rear bumper), the id of the agent that runs into the other's back;
            None otherwise (a crossing, a head-on or a side contact).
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
    follower: str | None = None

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


def _tce_index(dist: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """Return per row of ``dist`` (pairs x times) the TCE step and the DCE.

    TCE is the first step with ``d(t) <= DCE + TCE_TOLERANCE`` (module docstring).
    """
    dce = dist.min(axis=-1)
    k = np.argmax(dist <= (dce + TCE_TOLERANCE)[..., None], axis=-1)
    return k, dce


def _followers(
    xy_a: NDArray[np.float64],
    dir_a: NDArray[np.float64],
    size_a: NDArray[np.float64],
    xy_b: NDArray[np.float64],
    dir_b: NDArray[np.float64],
    size_b: NDArray[np.float64],
) -> NDArray[np.int8]:
    """Classify encounters at TCE: 1 if ``a`` rear-ends ``b``, -1 if ``b`` rear-ends ``a``, else 0.

    Rear end: headings within ``REAR_END_ANGLE``, and in the leader's frame the follower's
    centre lies behind the leader's rear bumper line (more than half the leader's length behind
    its centre) and within the two half widths sideways (the contact is on the leader's rear,
    not its side: a car passing a stopped truck in the next lane is no rear end). ``size_*``
    are ``(..., 2)`` lengths and widths.
    """
    same = np.einsum("...i,...i->...", dir_a, dir_b) >= _SAME_DIRECTION
    reach = 0.5 * (size_a[..., 1] + size_b[..., 1])

    def behind(
        offset: NDArray[np.float64], heading: NDArray[np.float64], length: NDArray[np.float64]
    ) -> NDArray[np.bool_]:
        along = np.einsum("...i,...i->...", offset, heading)
        across = offset[..., 0] * heading[..., 1] - offset[..., 1] * heading[..., 0]
        return (along < -0.5 * length) & (np.abs(across) < reach)

    offset = xy_a - xy_b
    a_behind = behind(offset, dir_b, size_b[..., 0])
    b_behind = behind(-offset, dir_a, size_a[..., 0])
    return np.where(same & a_behind, 1, np.where(same & b_behind, -1, 0)).astype(np.int8)


def _follower_id(a: str, b: str, code: int) -> str | None:
    return a if code == 1 else b if code == -1 else None


def closest_encounter(a: Agent, b: Agent, config: ShadowingConfig | None = None) -> Encounter:
    """Compute the closest encounter of one pair of agents, at every time step.

    Args:
        a: The first agent.
        b: The second agent.
        config: Horizon, time step and ``d_thr``; defaults to ``ShadowingConfig()``.

    Returns:
        The pair's :class:`Encounter` (DCE, TCE, PCEs, and whether it is a collision point).

    Raises:
        ValueError: If an argument is not an :class:`Agent` or both have the same id, or
            ``config`` is not a :class:`rs_gym.ShadowingConfig`.

    Example:
        >>> from rs_gym import Path
        >>> ew = Agent("ew", Path([[-50.0, 0.0], [50.0, 0.0]]), s=30.0, speed=10.0)
        >>> ns = Agent("ns", Path([[0.0, -50.0], [0.0, 50.0]]), s=30.0, speed=10.0)
        >>> enc = closest_encounter(ew, ns)
        >>> enc.collision, round(enc.tce, 1), enc.dce
        (True, 1.7, 0.0)
    """
    config = ShadowingConfig() if config is None else config
    if not isinstance(config, ShadowingConfig):
        raise ValueError(
            f"config must be a ShadowingConfig or None, got {type(config).__name__}"
            + (": build it with ShadowingConfig(**config)" if isinstance(config, dict) else "")
        )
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
    k, dce = _tce_index(dist)
    code = _followers(xy[0, k], direction[0, k], size[0], xy[1, k], direction[1, k], size[1])
    return Encounter(
        a=a.id,
        b=b.id,
        dce=float(dce),
        tce=float(times[k]),
        l_a=float(arclength[0, k]),
        l_b=float(arclength[1, k]),
        xy_a=(float(xy[0, k, 0]), float(xy[0, k, 1])),
        xy_b=(float(xy[1, k, 0]), float(xy[1, k, 1])),
        collision=bool(dce < config.d_thr),
        follower=_follower_id(a.id, b.id, int(code)),
    )


_SMALL_SCENE = 12  # up to this many agents, test the box pairs in numpy instead of an STRtree
_OVERLAP = 1e-9  # [m] a separating-axis gap below -_OVERLAP marks a (surely) overlapping entry


@functools.lru_cache(maxsize=16)
def _times(config: ShadowingConfig) -> NDArray[np.float64]:
    """Return ``config.times``, built once per (hashable, frozen) config; read-only."""
    times = config.times
    times.setflags(write=False)
    return times


@functools.lru_cache(maxsize=_SMALL_SCENE + 1)
def _all_pairs(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Return ``np.triu_indices(n, 1)``: every pair ``(i < j)`` ordered by (i, j); read-only."""
    left, right = np.triu_indices(n, 1)
    left.setflags(write=False)
    right.setflags(write=False)
    return left, right


def _candidate_pairs(
    xy: NDArray[np.float64], radius: NDArray[np.float64], d_thr: float
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Return the pairs ``(i < j)`` whose predicted footprints may come within ``d_thr``.

    Every footprint at a prediction time lies in the axis-aligned box of the agent's predicted
    centres padded by its half diagonal; two agents whose boxes, padded by ``d_thr / 2`` more,
    do not intersect cannot come within ``d_thr``. The box pairs come from a shapely
    ``STRtree`` (envelope queries only, no exact geometry), so this scales to large scenes; in
    small scenes the same closed-box test runs on every pair in numpy (same boxes, same pairs).
    """
    pad = (radius + 0.5 * d_thr)[:, None]
    lo, hi = xy.min(axis=1) - pad, xy.max(axis=1) + pad
    if len(xy) <= _SMALL_SCENE:
        # STRtree.query returns the pairs whose envelopes intersect, touching included:
        # lo_i <= hi_j and lo_j <= hi_i on both axes.
        left, right = _all_pairs(len(xy))
        meet = np.all((lo[left] <= hi[right]) & (lo[right] <= hi[left]), axis=1)
        return left[meet], right[meet]
    boxes = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    left, right = shapely.STRtree(boxes).query(boxes)
    keep = left < right
    left, right = left[keep], right[keep]
    order = np.lexsort((right, left))
    return left[order], right[order]


def _footprint_distances(
    xy: NDArray[np.float64],
    direction: NDArray[np.float64],
    size: NDArray[np.float64],
    a: NDArray[np.intp],
    b: NDArray[np.intp],
    cols: NDArray[np.intp],
) -> NDArray[np.float64]:
    """Return the shapely distances between the footprints of ``a`` and ``b`` at ``cols``.

    Few entries get one polygon each; many get one polygon per distinct (agent, time)
    footprint. The corners are the same numbers either way (elementwise arithmetic).
    """
    m = len(cols)
    if m == 0:
        return np.empty(0)
    agent = np.concatenate([a, b])
    time = np.concatenate([cols, cols])
    inverse = None
    if m > 32:
        keys, inverse = np.unique(agent * xy.shape[1] + time, return_inverse=True)
        agent, time = keys // xy.shape[1], keys % xy.shape[1]
    polygons = footprint_polygons(
        xy[agent, time], direction[agent, time], size[agent, 0], size[agent, 1]
    )
    if inverse is not None:
        polygons = polygons[inverse]
    return shapely.distance(polygons[:m], polygons[m:])


def _entry_distances(
    n_pairs: int,
    n_times: int,
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
    bound: NDArray[np.float64],
    footprint_distances: Callable[[NDArray[np.bool_]], NDArray[np.float64]],
) -> NDArray[np.float64]:
    """Return ``(n_pairs, n_times)`` footprint distances, enough for every pair's DCE and TCE.

    ``rows, cols`` (sorted by row, then column) are the entries left after culling, ``bound``
    their separating-axis lower bounds, and ``footprint_distances(mask)`` the shapely
    distances of the selected entries. Culled entries are ``inf`` (>= ``d_thr`` + tolerance).

    Exactness: distances are >= 0, so once a pair's distance is exactly 0 at some entry, its
    DCE is 0 and its TCE (the first entry within ``TCE_TOLERANCE`` of 0) is that entry or an
    earlier one, so later entries need not be computed. The
    first entry whose bound is clearly negative (the footprints overlap) is such a zero, so
    for each pair only entries up to it are computed; where shapely does not confirm the 0
    there (never seen; rounding at a touching contact), the pair's remaining entries are
    computed as well, so the minimum and its first position are always the exhaustive ones.
    """
    dist = np.full((n_pairs, n_times), np.inf)
    overlap = bound < -_OVERLAP
    first = np.full(n_pairs, n_times)
    r_over, c_over = rows[overlap], cols[overlap]
    is_first = np.ones(len(r_over), dtype=bool)
    is_first[1:] = r_over[1:] != r_over[:-1]
    first[r_over[is_first]] = c_over[is_first]
    todo = cols <= first[rows]
    dist[rows[todo], cols[todo]] = footprint_distances(todo)
    stop = first < n_times
    unconfirmed = np.zeros(n_pairs, dtype=bool)
    unconfirmed[stop] = dist[stop, first[stop]] != 0.0
    if np.any(unconfirmed):
        rest = ~todo & unconfirmed[rows]
        dist[rows[rest], cols[rest]] = footprint_distances(rest)
    return dist


def _colliding_encounters(
    agents: Sequence[Agent],
    i: NDArray[np.intp],
    j: NDArray[np.intp],
    dist: NDArray[np.float64],
    times: NDArray[np.float64],
    arclength: NDArray[np.float64],
    xy: NDArray[np.float64],
    direction: NDArray[np.float64],
    size: NDArray[np.float64],
    d_thr: float,
) -> list[Encounter]:
    """Build the :class:`Encounter` of pairs ``(i, j)`` from their ``d(t)`` rows ``dist``.

    The same numbers as :func:`closest_encounter` on each pair, gathered for all pairs at once.
    """
    k, dce = _tce_index(dist)
    code = _followers(xy[i, k], direction[i, k], size[i], xy[j, k], direction[j, k], size[j])
    fields = zip(
        i.tolist(),
        j.tolist(),
        dce.tolist(),
        times[k].tolist(),
        arclength[i, k].tolist(),
        arclength[j, k].tolist(),
        xy[i, k].tolist(),
        xy[j, k].tolist(),
        (dce < d_thr).tolist(),
        code.tolist(),
        strict=True,
    )
    return [
        Encounter(
            agents[a].id,
            agents[b].id,
            d,
            t,
            la,
            lb,
            tuple(pa),
            tuple(pb),
            hit,
            _follower_id(agents[a].id, agents[b].id, rear),
        )
        for a, b, d, t, la, lb, pa, pb, hit, rear in fields
    ]


def collision_encounters(
    agents: Sequence[Agent],
    config: ShadowingConfig,
    *,
    arclength: NDArray[np.float64] | None = None,
    groups: NDArray[np.intp] | None = None,
) -> list[Encounter]:
    """Return the encounters of every pair of ``agents`` that has a collision point.

    Gives the same encounters as :func:`closest_encounter` on every pair (i < j, in input
    order), but culls cheaply first, exactly (no encounter with ``DCE < d_thr`` is lost):

    1. pairs whose padded bounding boxes of predicted footprints do not meet
       (:func:`_candidate_pairs`);
    2. (pair, time) entries whose centre distance minus both half diagonals is at least
       ``d_thr``;
    3. entries whose separating-axis gap (:func:`rs_gym.footprint.separation_lower_bound`) is
       at least ``d_thr``.

    Culling uses ``d_thr + TCE_TOLERANCE``: every culled entry is at least that far, so the
    shapely footprint distance is needed only at the remaining entries: if their minimum is
    below ``d_thr`` it is the true DCE, and no culled entry is within ``TCE_TOLERANCE`` of it,
    so the first remaining entry within the tolerance is the true TCE. Of a pair whose
    footprints surely overlap at some entry, only the entries up to the first such one are
    measured (:func:`_entry_distances`).

    Args:
        agents: All agents of the scene (ego included), unique ids.
        config: Horizon, time step and ``d_thr``.
        arclength: ``(n, T)`` predicted arc lengths at ``config.times`` to use instead of the
            constant-speed prediction (behaviour hypotheses, :mod:`rs_gym.behaviour`).
        groups: ``(n,)`` group of every entry; pairs within one group (hypotheses of one
            agent) are skipped.

    Returns:
        The colliding pairs' encounters, ordered by (i, j).
    """
    if len(agents) < 2:
        return []
    times = _times(config)
    d_thr = config.d_thr
    reach = d_thr + TCE_TOLERANCE  # culled entries are at least this far: never the TCE
    arclength, xy, direction = predict_poses(agents, times, arclength)
    size = np.array([[a.length, a.width] for a in agents])
    radius = half_diagonal(size[:, 0], size[:, 1])

    pi, pj = _candidate_pairs(xy, radius, reach)
    if groups is not None:
        other = groups[pi] != groups[pj]
        pi, pj = pi[other], pj[other]
    if len(pi) == 0:
        return []
    centre = np.linalg.norm(xy[pi] - xy[pj], axis=-1)  # (pairs, T)
    rows, cols = np.nonzero(centre - (radius[pi] + radius[pj])[:, None] < reach)
    a, b = pi[rows], pj[rows]
    bound = separation_lower_bound(
        xy[a, cols], direction[a, cols], size[a], xy[b, cols], direction[b, cols], size[b]
    )
    near = bound < reach
    if not np.any(near):
        return []
    rows, cols, a, b, bound = rows[near], cols[near], a[near], b[near], bound[near]

    def footprint_distances(mask: NDArray[np.bool_]) -> NDArray[np.float64]:
        return _footprint_distances(xy, direction, size, a[mask], b[mask], cols[mask])

    dist = _entry_distances(len(pi), len(times), rows, cols, bound, footprint_distances)
    colliding = np.nonzero(dist.min(axis=1) < d_thr)[0]
    return _colliding_encounters(
        agents,
        pi[colliding],
        pj[colliding],
        dist[colliding],
        times,
        arclength,
        xy,
        direction,
        size,
        d_thr,
    )
