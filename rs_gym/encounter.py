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

import dataclasses
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import shapely
from numpy.typing import NDArray

from rs_gym import _kernels
from rs_gym.agent import Agent
from rs_gym.config import (
    MAX_ARRAY_BYTES,
    ROW_STEP_BYTES,
    ShadowingConfig,
    check_scene_arrays,
    scene_array_bytes,
)
from rs_gym.footprint import (
    corner_polygons,
    footprint_corners,
    footprint_polygons,
    half_diagonal,
    rectangle_gaps,
    separation_gaps,
)
from rs_gym.prediction import compiled_poses, predict_poses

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
            _make(CollisionPoint, _POINT_FIELDS, (self.b, self.l_a, self.xy_a, self.tce, self.dce)),
            _make(CollisionPoint, _POINT_FIELDS, (self.a, self.l_b, self.xy_b, self.tce, self.dce)),
        )


_T = TypeVar("_T")
_POINT_FIELDS = tuple(f.name for f in dataclasses.fields(CollisionPoint))  # positional order
_ENCOUNTER_FIELDS = tuple(f.name for f in dataclasses.fields(Encounter))


def _make(cls: type[_T], names: tuple[str, ...], values: tuple[Any, ...]) -> _T:
    """Return ``cls(*values)`` for a frozen dataclass whose ``__init__`` only sets ``names``.

    The same instance (fields, ``==``, ``hash``, pickling), built in one dict update instead of
    one ``object.__setattr__`` per field: the filter builds hundreds per call in dense scenes.
    """
    made = object.__new__(cls)
    made.__dict__.update(zip(names, values, strict=True))
    return made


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
        is_behind: NDArray[np.bool_] = (along < -0.5 * length) & (np.abs(across) < reach)
        return is_behind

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

    Examples:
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


_TINY_SCENE = 6  # up to this many agents, test the box pairs in plain Python
_SMALL_SCENE = 256  # up to this many agents, test the box pairs in numpy instead of an STRtree
_CHUNKED = 4096  # from this many (pair, time) entries on, cull by chunks of the horizon first
_CHUNK = 9  # time steps per chunk
_OVERLAP = 1e-9  # [m] a separating-axis gap below -_OVERLAP marks a (surely) overlapping entry
_SLACK = 1e-9  # x (1 + largest |coordinate|) [m]: rounding allowance of the closed-form values


@functools.lru_cache(maxsize=16)
def _times(config: ShadowingConfig) -> NDArray[np.float64]:
    """Return ``config.times``, built once per (hashable, frozen) config; read-only."""
    times = config.times
    times.setflags(write=False)
    return times


@functools.lru_cache(maxsize=16)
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
    pad = radius + 0.5 * d_thr
    x, y = xy[..., 0], xy[..., 1]  # (n, T) each: reductions along the contiguous-ish last axis
    x_lo, x_hi, y_lo, y_hi = (
        x.min(axis=1) - pad,
        x.max(axis=1) + pad,
        y.min(axis=1) - pad,
        y.max(axis=1) + pad,
    )
    n = len(xy)
    # STRtree.query returns the pairs whose envelopes intersect, touching included:
    # lo_i <= hi_j and lo_j <= hi_i on both axes.
    if n <= _TINY_SCENE:  # a few pairs: plain Python on the boxes
        boxes = list(zip(x_lo.tolist(), x_hi.tolist(), y_lo.tolist(), y_hi.tolist(), strict=True))
        found = [
            (i, j)
            for i in range(n)
            for j in range(i + 1, n)
            if boxes[i][0] <= boxes[j][1]
            and boxes[j][0] <= boxes[i][1]
            and boxes[i][2] <= boxes[j][3]
            and boxes[j][2] <= boxes[i][3]
        ]
        pairs = np.array(found, dtype=np.intp).reshape(-1, 2)
        return pairs[:, 0], pairs[:, 1]
    if n <= _SMALL_SCENE:
        left, right = _all_pairs(n)
        meet = (x_lo[left] <= x_hi[right]) & (x_lo[right] <= x_hi[left])
        meet &= (y_lo[left] <= y_hi[right]) & (y_lo[right] <= y_hi[left])
        return left[meet], right[meet]
    lo = np.stack([x_lo, y_lo], axis=1)
    hi = np.stack([x_hi, y_hi], axis=1)
    boxes = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    left, right = shapely.STRtree(boxes).query(boxes)
    keep = left < right
    left, right = left[keep], right[keep]
    order = np.lexsort((right, left))
    return left[order], right[order]


