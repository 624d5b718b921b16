"""Reachability areas: how far each agent can get before its first collision point (paper, II-B).

The reachability area of agent i is the interval ``RA_i = [s_i, min_j PCE_ij]`` along its own
path; with no collision point it is ``[s_i, s_i + speed_i * horizon]``. In 2-D it is the region
swept by the agent's footprint while its centre moves over that interval
(:func:`rs_gym.footprint.swept_areas`), inflated by the safety margin.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rs_gym.agent import Agent
from rs_gym.encounter import CollisionPoint, Encounter

__all__ = ["collision_points_by_agent", "reachability_intervals"]


def collision_points_by_agent(
    agents: Sequence[Agent], encounters: Sequence[Encounter]
) -> dict[str, tuple[CollisionPoint, ...]]:
    """Return every agent's collision points, sorted along its path (then by time).

    Args:
        agents: All agents of the scene.
        encounters: The colliding encounters (from the closest encounter model).

    Returns:
        ``{agent id: collision points}``; agents without any map to an empty tuple.
    """
    points: dict[str, list[CollisionPoint]] = {a.id: [] for a in agents}
    for encounter in encounters:
        point_a, point_b = encounter.points()
        points[encounter.a].append(point_a)
        points[encounter.b].append(point_b)
    return {
        key: tuple(sorted(value, key=lambda p: (p.l, p.tce, p.other)))
        for key, value in points.items()
    }


def reachability_intervals(
    agents: Sequence[Agent],
    points: dict[str, tuple[CollisionPoint, ...]],
    horizon: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], list[str | None]]:
    """Return each agent's 1-D reachability interval and whose collision point ends it.

    Args:
        agents: All agents of the scene.
        points: Collision points per agent id, sorted along the path
            (:func:`collision_points_by_agent`).
        horizon: Prediction horizon [s]; bounds the interval of an agent without collision
            points.

    Returns:
        ``(lo, hi, blocked_by)``: interval ends ``(n,)`` along every agent's own path [m], and
        per agent the id of the agent whose collision point ends the interval (None when the
        interval ends at the horizon). On a tie in ``l`` the earlier collision (then the
        smaller id) wins.
    """
    lo = np.array([a.s for a in agents], dtype=float)
    hi = lo + np.array([a.speed for a in agents], dtype=float) * horizon
    blocked_by: list[str | None] = [None] * len(agents)
    for k, agent in enumerate(agents):
        own = points[agent.id]
        if own:
            hi[k] = own[0].l
            blocked_by[k] = own[0].other
    return lo, hi, blocked_by
