"""The numba kernels of :mod:`rs_gym._kernels` (imported by it on first use; needs numba).

The semantics, the exactness argument and the switch are in :mod:`rs_gym._kernels`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np

# Constants of the numpy rectangles (rs_gym.footprint.rectangles_of), frozen into the kernels.
from rs_gym.footprint import _DEGENERATE, _FEW_VERTICES

__all__ = [
    "areas_near",
    "closest_rows",
    "entry_corners",
    "fill_distances",
    "first_points",
    "poses",
    "rectangles_near",
    "scene_entries",
]

_F = TypeVar("_F", bound=Callable[..., Any])


def _jit(function: _F) -> _F:
    """Compile ``function`` with numba on its first call (no fast-math, cached on disk)."""
    return cast("_F", numba.njit(cache=True, nogil=True)(function))


@_jit
def _separation_gap(
    z_a: complex,
    u_a: complex,
    length_a: float,
    width_a: float,
    z_b: complex,
    u_b: complex,
    length_b: float,
    width_b: float,
) -> float:
    """One :func:`rs_gym.footprint.separation_gaps` value (half sizes), the same operations."""
    delta = z_b - z_a
    back_a, back_b = u_a.conjugate(), u_b.conjugate()
    turn = u_b * back_a
    cos, sin = abs(turn.real), abs(turn.imag)
    in_a = delta * back_a
    in_b = delta * back_b
    return max(
        max(
            abs(in_a.real) - length_a - length_b * cos - width_b * sin,
            abs(in_a.imag) - width_a - length_b * sin - width_b * cos,
        ),
        max(
            abs(in_b.real) - length_b - length_a * cos - width_a * sin,
            abs(in_b.imag) - width_b - length_a * sin - width_a * cos,
        ),
    )


@_jit
def _corner_square(
    centre: complex, rotate: complex, length: float, width: float, box_l: float, box_w: float
) -> float:
    """The least squared distance of a rectangle's corners to a box (``rectangle_gaps``' loop)."""
    least = np.inf
    for sign_l, sign_w in ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)):
        corner = centre + complex(length * sign_l, width * sign_w) * rotate
        out_x = max(abs(corner.real) - box_l, 0.0)
        out_y = max(abs(corner.imag) - box_w, 0.0)
        least = min(least, out_x * out_x + out_y * out_y)
    return least


@_jit
def _rectangle_gap(
    z_a: complex,
    u_a: complex,
    length_a: float,
    width_a: float,
    z_b: complex,
    u_b: complex,
    length_b: float,
    width_b: float,
) -> float:
    """One :func:`rs_gym.footprint.rectangle_gaps` value (half sizes), the same operations."""
    if _separation_gap(z_a, u_a, length_a, width_a, z_b, u_b, length_b, width_b) <= 0.0:
        return 0.0
    delta = z_b - z_a
    back_a, back_b = u_a.conjugate(), u_b.conjugate()
    turn = u_b * back_a
    in_a, in_b = delta * back_a, delta * back_b
    least = min(
        _corner_square(in_a, turn, length_b, width_b, length_a, width_a),
        _corner_square(in_b, turn.conjugate(), length_a, width_a, length_b, width_b),
    )
    return float(np.sqrt(least))


@_jit
def _vertex_inside(
    z: complex,
    u: complex,
    length: float,
    width: float,
    z_o: complex,
    u_o: complex,
    length_o: float,
    width_o: float,
    margin: float,
) -> bool:
    """Whether the first corner of one footprint lies inside the other by more than ``margin``."""
    corner = z - u * length - (1j * u) * width
    local = (corner - z_o) * u_o.conjugate()
    return abs(local.real) < length_o - margin and abs(local.imag) < width_o - margin


@_jit
def _near_entries(
    z: np.ndarray,
    u: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
    radius: np.ndarray,
    pi: np.ndarray,
    pj: np.ndarray,
    reach: float,
    overlap: float,
    e_pair: np.ndarray,
    e_col: np.ndarray,
    e_bound: np.ndarray,
    sure: np.ndarray,
    fill: bool,
) -> int:
    """Count (``fill`` False) or write the entries :func:`scene_entries` keeps; return the count.

    Written: the pair, the step and the separating-axis gap of each, and ``sure`` for the pairs
    with a gap below ``-overlap``.
    """
    m = 0
    for p in range(pi.shape[0]):
        a, b = pi[p], pj[p]
        la, wa, lb, wb = length[a], width[a], length[b], width[b]
        lim = radius[a] + radius[b] + reach
        for t in range(z.shape[1]):
            delta = z[a, t] - z[b, t]
            if not delta.real * delta.real + delta.imag * delta.imag < lim * lim:
                continue
            gap = _separation_gap(z[a, t], u[a, t], la, wa, z[b, t], u[b, t], lb, wb)
            if gap < reach:
                if fill:
                    e_pair[m], e_col[m], e_bound[m] = p, t, gap
                    if gap < -overlap:
                        sure[p] = True
                m += 1
    return m


@_jit
def scene_entries(
    xy: np.ndarray,
    direction: np.ndarray,
    size: np.ndarray,
    pi: np.ndarray,
    pj: np.ndarray,
    reach: float,
    overlap: float,
    tolerance: float,
    slack: float,
    d_thr: float,
) -> tuple[np.ndarray, ...]:
    """Cull the (pair, time) entries of a scene and choose the ones shapely measures.

    The steps of :func:`rs_gym.encounter._collide` from the culling of the entries to the
    selection of :func:`rs_gym.encounter._entry_distances`, in one pass: an entry whose
    centres are at least both half diagonals plus ``reach`` apart, or whose separating-axis
    gap is at least ``reach``, is culled (its footprints are at least ``reach`` apart).

    Args:
        xy: ``(n, T, 2)`` predicted centres.
        direction: ``(n, T, 2)`` unit headings.
        size: ``(n, 2)`` lengths and widths.
        pi: ``(P,)`` first agent of every candidate pair.
        pj: ``(P,)`` second agent (``pi < pj``, pairs sorted).
        reach: ``d_thr + TCE_TOLERANCE``: entries at least this far are culled.
        overlap: A gap below ``-overlap`` is a sure overlap.
        tolerance: ``TCE_TOLERANCE``.
        slack: The rounding allowance of the closed-form values.
        d_thr: The collision threshold.

    Returns:
        ``(present, rows, cols, todo, known, first)``: the candidate pairs still holding
        entries (indices into ``pi``), and for their entries (sorted by pair, then time) the
        pair's new index and the time step, whether shapely measures it, whether it is a
        proven 0.0; and per kept pair its first surely overlapping step (``T`` if none).
    """
    n, n_times, n_pairs = xy.shape[0], xy.shape[1], pi.shape[0]
    z = np.empty((n, n_times), dtype=np.complex128)  # centres and headings as x + iy
    u = np.empty((n, n_times), dtype=np.complex128)
    for k in range(n):
        for t in range(n_times):
            z[k, t] = complex(xy[k, t, 0], xy[k, t, 1])
            u[k, t] = complex(direction[k, t, 0], direction[k, t, 1])
    length, width = 0.5 * size[:, 0], 0.5 * size[:, 1]
    radius = np.empty(n)
    for k in range(n):
        radius[k] = 0.5 * np.hypot(size[k, 0], size[k, 1])
    # Two passes over the entries: count the ones left, then fill.
    e_pair = np.empty(0, dtype=np.intp)
    e_col = np.empty(0, dtype=np.intp)
    e_bound = np.empty(0)
    sure = np.zeros(n_pairs, dtype=np.bool_)
    m = _near_entries(
        z, u, length, width, radius, pi, pj, reach, overlap, e_pair, e_col, e_bound, sure, False
    )
    e_pair = np.empty(m, dtype=np.intp)
    e_col = np.empty(m, dtype=np.intp)
    e_bound = np.empty(m)
    _near_entries(
        z, u, length, width, radius, pi, pj, reach, overlap, e_pair, e_col, e_bound, sure, True
    )
    # The pairs that do not surely overlap: keep the entries within the tolerance (plus the
    # allowance) of the pair's least closed-form distance, none if that is not below d_thr.
    estimate = np.empty(m)
    least = np.full(n_pairs, np.inf)
    for e in range(m):
        p = e_pair[e]
        if not sure[p]:
            a, b, t = pi[p], pj[p], e_col[e]
            estimate[e] = _rectangle_gap(
                z[a, t], u[a, t], length[a], width[a], z[b, t], u[b, t], length[b], width[b]
            )
            least[p] = min(least[p], estimate[e])
    within_least = tolerance + 2.0 * slack
    keep = np.ones(m, dtype=np.bool_)
    for e in range(m):
        p = e_pair[e]
        if not sure[p]:
            keep[e] = not (estimate[e] > least[p] + within_least or least[p] >= d_thr + slack)
    # Number the pairs still holding entries 0, 1, ... and collect their entries.
    new = np.full(n_pairs, -1, dtype=np.intp)
    present = np.empty(n_pairs, dtype=np.intp)
    count = 0
    k = 0
    for e in range(m):
        if keep[e]:
            p = e_pair[e]
            if new[p] < 0:
                new[p] = count
                present[count] = p
                count += 1
            e_pair[k], e_col[k], e_bound[k] = new[p], e_col[e], e_bound[e]
            k += 1
    rows, cols, bound = e_pair[:k].copy(), e_col[:k].copy(), e_bound[:k].copy()
    # A pair with a surely overlapping entry where a first corner lies inside the other
    # footprint is at distance 0.0 there (GEOS's containment test): proven.
    first = np.full(count, n_times, dtype=np.intp)
    proven = np.zeros(count, dtype=np.bool_)
    margin = overlap + slack
    for e in range(k):
        if bound[e] < -overlap:
            r, t = rows[e], cols[e]
            if first[r] == n_times:
                first[r] = t
            if not proven[r]:
                a, b = pi[present[r]], pj[present[r]]
                za, ua, zb, ub = z[a, t], u[a, t], z[b, t], u[b, t]
                la, wa, lb, wb = length[a], width[a], length[b], width[b]
                proven[r] = _vertex_inside(za, ua, la, wa, zb, ub, lb, wb, margin) or (
                    _vertex_inside(zb, ub, lb, wb, za, ua, la, wa, margin)
                )
    within = tolerance + slack
    todo = np.empty(k, dtype=np.bool_)
    known = np.zeros(k, dtype=np.bool_)
    for e in range(k):
        r, t = rows[e], cols[e]
        at = first[r]
        measure = t <= at and (at == n_times or bound[e] <= within)
        if measure and proven[r] and t == at:
            known[e] = True
            measure = False
        todo[e] = measure
    return present[:count].copy(), rows, cols, todo, known, first


@_jit
def rectangles_near(
    xy: np.ndarray,
    direction: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
    radius: np.ndarray,
    owner: np.ndarray,
    grow: np.ndarray,
    shrink: np.ndarray,
    n: int,
    d_thr: float,
    slack: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Rounds 2 and 3 of the overlap check on area rectangles (owner 0: the ego's).

    The loop form of :func:`rs_gym.shadowing._rectangles_near`'s numpy rounds.

    Returns:
        ``(near, undecided)`` per other agent (``owner - 1``): proven within ``d_thr`` of the
        ego's area, and decided neither way (no rectangle pair near enough to measure leaves
        an agent apart, not undecided).
    """
    mine = np.nonzero(owner == 0)[0]
    theirs = np.nonzero(owner != 0)[0]
    lower = np.full(n - 1, np.inf)
    upper = np.full(n - 1, np.inf)
    pairs_p = np.empty(len(mine) * len(theirs), dtype=np.intp)
    pairs_q = np.empty(len(mine) * len(theirs), dtype=np.intp)
    m = 0
    for q in theirs:
        reach_q = radius[q] + grow[q] + (d_thr + slack)
        for p in mine:
            reach = reach_q + (radius[p] + grow[p])
            delta = xy[q] - xy[p]
            if delta.real**2 + delta.imag**2 < reach * reach:
                gap = _separation_gap(
                    xy[p],
                    direction[p],
                    length[p],
                    width[p],
                    xy[q],
                    direction[q],
                    length[q],
                    width[q],
                )
                o = owner[q] - 1
                lower[o] = min(lower[o], gap - (grow[p] + grow[q]))
                if gap < -slack:
                    upper[o] = min(upper[o], shrink[p] + shrink[q])
                pairs_p[m], pairs_q[m] = p, q
                m += 1
    near = upper < d_thr - slack
    undecided = ~near & (lower < d_thr + slack)
    if m == 0:
        return near, undecided
    if undecided.any():  # round 3: the exact rectangle distances of the agents still open
        for o in range(n - 1):
            if undecided[o]:
                lower[o] = np.inf
        for e in range(m):
            p, q = pairs_p[e], pairs_q[e]
            o = owner[q] - 1
            if undecided[o]:
                dist = _rectangle_gap(
                    xy[p],
                    direction[p],
                    length[p],
                    width[p],
                    xy[q],
                    direction[q],
                    length[q],
                    width[q],
                )
                lower[o] = min(lower[o], dist - (grow[p] + grow[q]))
                upper[o] = min(upper[o], dist + shrink[p] + shrink[q])
        near = upper < d_thr - slack
        undecided &= ~near & (lower < d_thr + slack)
    return near, undecided


