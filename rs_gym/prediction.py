"""Constant-speed prediction of agents along their paths.

Shared by the filter (closest encounters) and the planner (collision risk): every agent is
predicted along its own path with ``l(t) = s + speed * t`` (see :mod:`rs_gym.footprint` for
the vehicle shapes at the predicted poses).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rs_gym import _kernels
from rs_gym._validation import check_positive
from rs_gym.agent import Agent
from rs_gym.path import Path, registry_rows

__all__ = ["predict_arclength", "predict_poses", "time_grid"]

_GRID_TOL = 1e-6  # relative tolerance for "horizon is a multiple of dt"


def time_grid(horizon: float, dt: float, *, owner: str = "config") -> NDArray[np.float64]:
    """Return the prediction times ``0, dt, ..., horizon`` (inclusive).

    Args:
        horizon: Prediction horizon [s], > 0.
        dt: Time step [s], > 0 and <= horizon; ``horizon`` must be a multiple of it.
        owner: Name used in error messages (e.g. ``"ShadowingConfig"``).

    Returns:
        ``(K + 1,)`` times with ``K = horizon / dt``.

    Raises:
        ValueError: If a value is not positive or ``horizon`` is not a multiple of ``dt``.
    """
    horizon = check_positive(f"{owner}.horizon", horizon)
    dt = check_positive(f"{owner}.dt", dt)
    if dt > horizon:
        raise ValueError(f"{owner}.dt ({dt}) must not exceed {owner}.horizon ({horizon})")
    steps = round(horizon / dt)
    if abs(steps * dt - horizon) > _GRID_TOL * horizon:
        raise ValueError(
            f"{owner}.horizon ({horizon}) must be a multiple of {owner}.dt ({dt});"
            f" e.g. horizon={steps * dt:g}"
        )
    # A float arange holds the same integers 0..steps exactly, so the product is unchanged.
    return np.arange(steps + 1, dtype=np.float64) * dt


def predict_arclength(agents: Sequence[Agent], times: ArrayLike) -> NDArray[np.float64]:
    """Return the constant-speed arc lengths ``s + speed * t``, shape ``(n_agents, n_times)``."""
    t = np.asarray(times, dtype=float)
    s = np.array([a.s for a in agents], dtype=float)
    v = np.array([a.speed for a in agents], dtype=float)
    arclength: NDArray[np.float64] = s[:, None] + v[:, None] * t[None, :]
    return arclength


def predict_poses(
    agents: Sequence[Agent], times: ArrayLike, arclength: ArrayLike | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Predict every agent at constant speed along its own path.

    One segment look-up per distinct path for all of its agents, then the arithmetic of
    :meth:`rs_gym.Path.pose` (the same numbers as agent by agent).

    Args:
        agents: The agents to predict.
        times: ``(T,)`` prediction times [s].
        arclength: ``(n, T)`` arc lengths to use instead of the constant-speed ones (e.g. a
            behaviour hypothesis, :func:`rs_gym.behaviour.hypothesis_arclength`).

    Returns:
        ``(l, xy, direction)``: arc lengths ``(n, T)``, centre positions ``(n, T, 2)`` and unit
        heading vectors ``(n, T, 2)``.
    """
    if arclength is None:
        arclength = predict_arclength(agents, times)
    else:
        arclength = np.asarray(arclength, dtype=float)
    if _kernels.ENABLED:
        arclength, xy, direction, _ = compiled_poses(agents, times, arclength)
        return arclength, xy, direction
    members: dict[Path, list[int]] = {}
    for k, agent in enumerate(agents):
        members.setdefault(agent.path, []).append(k)
    # Every (agent, time)'s segment as a registry row, then one gather for all paths.
    seg = np.empty(arclength.shape, dtype=np.intp)
    firsts, (points, directions, stations) = registry_rows(list(members))
    for (path, rows), first in zip(members.items(), firsts, strict=True):
        at = rows[0] if len(rows) == 1 else np.array(rows)
        seg[at] = path._segment(arclength[at]) + first
    vertex, unit = points[seg], directions[seg]
    # The arithmetic of Path.pose (the same numbers), coordinate by coordinate; centres and
    # headings as x + iy, the same memory as (..., 2) arrays of x, y.
    offset = arclength - stations[seg]
    centre = np.empty(arclength.shape, dtype=np.complex128)
    centre.real = vertex.real + offset * unit.real
    centre.imag = vertex.imag + offset * unit.imag
    heading = unit
    xy = centre.view(np.float64).reshape(*arclength.shape, 2)
    direction = heading.view(np.float64).reshape(*arclength.shape, 2)
    return arclength, xy, direction


def compiled_poses(
    agents: Sequence[Agent], times: ArrayLike, arclength: ArrayLike | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]:
    """Return :func:`predict_poses` computed by the compiled kernel, and the largest coordinate.

    The same numbers (:func:`rs_gym._kernels.poses`); the fourth value is the largest
    absolute coordinate of the centres. Needs :data:`rs_gym._kernels.ENABLED`.
    """
    paths = [agent.path for agent in agents]
    rows, (points, directions, stations) = registry_rows(paths)
    table = np.array(
        [
            (agent.s, agent.speed, row, path.segment_count)
            for agent, path, row in zip(agents, paths, rows, strict=True)
        ],
        dtype=float,
    ).reshape(-1, 4)
    given = _NO_ARCLENGTH if arclength is None else np.asarray(arclength, dtype=float)
    return _kernels.poses(
        table, np.asarray(times, dtype=float), given, points, directions, stations
    )


_NO_ARCLENGTH = np.empty((0, 0))  # compiled_poses: the constant-speed arc lengths