def _near_entries(
    z: NDArray[np.complex128],
    radius: NDArray[np.float64],
    pi: NDArray[np.intp],
    pj: NDArray[np.intp],
    reach: float,
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Return the (pair, time) entries whose centres are closer than both radii plus ``reach``.

    Other entries' footprints are at least ``reach`` apart. ``z`` holds the predicted centres
    ``(n, T)`` as complex numbers; rows index the pairs ``pi, pj``, sorted by pair, then time.
    In large scenes the horizon is first cut into chunks of ``_CHUNK`` steps whose padded
    boxes of centres must meet (the same entries, fewer distances).
    """
    lim = radius[pi] + radius[pj] + reach
    n_times = z.shape[1]
    if len(pi) * n_times <= _CHUNKED:
        delta = z[pi] - z[pj]
        rows, times = (delta.real**2 + delta.imag**2 < (lim * lim)[:, None]).nonzero()
        return rows, times
    edges = np.arange(0, n_times, _CHUNK)  # chunk k: steps edges[k] ... edges[k + 1] - 1
    pad = (radius + 0.5 * reach)[:, None]
    x, y = z.real, z.imag
    x_lo = np.minimum.reduceat(x, edges, axis=1) - pad
    x_hi = np.maximum.reduceat(x, edges, axis=1) + pad
    y_lo = np.minimum.reduceat(y, edges, axis=1) - pad
    y_hi = np.maximum.reduceat(y, edges, axis=1) + pad
    meet = (x_lo[pi] <= x_hi[pj]) & (x_lo[pj] <= x_hi[pi])
    meet &= (y_lo[pi] <= y_hi[pj]) & (y_lo[pj] <= y_hi[pi])
    pair, chunk = meet.nonzero()
    # The entries of the chunks that meet, by flat index into z (1-D takes are the fast ones).
    col = chunk[:, None] * _CHUNK + np.arange(_CHUNK)  # (K, _CHUNK)
    ragged = n_times % _CHUNK != 0
    if ragged:
        col = np.minimum(col, n_times - 1)  # the last chunk's missing steps: dropped below
    flat = z.ravel()
    delta = flat[(pi[pair] * n_times)[:, None] + col] - flat[(pj[pair] * n_times)[:, None] + col]
    close = delta.real**2 + delta.imag**2 < (lim[pair] ** 2)[:, None]
    if ragged:
        close &= chunk[:, None] * _CHUNK + np.arange(_CHUNK) < n_times
    k, j = close.nonzero()
    return pair[k], col[k, j]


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
    if _kernels.ENABLED:  # the same corners (bit for bit), gathered in one compiled loop
        polygons = corner_polygons(_kernels.entry_corners(xy, direction, size, a, b, cols))
        measured: NDArray[np.float64] = shapely.distance(polygons[:m], polygons[m:])
        return measured
    n_times = xy.shape[1]
    agent = np.concatenate([a, b])
    flat = agent * n_times + np.concatenate([cols, cols])
    inverse = None
    if m > 32:
        flat, inverse = np.unique(flat, return_inverse=True)
        agent = flat // n_times
    # xy[agent, time] and direction[agent, time], gathered as complex numbers (the same values).
    centre = xy.view(np.complex128).ravel()[flat].view(np.float64).reshape(-1, 2)
    heading = direction.view(np.complex128).ravel()[flat].view(np.float64).reshape(-1, 2)
    polygons = footprint_polygons(centre, heading, size[agent, 0], size[agent, 1])
    if inverse is not None:
        polygons = polygons[inverse]
    distance: NDArray[np.float64] = shapely.distance(polygons[:m], polygons[m:])
    return distance


def _first_vertex_inside(
    z_a: NDArray[np.complex128],
    u_a: NDArray[np.complex128],
    length_a: NDArray[np.float64],
    width_a: NDArray[np.float64],
    z_b: NDArray[np.complex128],
    u_b: NDArray[np.complex128],
    length_b: NDArray[np.float64],
    width_b: NDArray[np.float64],
    margin: float,
) -> NDArray[np.bool_]:
    """Return where one footprint's first corner lies inside the other by more than ``margin``.

    Half sizes; complex centres and headings. The first corner is ``xy - fwd - left``
    (:func:`rs_gym.footprint.footprint_corners`, the first vertex of the polygon's ring).
    Where it lies inside the other footprint, GEOS's distance is exactly 0.0: it first tests
    the first vertex of each geometry against the other with its robust point-in-polygon
    test (``DistanceOp::computeContainmentDistance``).
    """

    def inside(
        z: NDArray[np.complex128],
        u: NDArray[np.complex128],
        length: NDArray[np.float64],
        width: NDArray[np.float64],
        zo: NDArray[np.complex128],
        uo: NDArray[np.complex128],
        length_o: NDArray[np.float64],
        width_o: NDArray[np.float64],
    ) -> NDArray[np.bool_]:
        corner = z - u * length - (1j * u) * width
        local = (corner - zo) * uo.conjugate()
        return (np.abs(local.real) < length_o - margin) & (np.abs(local.imag) < width_o - margin)

    return inside(z_a, u_a, length_a, width_a, z_b, u_b, length_b, width_b) | inside(
        z_b, u_b, length_b, width_b, z_a, u_a, length_a, width_a
    )


def _entry_distances(
    n_pairs: int,
    n_times: int,
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
    bound: NDArray[np.float64],
    footprint_distances: Callable[[NDArray[np.bool_]], NDArray[np.float64]],
    within: float | None = None,
    proven: NDArray[np.bool_] | None = None,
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

    With ``within`` (``TCE_TOLERANCE`` plus a rounding allowance), of a pair with such a zero
    only the entries whose bound is at most ``within`` are measured before it: a bound is at
    most the distance, so any other entry is more than ``TCE_TOLERANCE`` from the pair's DCE
    of 0 and cannot be its TCE (the unconfirmed case measures them all, as above).

    ``proven`` marks the pairs with an entry where shapely's distance is 0.0 for certain
    (:func:`_first_vertex_inside`): their DCE is 0.0, and at the first clearly overlapping
    entry shapely's distance is at most rounding (GEOS finds the crossing of the boundaries
    exactly or measures a vertex that lies on the other's edge), within ``TCE_TOLERANCE`` of
    that DCE, so that entry is their TCE unless an earlier one (measured) is. It is set to
    0.0 without measuring.
    """
    overlap = bound < -_OVERLAP
    first = np.full(n_pairs, n_times)
    r_over, c_over = rows[overlap], cols[overlap]
    is_first = np.ones(len(r_over), dtype=bool)
    is_first[1:] = r_over[1:] != r_over[:-1]
    first[r_over[is_first]] = c_over[is_first]
    todo = cols <= first[rows]
    if within is not None:
        todo &= (first[rows] == n_times) | (bound <= within)
    known = None
    if proven is not None:
        known = todo & proven[rows] & (cols == first[rows])
        todo &= ~known
    return _measure_entries(n_times, rows, cols, todo, known, first, footprint_distances)


def _measure_entries(
    n_times: int,
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
    todo: NDArray[np.bool_],
    known: NDArray[np.bool_] | None,
    first: NDArray[np.intp],
    footprint_distances: Callable[[NDArray[np.bool_]], NDArray[np.float64]],
) -> NDArray[np.float64]:
    """Return :func:`_entry_distances`' array from its choice of entries.

    ``todo``: the entries shapely measures; ``known``: the proven zeros; ``first``: every
    pair's first surely overlapping step (``n_times`` if none). A pair whose distance there
    is not 0.0 (unconfirmed) gets its remaining entries measured.
    """
    n_pairs = len(first)
    dist = np.full((n_pairs, n_times), np.inf)
    if known is not None:
        dist[rows[known], cols[known]] = 0.0
    if todo.any():
        dist[rows[todo], cols[todo]] = footprint_distances(todo)
    stop = first < n_times
    unconfirmed = np.zeros(n_pairs, dtype=bool)
    unconfirmed[stop] = dist[stop, first[stop]] != 0.0
    if unconfirmed.any():
        rest = ~todo & unconfirmed[rows]
        dist[rows[rest], cols[rest]] = footprint_distances(rest)
    return dist


@dataclass
class _Colliding:
    """A scene's colliding pairs as arrays: what :func:`collision_encounters` returns, unbuilt.

    The filter needs only the arrays for the reachability intervals (:meth:`first_points`);
    the :class:`Encounter` objects are built on first use (:meth:`encounters`).
    """

    agents: Sequence[Agent]
    i: NDArray[np.intp]
    j: NDArray[np.intp]
    dce: NDArray[np.float64]
    tce: NDArray[np.float64]
    l_i: NDArray[np.float64]
    l_j: NDArray[np.float64]
    xy_i: NDArray[np.float64]
    xy_j: NDArray[np.float64]
    hit: NDArray[np.bool_]
    code: NDArray[np.int8]
    _built: list[Encounter] | None = None

    def __len__(self) -> int:
        return len(self.i)

    def encounters(self) -> list[Encounter]:
        """Return the :class:`Encounter` of every pair, ordered by (i, j) (built once)."""
        if self._built is None:
            ids = [a.id for a in self.agents]
            self._built = [
                _make(
                    Encounter,
                    _ENCOUNTER_FIELDS,
                    (
                        ids[a],
                        ids[b],
                        d,
                        t,
                        la,
                        lb,
                        tuple(pa),
                        tuple(pb),
                        hit,
                        _follower_id(ids[a], ids[b], rear),
                    ),
                )
                for a, b, d, t, la, lb, pa, pb, hit, rear in zip(
                    self.i.tolist(),
                    self.j.tolist(),
                    self.dce.tolist(),
                    self.tce.tolist(),
                    self.l_i.tolist(),
                    self.l_j.tolist(),
                    self.xy_i.tolist(),
                    self.xy_j.tolist(),
                    self.hit.tolist(),
                    self.code.tolist(),
                    strict=True,
                )
            ]
        return self._built

    def first_points(
        self, horizon: float, rear_end: str
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], list[str | None]]:
        """Return ``(lo, hi, blocked_by)`` of the reachability step, from the arrays.

        :func:`rs_gym.reachability.reachability_intervals` of
        :func:`rs_gym.reachability.collision_points_by_agent`: every agent's first collision
        point by ``(l, tce, other id)`` as there, the same numbers without building any point.
        """
        agents = self.agents
        lo = np.array([a.s for a in agents], dtype=float)
        speed = np.array([a.speed for a in agents], dtype=float)
        ids = [a.id for a in agents]
        if _kernels.ENABLED:
            fields = (self.i, self.j, self.l_i, self.l_j, self.tce, self.code)
            follower = rear_end == "follower"
            hi, by, tied = _kernels.first_points(*fields, _UNRANKED, lo, speed, horizon, follower)
            if tied:  # two points at the same (l, tce): the other's id decides
                rank = _id_ranks(ids)
                hi, by, _ = _kernels.first_points(*fields, rank, lo, speed, horizon, follower)
            return lo, hi, [None if k < 0 else ids[k] for k in by.tolist()]
        hi = lo + speed * horizon
        blocked_by: list[str | None] = [None] * len(agents)
        if not len(self.i):
            return lo, hi, blocked_by
        owner = np.concatenate([self.i, self.j])
        other = np.concatenate([self.j, self.i])
        l = np.concatenate([self.l_i, self.l_j])  # noqa: E741
        tce = np.concatenate([self.tce, self.tce])
        rank = _id_ranks(ids)
        if rear_end == "follower":  # a rear end's leader gets no point (collision_points_by_agent)
            keep = np.concatenate([self.code != -1, self.code != 1])
            owner, other, l, tce = owner[keep], other[keep], l[keep], tce[keep]  # noqa: E741
        order = np.lexsort((rank[other], tce, l, owner))
        owner, other, l = owner[order], other[order], l[order]  # noqa: E741
        first = np.concatenate([[True], owner[1:] != owner[:-1]])
        hi[owner[first]] = l[first]
        for k, by in zip(owner[first].tolist(), other[first].tolist(), strict=True):
            blocked_by[k] = ids[by]
        return lo, hi, blocked_by


_UNRANKED = np.empty(0, dtype=np.intp)  # first_points' kernel: no id ranks (unless tied)


def _id_ranks(ids: Sequence[str]) -> NDArray[np.intp]:
    """Return every id's rank in sorted order (the tie-break of two points at one place)."""
    rank = np.empty(len(ids), dtype=np.intp)
    rank[sorted(range(len(ids)), key=ids.__getitem__)] = np.arange(len(ids))
    return rank


def _colliding(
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
) -> _Colliding:
    """Gather the encounters of pairs ``(i, j)`` from their ``d(t)`` rows ``dist``.

    The same numbers as :func:`closest_encounter` on each pair, for all pairs at once.
    """
    k, dce = _tce_index(dist)
    code = _followers(xy[i, k], direction[i, k], size[i], xy[j, k], direction[j, k], size[j])
    return _Colliding(
        agents,
        i,
        j,
        dce,
        times[k],
        arclength[i, k],
        arclength[j, k],
        xy[i, k],
        xy[j, k],
        dce < d_thr,
        code,
    )


def _none(agents: Sequence[Agent]) -> _Colliding:
    """Return the :class:`_Colliding` of a scene without colliding pairs."""
    empty = np.empty(0)
    pairs = np.empty(0, dtype=np.intp)
    return _Colliding(
        agents,
        pairs,
        pairs,
        empty,
        empty,
        empty,
        empty,
        np.empty((0, 2)),
        np.empty((0, 2)),
        np.empty(0, dtype=bool),
        np.empty(0, dtype=np.int8),
    )


def collision_encounters(
    agents: Sequence[Agent],
    config: ShadowingConfig,
    *,
    arclength: NDArray[np.float64] | None = None,
    groups: NDArray[np.intp] | None = None,
) -> list[Encounter]:
    """Return the encounters of every pair of ``agents`` that has a collision point.

    Gives the same encounters as :func:`closest_encounter` on every pair (i < j, in input
    order), bit for bit, but measures shapely distances only where they can matter. Culling,
    exact (no encounter with ``DCE < d_thr`` is lost):

    1. in larger scenes, pairs whose padded bounding boxes of predicted centres do not meet
       (:func:`_candidate_pairs`), then chunks of the horizon whose boxes do not meet and
       (pair, time) entries whose centre distance minus both half diagonals is at least
       ``d_thr`` (:func:`_near_entries`);
    2. entries whose separating-axis gap (:func:`rs_gym.footprint.separation_gaps`, at most
       the footprint distance) is at least ``d_thr`` (in small scenes on every entry).

    Culling uses ``d_thr + TCE_TOLERANCE``: every culled entry is at least that far, so it is
    neither the DCE of a colliding pair nor within ``TCE_TOLERANCE`` of it. Of the rest:

    - a pair whose footprints surely overlap somewhere (gap below ``-1e-9``) has DCE 0; only
      the entries up to the first such one whose gap is within the tolerance can be its TCE,
      and where one footprint's first corner lies inside the other somewhere (GEOS then
      returns exactly 0.0, :func:`_first_vertex_inside`) that first overlap is its TCE
      without measuring it; else shapely confirms the 0 (:func:`_entry_distances`);
    - for the other pairs the closed-form rectangle distances (equal to shapely's to
      rounding, :func:`rs_gym.footprint.rectangle_gaps`) pick the entries within
      ``TCE_TOLERANCE`` plus the rounding allowance of their minimum, which shapely measures.

    With :data:`rs_gym._kernels.ENABLED` (numba) the poses, the culling and the choice of
    entries run in compiled kernels (:func:`_collide_compiled`: the same entries measured,
    the same encounters); the numpy code here is the reference.

    Args:
        agents: All agents of the scene (ego included), unique ids.
        config: Horizon, time step and ``d_thr``.
        arclength: ``(n, T)`` predicted arc lengths at ``config.times`` to use instead of the
            constant-speed prediction (behaviour hypotheses, :mod:`rs_gym.behaviour`).
        groups: ``(n,)`` group of every entry; pairs within one group (hypotheses of one
            agent) are skipped.

    Returns:
        The colliding pairs' encounters, ordered by (i, j).

    Raises:
        ValueError: If the arrays would take more than about 1 GB
            (:func:`rs_gym.config.check_scene_arrays`, counted on the agents or rows given and
            then on the candidate pairs, before either is allocated).
    """
    return _collide(agents, config, arclength=arclength, groups=groups).encounters()


def _collide(
    agents: Sequence[Agent],
    config: ShadowingConfig,
    *,
    arclength: NDArray[np.float64] | None = None,
    groups: NDArray[np.intp] | None = None,
) -> _Colliding:
    """Return :func:`collision_encounters` as arrays (:class:`_Colliding`)."""
    if len(agents) < 2:
        return _none(agents)
    times = _times(config)
    if len(times) * len(agents) * ROW_STEP_BYTES > MAX_ARRAY_BYTES:  # before the poses
        check_scene_arrays("risk shadowing's encounters", len(agents), 0, len(times))
    d_thr = config.d_thr
    reach = d_thr + TCE_TOLERANCE  # culled entries are at least this far: never the TCE
    largest = None
    if _kernels.ENABLED:
        arclength, xy, direction, largest = compiled_poses(agents, times, arclength)
    else:
        arclength, xy, direction = predict_poses(agents, times, arclength)
    size = np.array([[a.length, a.width] for a in agents])
    radius = half_diagonal(size[:, 0], size[:, 1])

    if len(agents) <= _TINY_SCENE:  # a few pairs: their entries are culled one by one below
        pi, pj = _all_pairs(len(agents))
    else:
        pi, pj = _candidate_pairs(xy, radius, reach)
    if groups is not None:
        other = groups[pi] != groups[pj]
        pi, pj = pi[other], pj[other]
    if len(pi) == 0:
        return _none(agents)
    if scene_array_bytes(len(agents), len(pi), len(times)) > MAX_ARRAY_BYTES:
        check_scene_arrays("risk shadowing's encounters", len(agents), len(pi), len(times))
    if largest is not None:  # compiled: one pass
        return _collide_compiled(
            agents, pi, pj, times, arclength, xy, direction, size, largest, d_thr
        )
    z = xy.view(np.complex128)[..., 0]  # (n, T) centres as x + iy
    u = direction.view(np.complex128)[..., 0]
    length, width = 0.5 * size[:, 0], 0.5 * size[:, 1]
    if len(pi) * len(times) <= _CHUNKED:  # few entries: the separating axes on all of them
        li, wi, lj, wj = (v[:, None] for v in (length[pi], width[pi], length[pj], width[pj]))
        gaps = separation_gaps(z[pi], u[pi], li, wi, z[pj], u[pj], lj, wj)
        rows, cols = (gaps < reach).nonzero()
        if not len(rows):
            return _none(agents)
        bound, a, b = gaps[rows, cols], pi[rows], pj[rows]
    else:
        rows, cols = _near_entries(z, radius, pi, pj, reach)
        a, b = pi[rows], pj[rows]
        at_a, at_b = a * len(times) + cols, b * len(times) + cols
        zf, uf = z.ravel(), u.ravel()
        bound = separation_gaps(
            zf[at_a], uf[at_a], length[a], width[a], zf[at_b], uf[at_b], length[b], width[b]
        )
        near = bound < reach
        if not near.any():
            return _none(agents)
        rows, cols, a, b, bound = rows[near], cols[near], a[near], b[near], bound[near]
    slack = _SLACK * (1.0 + float(np.abs(xy).max()))
    # A pair whose footprints surely overlap somewhere has DCE 0: `within` below keeps only
    # its entries that may be its TCE. For the others the closed-form distances (within
    # `slack` of shapely's) pick the entries that may be the DCE or the TCE.
    sure = np.zeros(len(pi), dtype=bool)
    sure[rows[bound < -_OVERLAP]] = True
    loose = (~sure[rows]).nonzero()[0]
    if len(loose):
        r, ea, eb = rows[loose], a[loose], b[loose]
        at_a, at_b = ea * len(times) + cols[loose], eb * len(times) + cols[loose]
        zf, uf = z.ravel(), u.ravel()
        estimate = rectangle_gaps(
            zf[at_a], uf[at_a], length[ea], width[ea], zf[at_b], uf[at_b], length[eb], width[eb]
        )
        first = np.concatenate([[True], r[1:] != r[:-1]]).nonzero()[0]
        least = np.empty(len(pi))
        least[r[first]] = np.minimum.reduceat(estimate, first)
        least = least[r]
        drop = (estimate > least + (TCE_TOLERANCE + 2.0 * slack)) | (least >= d_thr + slack)
        if drop.any():
            keep = np.ones(len(rows), dtype=bool)
            keep[loose[drop]] = False
            rows, cols, a, b, bound = rows[keep], cols[keep], a[keep], b[keep], bound[keep]

    # Only the pairs still holding entries may collide: number them 0, 1, ...
    if not len(rows):
        return _none(agents)
    start = np.concatenate([[True], rows[1:] != rows[:-1]])
    present = rows[start]
    rows = np.cumsum(start) - 1
    pi, pj = pi[present], pj[present]

    proven = None
    deep = (bound < -_OVERLAP).nonzero()[0]
    if len(deep):  # pairs shown to be at distance 0.0 somewhere, without shapely
        da, db, dc = a[deep], b[deep], cols[deep]
        at_a, at_b = da * len(times) + dc, db * len(times) + dc
        zf, uf = z.ravel(), u.ravel()
        inside = _first_vertex_inside(
            zf[at_a],
            uf[at_a],
            length[da],
            width[da],
            zf[at_b],
            uf[at_b],
            length[db],
            width[db],
            _OVERLAP + slack,
        )
        proven = np.zeros(len(pi), dtype=bool)
        proven[rows[deep[inside]]] = True

    def footprint_distances(mask: NDArray[np.bool_]) -> NDArray[np.float64]:
        return _footprint_distances(xy, direction, size, a[mask], b[mask], cols[mask])

    dist = _entry_distances(
        len(pi), len(times), rows, cols, bound, footprint_distances, TCE_TOLERANCE + slack, proven
    )
    colliding = (dist.min(axis=1) < d_thr).nonzero()[0]
    return _colliding(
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


def _collide_compiled(
    agents: Sequence[Agent],
    pi: NDArray[np.intp],
    pj: NDArray[np.intp],
    times: NDArray[np.float64],
    arclength: NDArray[np.float64],
    xy: NDArray[np.float64],
    direction: NDArray[np.float64],
    size: NDArray[np.float64],
    largest: float,
    d_thr: float,
) -> _Colliding:
    """:func:`_collide`'s steps after the candidate pairs, in the compiled kernels.

    The same culling and choice of entries (:func:`rs_gym._kernels.scene_entries`), the
    same shapely distances and :func:`_measure_entries`' rule for an unconfirmed overlap, and
    :func:`_colliding`'s encounters (:func:`rs_gym._kernels.closest_rows`).
    """
    slack = _SLACK * (1.0 + largest)
    reach = d_thr + TCE_TOLERANCE
    present, rows, cols, todo, known, first = _kernels.scene_entries(
        xy, direction, size, pi, pj, reach, _OVERLAP, TCE_TOLERANCE, slack, d_thr
    )
    if not len(rows):
        return _none(agents)
    pi, pj = pi[present], pj[present]
    a, b = pi[rows], pj[rows]

    def measured(mask: NDArray[np.bool_]) -> NDArray[np.float64]:
        return _footprint_distances(xy, direction, size, a[mask], b[mask], cols[mask])

    dist, unconfirmed = _kernels.fill_distances(
        len(times), rows, cols, todo, known, first, measured(todo)
    )
    if unconfirmed.any():  # never seen (see _entry_distances): measure their other entries
        rest = ~todo & unconfirmed[rows]
        dist[rows[rest], cols[rest]] = measured(rest)
    i, j, dce, tce, l_i, l_j, xy_i, xy_j, code = _kernels.closest_rows(
        dist, pi, pj, times, arclength, xy, direction, size, d_thr, TCE_TOLERANCE, _SAME_DIRECTION
    )
    return _Colliding(
        agents, i, j, dce, tce, l_i, l_j, xy_i, xy_j, np.ones(len(i), dtype=bool), code
    )