@_jit
def entry_corners(
    xy: np.ndarray,
    direction: np.ndarray,
    size: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    cols: np.ndarray,
) -> np.ndarray:
    """Return the footprint corners of agents ``a`` and then ``b`` at steps ``cols``.

    ``(2m, 4, 2)``: :func:`rs_gym.footprint.footprint_corners` of ``a[k]`` at ``cols[k]``
    (rows ``0 ... m - 1``), then of ``b[k]`` (rows ``m ... 2m - 1``); the same operations,
    so the same bits: corner ``(xy + f * forward) + s * left`` with signs ``f`` and ``s``.
    """
    m = a.shape[0]
    corners = np.empty((2 * m, 4, 2))
    forward_signs = (-1.0, 1.0, 1.0, -1.0)
    sideways_signs = (-1.0, -1.0, 1.0, 1.0)
    for r in range(2 * m):
        k = a[r] if r < m else b[r - m]
        t = cols[r] if r < m else cols[r - m]
        x, y = xy[k, t, 0], xy[k, t, 1]
        ux, uy = direction[k, t, 0], direction[k, t, 1]
        half_length, half_width = 0.5 * size[k, 0], 0.5 * size[k, 1]
        fx, fy = ux * half_length, uy * half_length
        lx, ly = (uy * -1.0) * half_width, (ux * 1.0) * half_width
        for c in range(4):
            corners[r, c, 0] = (x + forward_signs[c] * fx) + sideways_signs[c] * lx
            corners[r, c, 1] = (y + forward_signs[c] * fy) + sideways_signs[c] * ly
    return corners


