"""Survival-analysis collision and curve risk of the Risk Maps planner (vectorised numpy).

The planner evaluates every candidate velocity profile against every other agent at every
prediction time at once, so everything here broadcasts over arbitrary leading axes, typically
``(n_candidates, n_agents, n_times)``.

- :func:`rectangle_gap`: exact Euclidean distance between oriented rectangles (vehicle
  footprints), 0 when they touch or overlap.
- :func:`gap_rate` and :func:`curve_rate`: the event rates of Risk Maps, growing exponentially
  as the footprint gap shrinks or as the lateral acceleration exceeds its limit.
- :func:`collision_severity`: the cost of a collision, growing with the relative speed.
- :func:`survival_risk`: the expected cost of the events along the horizon, with the survival
  function ``S(t) = exp(-integral of all rates)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "collision_severity",
    "curve_rate",
    "gap_rate",
    "rectangle_gap",
    "survival_risk",
]


def _point_box_distance(
    x: NDArray[np.float64], y: NDArray[np.float64], half_l: ArrayLike, half_w: ArrayLike
) -> NDArray[np.float64]:
    """Distance from points ``(x, y)`` (box frame) to the box ``|x|<=half_l, |y|<=half_w``."""
    dx = np.maximum(np.abs(x) - half_l, 0.0)
    dy = np.maximum(np.abs(y) - half_w, 0.0)
    return np.hypot(dx, dy)


def _corner_distance(
    ox: NDArray[np.float64],
    oy: NDArray[np.float64],
    ax: NDArray[np.float64],
    ay: NDArray[np.float64],
    bx: NDArray[np.float64],
    by: NDArray[np.float64],
    half_l: ArrayLike,
    half_w: ArrayLike,
) -> NDArray[np.float64]:
    """Smallest distance of the corners ``o +- a +- b`` (box frame) to the box."""
    best = None
    for sa in (1.0, -1.0):
        for sb in (1.0, -1.0):
            d = _point_box_distance(ox + sa * ax + sb * bx, oy + sa * ay + sb * by, half_l, half_w)
            best = d if best is None else np.minimum(best, d)
    assert best is not None
    return best


def rectangle_gap(
    xy_a: ArrayLike,
    dir_a: ArrayLike,
    length_a: ArrayLike,
    width_a: ArrayLike,
    xy_b: ArrayLike,
    dir_b: ArrayLike,
    length_b: ArrayLike,
    width_b: ArrayLike,
) -> NDArray[np.float64]:
    """Return the exact distance between oriented rectangles, 0 where they touch or overlap.

    Each rectangle is ``length x width``, centred on ``xy`` and oriented by the unit vector
    ``dir``. The distance of two disjoint convex polygons is attained at a corner of one of
    them, so it is the smallest corner-to-rectangle distance over the 8 corners; overlap (the
    one case where that is wrong: two crossing rectangles with no corner inside the other) is
    detected with the separating axis test. Everything broadcasts, so one call evaluates all
    candidates x agents x times.

    Args:
        xy_a: Centres of the first rectangles ``(..., 2)`` [m].
        dir_a: Their unit heading vectors ``(..., 2)``.
        length_a: Their lengths [m], broadcastable to ``xy_a.shape[:-1]``.
        width_a: Their widths [m], idem.
        xy_b: Centres of the second rectangles ``(..., 2)`` [m].
        dir_b: Their unit heading vectors ``(..., 2)``.
        length_b: Their lengths [m].
        width_b: Their widths [m].

    Returns:
        The gaps [m], the broadcast shape of the inputs without the trailing 2.

    Examples:
        >>> float(rectangle_gap([0, 0], [1, 0], 4.0, 2.0, [10, 0], [0, 1], 4.0, 2.0))
        7.0
    """
    xy_a, dir_a, xy_b, dir_b = (np.asarray(v, dtype=float) for v in (xy_a, dir_a, xy_b, dir_b))
    la, wa = 0.5 * np.asarray(length_a, dtype=float), 0.5 * np.asarray(width_a, dtype=float)
    lb, wb = 0.5 * np.asarray(length_b, dtype=float), 0.5 * np.asarray(width_b, dtype=float)
    ux, uy = dir_a[..., 0], dir_a[..., 1]
    vx, vy = dir_b[..., 0], dir_b[..., 1]
    dx = xy_a[..., 0] - xy_b[..., 0]
    dy = xy_a[..., 1] - xy_b[..., 1]
    cos = ux * vx + uy * vy  # u_a . u_b
    sin = uy * vx - ux * vy  # u_a . n_b with n_b = (-vy, vx)
    # Centre of a in b's frame and centre of b in a's frame.
    pa_x, pa_y = dx * vx + dy * vy, dy * vx - dx * vy
    pb_x, pb_y = -(dx * ux + dy * uy), dx * uy - dy * ux
    abs_c, abs_s = np.abs(cos), np.abs(sin)
    separated = (
        (np.abs(pa_x) > lb + la * abs_c + wa * abs_s)
        | (np.abs(pa_y) > wb + la * abs_s + wa * abs_c)
        | (np.abs(pb_x) > la + lb * abs_c + wb * abs_s)
        | (np.abs(pb_y) > wa + lb * abs_s + wb * abs_c)
    )
    # Corners of a in b's frame: axes u_a -> (cos, sin), n_a -> (-sin, cos).
    d_ab = _corner_distance(pa_x, pa_y, la * cos, la * sin, -wa * sin, wa * cos, lb, wb)
    # Corners of b in a's frame: axes u_b -> (cos, -sin), n_b -> (sin, cos).
    d_ba = _corner_distance(pb_x, pb_y, lb * cos, -lb * sin, wb * sin, wb * cos, la, wa)
    return np.where(separated, np.minimum(d_ab, d_ba), 0.0)


def gap_rate(gap: ArrayLike, *, rate: float, beta: float, d_min: float) -> NDArray[np.float64]:
    """Return the collision event rate ``rate * exp(-beta * (gap - d_min))`` [1/s].

    Args:
        gap: Footprint gaps [m].
        rate: Event rate at ``gap == d_min`` [1/s] (the inverse of the paper's ``tau_0``).
        beta: Growth of the rate as the gap shrinks [1/m].
        d_min: Gap at which the rate equals ``rate`` [m].
    """
    rates: NDArray[np.float64] = rate * np.exp(-beta * (np.asarray(gap, dtype=float) - d_min))
    return rates


def curve_rate(
    lateral_acceleration: ArrayLike, *, rate: float, beta: float, limit: float
) -> NDArray[np.float64]:
    """Return the loss-of-control event rate ``rate * exp(beta * (a_lat - limit))`` [1/s].

    Args:
        lateral_acceleration: ``v^2 * |curvature|`` [m/s^2].
        rate: Event rate at ``a_lat == limit`` [1/s].
        beta: Growth of the rate with the lateral acceleration [s^2/m].
        limit: Comfortable lateral acceleration [m/s^2].
    """
    rates: NDArray[np.float64] = rate * np.exp(
        beta * (np.asarray(lateral_acceleration, dtype=float) - limit)
    )
    return rates


def collision_severity(
    relative_speed: ArrayLike, *, base: float, gain: float
) -> NDArray[np.float64]:
    """Return the severity ``base + gain * relative_speed^2`` of a collision (energy-like).

    Args:
        relative_speed: Norm of the velocity difference of the two vehicles [m/s].
        base: Cost of any contact, even at zero relative speed.
        gain: Cost per (m/s)^2 of relative speed (collision energy per unit mass x 2).
    """
    severity: NDArray[np.float64] = base + gain * np.square(np.asarray(relative_speed, dtype=float))
    return severity


def survival_risk(
    agent_rates: NDArray[np.float64],
    agent_severity: NDArray[np.float64],
    curve_rates: NDArray[np.float64] | None,
    curve_severity: NDArray[np.float64] | None,
    *,
    escape_rate: float,
    dt: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Return the expected event costs along the horizon (survival analysis).

    The rates are piecewise constant over the ``K`` steps of length ``dt``. With the total rate
    ``R_k = sum_i rate_ik + curve_k + escape_rate`` and the survival ``S_k = exp(-sum_{j<k}
    R_j dt)`` at the start of step ``k``, the probability that event ``e`` happens in step
    ``k`` is ``S_k * (1 - exp(-R_k dt)) * rate_ek / R_k``; the risk of ``e`` is that
    probability times its severity, summed over the steps. This is the exact integral of
    ``rate_e * S * severity_e`` for piecewise-constant rates, so probabilities never exceed 1
    however large the rates. The escape event (the situation resolves by itself) costs
    nothing; it only discounts later events.

    Args:
        agent_rates: ``(..., n_agents, K)`` collision rates [1/s].
        agent_severity: ``(..., n_agents, K)`` collision severities.
        curve_rates: ``(..., K)`` loss-of-control rates [1/s]; None: no such event (e.g.
            the ego standing), and ``curve_risk`` is 0.
        curve_severity: ``(..., K)`` loss-of-control severities (None with ``curve_rates``).
        escape_rate: Rate of the cost-free escape event [1/s], >= 0.
        dt: Step length [s].

    Returns:
        ``(agent_risk, curve_risk, no_event)``: ``(..., n_agents)``, ``(...)``, and ``(..., K)``
        the probability that no costly event (collision, loss of control) has happened by the
        end of each step (the escape event left out).
    """
    events = agent_rates.sum(axis=-2)
    if curve_rates is not None:
        events = events + curve_rates
    total = events + escape_rate
    hazard = total * dt
    cumulative = np.cumsum(hazard, axis=-1)
    survival_start = np.exp(-(cumulative - hazard))
    # Probability of any event in the step per unit rate; -expm1(-x)/x -> dt as x -> 0.
    safe_total = np.where(total > 0.0, total, 1.0)
    weight = np.where(total > 0.0, -np.expm1(-hazard) / safe_total, dt) * survival_start
    agent_risk = np.einsum("...ik,...ik,...k->...i", agent_rates, agent_severity, weight)
    if curve_rates is None or curve_severity is None:
        curve_risk = np.zeros(weight.shape[:-1])
    else:
        curve_risk = np.einsum("...k,...k,...k->...", curve_rates, curve_severity, weight)
    no_event = np.exp(-np.cumsum(events * dt, axis=-1))
    return agent_risk, curve_risk, no_event