@_jit
def fill_distances(
    n_times: int,
    rows: np.ndarray,
    cols: np.ndarray,
    todo: np.ndarray,
    known: np.ndarray,
    first: np.ndarray,
    measured: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Return the ``(pairs, T)`` distances (``inf`` where not measured) and the unconfirmed pairs.

    :func:`rs_gym.encounter._measure_entries`' array: the proven zeros (``known``) and shapely's
    ``measured`` values of the ``todo`` entries, in entry order. A pair is unconfirmed where its
    first surely overlapping step is not 0.0 (its other entries must then be measured too).
    """
    n_pairs = first.shape[0]
    dist = np.full((n_pairs, n_times), np.inf)
    j = 0
    for e in range(rows.shape[0]):
        if known[e]:
            dist[rows[e], cols[e]] = 0.0
        elif todo[e]:
            dist[rows[e], cols[e]] = measured[j]
            j += 1
    unconfirmed = np.zeros(n_pairs, dtype=np.bool_)
    for p in range(n_pairs):
        unconfirmed[p] = first[p] < n_times and dist[p, first[p]] != 0.0
    return dist, unconfirmed


@_jit
def closest_rows(
    dist: np.ndarray,
    pi: np.ndarray,
    pj: np.ndarray,
    times: np.ndarray,
    arclength: np.ndarray,
    xy: np.ndarray,
    direction: np.ndarray,
    size: np.ndarray,
    d_thr: float,
    tolerance: float,
    same_direction: float,
) -> tuple[np.ndarray, ...]:
    """Return the colliding pairs' encounters from their ``d(t)`` rows ``dist``.

    :func:`rs_gym.encounter._tce_index` and :func:`rs_gym.encounter._followers` (``size``:
    full lengths and widths) of the pairs whose DCE is below ``d_thr``: the fields of
    :func:`rs_gym.encounter._colliding`.

    Returns:
        ``(i, j, dce, tce, l_i, l_j, xy_i, xy_j, code)`` of the colliding pairs, in order.
    """
    n_pairs, n_times = dist.shape
    i = np.empty(n_pairs, dtype=np.intp)
    j = np.empty(n_pairs, dtype=np.intp)
    dce = np.empty(n_pairs)
    tce = np.empty(n_pairs)
    l_i = np.empty(n_pairs)
    l_j = np.empty(n_pairs)
    xy_i = np.empty((n_pairs, 2))
    xy_j = np.empty((n_pairs, 2))
    code = np.zeros(n_pairs, dtype=np.int8)
    m = 0
    for p in range(n_pairs):
        least = np.inf
        for t in range(n_times):
            least = min(least, dist[p, t])
        if not least < d_thr:
            continue
        limit = least + tolerance
        k = 0
        while not dist[p, k] <= limit:
            k += 1
        a, b = pi[p], pj[p]
        ax, ay, bx, by = xy[a, k, 0], xy[a, k, 1], xy[b, k, 0], xy[b, k, 1]
        ux, uy = direction[a, k, 0], direction[a, k, 1]
        vx, vy = direction[b, k, 0], direction[b, k, 1]
        reach = 0.5 * (size[a, 1] + size[b, 1])
        same = ux * vx + uy * vy >= same_direction
        ox, oy = ax - bx, ay - by  # a's centre seen from b
        along = ox * vx + oy * vy
        a_behind = along < -0.5 * size[b, 0] and abs(ox * vy - oy * vx) < reach
        along = -ox * ux + -oy * uy
        b_behind = along < -0.5 * size[a, 0] and abs(-ox * uy - -oy * ux) < reach
        i[m], j[m], dce[m], tce[m] = a, b, least, times[k]
        l_i[m], l_j[m] = arclength[a, k], arclength[b, k]
        xy_i[m, 0], xy_i[m, 1], xy_j[m, 0], xy_j[m, 1] = ax, ay, bx, by
        code[m] = 1 if same and a_behind else (-1 if same and b_behind else 0)
        m += 1
    return (
        i[:m].copy(),
        j[:m].copy(),
        dce[:m].copy(),
        tce[:m].copy(),
        l_i[:m].copy(),
        l_j[:m].copy(),
        xy_i[:m].copy(),
        xy_j[:m].copy(),
        code[:m].copy(),
    )


# Columns of a path's band table (rs_gym.footprint._Band.table; one row per vertex).
STATION, PX, PY, DX, DY, WEDGE, BENDS, SHARPS, TURNING = range(9)


@_jit
def _add_piece(
    rects: np.ndarray,
    m: int,
    a: complex,
    b: complex,
    width: float,
    owner: int,
    grow: float,
    shrink: float,
) -> tuple[int, bool]:
    """Write the rectangle of band segment ``a -> b`` as row ``m``; return ``(m + 1, exact)``."""
    delta = b - a
    length = abs(delta)
    exact = True
    if length < _DEGENERATE:
        exact = False
        length = 1.0
    rects[m, 0] = (0.5 * (a + b)).real
    rects[m, 1] = (0.5 * (a + b)).imag
    rects[m, 2] = (delta / length).real
    rects[m, 3] = (delta / length).imag
    rects[m, 4], rects[m, 5], rects[m, 6] = 0.5 * length, width, owner
    rects[m, 7], rects[m, 8] = grow, shrink
    return m + 1, exact


@_jit
def _bisect_right(band: np.ndarray, first: int, count: int, x: float) -> int:
    """``bisect.bisect_right`` on the stations of the band rows ``first ... first + count - 1``."""
    return int(np.searchsorted(band[first : first + count, STATION], x, side="right"))


@_jit
def _bisect_left(band: np.ndarray, first: int, count: int, x: float) -> int:
    """``bisect.bisect_left`` on the stations of the band rows ``first ... first + count - 1``."""
    return int(np.searchsorted(band[first : first + count, STATION], x, side="left"))


@_jit
def area_scans(
    agents: np.ndarray,
    band: np.ndarray,
    margin: float,
    spacing: float,
    mitre_slack: float,
) -> np.ndarray:
    """Return :func:`rs_gym.footprint.area_scans` as a table (one row per agent), same arithmetic.

    Args:
        agents: ``(n, 7)`` per agent: ``lo``, ``hi``, length, width, its path's first row in
            ``band``, its vertex count and its body margin (:func:`rs_gym.footprint.band_table`).
        band: The paths' band tables laid end to end (:attr:`rs_gym.footprint._Band.table`).
        margin: The areas' margin [m].
        spacing: Unused (``CURVE_SPACING``; the curve footprints sit at the turning vertices).
        mitre_slack: ``BUFFER_SLACK``.

    Returns:
        ``(n, 19)``: tail x, y, head x, y, first, stop, grown, width, grow, shrink, box
        (x0, y0, x1, y1), curve (0/1), the vertices ``v0``, ``v1`` whose turning ones carry
        footprints (path vertex indices ``v0 ... v1 - 1``: those in ``[lo, hi]``), the
        footprint count (2 + 2 per turning vertex there), low, high, sharp (0/1); first and
        stop as in the scan (vertex indices of the path).
    """
    n = agents.shape[0]
    out = np.zeros((n, 19))
    for k in range(n):
        low, high, length, agent_width = agents[k, 0], agents[k, 1], agents[k, 2], agents[k, 3]
        base, count = int(agents[k, 4]), int(agents[k, 5])
        half = 0.5 * length
        extra = margin + agents[k, 6]
        grown = half + extra
        width = 0.5 * agent_width + extra
        start, end = low - grown, high + grown
        top = count - 2  # the last segment
        i = _bisect_right(band, base, count, start)
        stop = _bisect_left(band, base, count, end)
        g = i - 1 if 0 < i <= top else (0 if i <= 0 else top)
        off = start - band[base + g, STATION]
        ax = band[base + g, PX] + off * band[base + g, DX]
        ay = band[base + g, PY] + off * band[base + g, DY]
        g = _bisect_right(band, base, count, end) - 1
        g = g if 0 <= g <= top else (0 if g < 0 else top)
        off = end - band[base + g, STATION]
        bx = band[base + g, PX] + off * band[base + g, DX]
        by = band[base + g, PY] + off * band[base + g, DY]
        sharp = False
        if stop <= i:  # one segment: the band is exactly this rectangle
            grow = shrink = 0.0
            ux, uy = bx - ax, by - ay
            norm = np.hypot(ux, uy)
            if norm > 0.0:
                ox, oy = width * abs(uy) / norm, width * abs(ux) / norm
            else:
                ox, oy = width, width
            x0, x1 = (ax, bx) if ax < bx else (bx, ax)
            y0, y1 = (ay, by) if ay < by else (by, ay)
        else:  # its vertices, and how far the joins reach out of them
            reach = band[base + i, WEDGE]
            x0, x1 = min(ax, bx), max(ax, bx)
            y0, y1 = min(ay, by), max(ay, by)
            for v in range(base + i, base + stop):
                reach = max(reach, band[v, WEDGE])
                x0, x1 = min(x0, band[v, PX]), max(x1, band[v, PX])
                y0, y1 = min(y0, band[v, PY]), max(y1, band[v, PY])
            grow = width * (reach + mitre_slack)
            straight = band[base + stop, BENDS] == band[base + i, BENDS]
            shrink = width * (mitre_slack if straight else 1.0)
            sharp = band[base + stop, SHARPS] != band[base + i, SHARPS]
            ox = oy = width + grow
        curve = False
        v0 = _bisect_left(band, base, count, low)  # the vertices in [low, high]
        v1 = _bisect_right(band, base, count, high)
        steps = 0
        # curve footprints where a turning vertex lies within [low - half, high + half]
        lo_v = _bisect_left(band, base, count, low - half)
        hi_v = _bisect_right(band, base, count, high + half)
        for v in range(lo_v, hi_v):
            if band[base + v, TURNING] > 0.0:
                curve = True
                break
        if curve:
            steps = 2
            for v in range(v0, v1):
                if band[base + v, TURNING] > 0.0:
                    steps += 2
            pad = 0.5 * np.hypot(length + 2.0 * extra, agent_width + 2.0 * extra)
            ox, oy = max(ox, pad), max(oy, pad)
        row = out[k]
        row[0], row[1], row[2], row[3] = ax, ay, bx, by
        row[4], row[5], row[6], row[7], row[8], row[9] = i, stop, grown, width, grow, shrink
        row[10], row[11], row[12], row[13] = x0 - ox, y0 - oy, x1 + ox, y1 + oy
        row[14] = 1.0 if curve else 0.0
        row[15], row[16], row[17] = v0, v1, steps
        row[18] = 1.0 if sharp else 0.0
    return out


@_jit
def areas_near(
    agents: np.ndarray,
    band: np.ndarray,
    margin: float,
    spacing: float,
    mitre_slack: float,
    d_thr: float,
    rounding: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The overlap check of :func:`rs_gym.shadowing._areas_near` before shapely (row 0: the ego).

    :func:`area_scans`; round 1, the areas' boxes (the same test, with the allowance of the
    largest coordinate of all boxes); then, for the agents it leaves open, the rectangles of
    :func:`rs_gym.footprint.rectangles_of` (band segments, then curve footprints) and
    :func:`rectangles_near`.

    Args:
        agents: ``(n, 7)`` per agent as in :func:`area_scans`.
        band: The paths' band tables laid end to end.
        margin: The areas' margin [m].
        spacing: Unused (see :func:`area_scans`).
        mitre_slack: ``BUFFER_SLACK``.
        d_thr: The threshold.
        rounding: The rounding allowance per unit of coordinate (``slack = rounding * (1 +
            the largest |coordinate| of the boxes)``).

    Returns:
        ``(near, open)`` per other agent: proven near; to be measured with shapely (undecided,
        or an area whose rectangles bound it only with a sharp turn or a degenerate segment).
    """
    n = agents.shape[0]
    scans = area_scans(agents, band, margin, spacing, mitre_slack)
    scale = 0.0
    for k in range(n):
        for c in range(10, 14):
            scale = max(scale, abs(scans[k, c]))
    slack = rounding * (1.0 + scale)
    ex0, ey0, ex1, ey1 = scans[0, 10], scans[0, 11], scans[0, 12], scans[0, 13]
    ask = np.zeros(n, dtype=np.bool_)  # round 1: boxes (d_thr + slack) apart prove it apart
    ask[0] = True
    for k in range(1, n):
        gx = max(0.0, scans[k, 10] - ex1, ex0 - scans[k, 12])
        gy = max(0.0, scans[k, 11] - ey1, ey0 - scans[k, 13])
        ask[k] = gx * gx + gy * gy < (d_thr + slack) ** 2
    total = 0
    for k in range(n):
        if ask[k]:
            total += max(int(scans[k, 5]) - int(scans[k, 4]) + 1, 1)
            if scans[k, 14] > 0.0:
                total += int(scans[k, 17])
    rects = np.empty((total, 9))
    exact = np.ones(n, dtype=np.bool_)
    m = 0
    for k in range(n):
        if not ask[k]:
            continue
        row = scans[k]
        base, count = int(agents[k, 4]), int(agents[k, 5])
        tail, head = complex(row[0], row[1]), complex(row[2], row[3])
        i, stop = int(row[4]), int(row[5])
        width, grow, shrink = row[7], row[8], row[9]
        if row[18] > 0.0:
            exact[k] = False
        if stop <= i:
            m, ok = _add_piece(rects, m, tail, head, width, k, grow, shrink)
            exact[k] &= ok
        elif stop - i <= _FEW_VERTICES:
            a = tail
            for v in range(i, stop):
                b = complex(band[base + v, PX], band[base + v, PY])
                m, ok = _add_piece(rects, m, a, b, width, k, grow, shrink)
                exact[k] &= ok
                a = b
            m, ok = _add_piece(rects, m, a, head, width, k, grow, shrink)
            exact[k] &= ok
        else:
            first = complex(band[base + i, PX], band[base + i, PY])
            m, ok = _add_piece(rects, m, tail, first, width, k, grow, shrink)
            exact[k] &= ok
            for v in range(base + i, base + stop - 1):
                p0 = complex(band[v, PX], band[v, PY])
                p1 = complex(band[v + 1, PX], band[v + 1, PY])
                centre = 0.5 * (p0 + p1)
                rects[m, 0], rects[m, 1] = centre.real, centre.imag
                rects[m, 2], rects[m, 3] = band[v, DX], band[v, DY]
                rects[m, 4], rects[m, 5], rects[m, 6] = 0.5 * abs(p1 - p0), width, k
                rects[m, 7], rects[m, 8] = grow, shrink
                m += 1
            last = complex(band[base + stop - 1, PX], band[base + stop - 1, PY])
            m, ok = _add_piece(rects, m, last, head, width, k, grow, shrink)
            exact[k] &= ok
        if row[14] > 0.0:  # the footprints (footprint._curve_poses): lo, hi, then each
            # turning vertex in [lo, hi] on the segments before and after it
            v0, v1 = int(row[15]), int(row[16])
            for c in range(2 + 2 * (v1 - v0)):
                if c < 2:
                    arc = agents[k, c]
                    # the inner vertices at or before arc (Path._segment)
                    seg = _bisect_right(band, base + 1, count - 2, arc)
                else:
                    vertex = v0 + (c - 2) // 2
                    if band[base + vertex, TURNING] <= 0.0:
                        continue
                    arc = band[base + vertex, STATION]
                    seg = vertex - 1 + (c - 2) % 2
                v = base + seg
                ux, uy = band[v, DX], band[v, DY]
                offset = arc - band[v, STATION]
                rects[m, 0] = band[v, PX] + offset * ux
                rects[m, 1] = band[v, PY] + offset * uy
                rects[m, 2], rects[m, 3] = ux, uy
                rects[m, 4], rects[m, 5], rects[m, 6] = row[6], width, k
                rects[m, 7], rects[m, 8] = 0.0, 0.0
                m += 1
    xy = rects[:m, 0] + 1j * rects[:m, 1]
    heading = rects[:m, 2] + 1j * rects[:m, 3]
    length, half_width = rects[:m, 4].copy(), rects[:m, 5].copy()
    radius = np.hypot(length, half_width)
    owner = rects[:m, 6].astype(np.intp)
    grows, shrinks = rects[:m, 7].copy(), rects[:m, 8].copy()
    near_, undecided = rectangles_near(
        xy, heading, length, half_width, radius, owner, grows, shrinks, n, d_thr, slack
    )
    open_ = undecided.copy()
    for k in range(1, n):
        open_[k - 1] |= ask[k] and not (exact[k] and exact[0])
    return near_, open_


@_jit
def poses(
    table: np.ndarray,
    times: np.ndarray,
    arclength: np.ndarray,
    points: np.ndarray,
    directions: np.ndarray,
    stations: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Predict every agent along its path: :func:`rs_gym.prediction.predict_poses`' numbers.

    The arc lengths ``s + speed * t`` (:func:`rs_gym.prediction.predict_arclength`) unless
    ``arclength`` ``(n, T)`` is given (an empty array: not given); then the arithmetic of
    :meth:`rs_gym.Path.pose`: the segment (the inner vertices at or before the arc length),
    and ``vertex + offset * unit`` coordinate by coordinate.

    Args:
        table: ``(n, 4)`` per agent: ``s``, speed, first row of its path in the registry
            (``points``, ``directions``, ``stations``), its path's segment count.
        times: ``(T,)`` prediction times.
        arclength: ``(n, T)`` arc lengths to use, or an empty array.
        points: The path registry's vertices, complex (:func:`rs_gym.path.registry_rows`).
        directions: Its segment directions, complex.
        stations: Its arc lengths.

    Returns:
        ``(arclength, xy, direction, largest)``: ``(n, T)`` arc lengths, ``(n, T, 2)`` centres
        and unit headings, and the largest absolute centre coordinate.
    """
    n, n_times = table.shape[0], times.shape[0]
    given = arclength.shape[0] == n and n > 0
    arcs = np.empty((n, n_times))
    xy = np.empty((n, n_times, 2))
    direction = np.empty((n, n_times, 2))
    largest = 0.0
    for k in range(n):
        s, speed, first, segments = table[k, 0], table[k, 1], int(table[k, 2]), int(table[k, 3])
        inner = stations[first + 1 : first + segments]
        for t in range(n_times):
            arc = arclength[k, t] if given else s + speed * times[t]
            arcs[k, t] = arc
            row = first + np.searchsorted(inner, arc, side="right")
            vertex, unit = points[row], directions[row]
            offset = arc - stations[row]
            x = vertex.real + offset * unit.real
            y = vertex.imag + offset * unit.imag
            xy[k, t, 0], xy[k, t, 1] = x, y
            direction[k, t, 0], direction[k, t, 1] = unit.real, unit.imag
            largest = max(largest, abs(x), abs(y))
    return arcs, xy, direction, largest


@_jit
def first_points(
    i: np.ndarray,
    j: np.ndarray,
    l_i: np.ndarray,
    l_j: np.ndarray,
    tce: np.ndarray,
    code: np.ndarray,
    rank: np.ndarray,
    s: np.ndarray,
    speed: np.ndarray,
    horizon: float,
    follower_only: bool,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Return every agent's reachability end and blocker index (-1: none) from the encounters.

    :meth:`rs_gym.encounter._Colliding.first_points`: each agent's first collision point by
    ``(l, tce, rank of the other's id)``; with ``follower_only`` a rear end's leader gets no
    point. Without one, the end is ``s + speed * horizon``. ``rank`` may be empty: the third
    value then says whether two points of one agent tied on ``(l, tce)`` (call again with the
    ranks; the first two values are then not the answer).
    """
    n = s.shape[0]
    ranked = rank.shape[0] == n
    hi = np.empty(n)
    for k in range(n):
        hi[k] = s[k] + speed[k] * horizon
    best_l = np.full(n, np.inf)
    best_t = np.full(n, np.inf)
    best_r = np.full(n, n, dtype=np.intp)
    by = np.full(n, -1, dtype=np.intp)
    tied = False
    for e in range(i.shape[0]):
        for side in range(2):
            owner, other = (i[e], j[e]) if side == 0 else (j[e], i[e])
            if follower_only and code[e] == (-1 if side == 0 else 1):
                continue  # the leader of a rear end gets no point
            length = l_i[e] if side == 0 else l_j[e]
            t = tce[e]
            bl, bt = best_l[owner], best_t[owner]
            if by[owner] >= 0 and length == bl and t == bt:
                if not ranked:
                    tied = True
                    continue
                better = rank[other] < best_r[owner]
            else:
                better = by[owner] < 0 or length < bl or (length == bl and t < bt)
            if better:
                best_l[owner], best_t[owner] = length, t
                best_r[owner] = rank[other] if ranked else 0
                by[owner] = other
    for k in range(n):
        if by[k] >= 0:
            hi[k] = best_l[k]
    return hi, by, tied
