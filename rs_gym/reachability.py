"""Reachability areas: how far each agent can get before its first collision point (paper, II-B).

The reachability area of agent i is the interval ``RA_i = [s_i, min_j PCE_ij]`` along its own
path; with no collision point it is ``[s_i, s_i + speed_i * horizon]``. In 2-D it is the region
swept by the agent's footprint while its centre moves over that interval
(:func:`rs_gym.footprint.swept_areas`), inflated by the safety margin.

Beyond the paper, :func:`expire_shadows` lifts a shadow that does not last: a blocker that
leaves the agent's way within the horizon (a truck turning off ahead of a car) ends the area
only until then (``ShadowingConfig.expiring_shadows``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import shapely
from numpy.typing import NDArray

from rs_gym.agent import Agent
from rs_gym.behaviour import HypothesisRows
from rs_gym.config import ShadowingConfig
from rs_gym.encounter import CollisionPoint, Encounter
from rs_gym.footprint import footprint_polygons, swept_areas
from rs_gym.prediction import predict_poses

__all__ = [
    "collision_points_by_agent",
    "expire_shadows",
    "hypothesis_intervals",
    "reachability_intervals",
]


def collision_points_by_agent(
    agents: Sequence[Agent], encounters: Sequence[Encounter], rear_end: str = "follower"
) -> dict[str, tuple[CollisionPoint, ...]]:
    """Return every agent's collision points, sorted along its path (then by time).

    Args:
        agents: All agents of the scene.
        encounters: The colliding encounters (from the closest encounter model).
        rear_end: ``ShadowingConfig.rear_end``: with ``"follower"`` a rear-end encounter
            (:attr:`rs_gym.Encounter.follower` set) gives its point to the follower only;
            with ``"both"`` (the paper's literal rule) every encounter gives one to both.

    Returns:
        ``{agent id: collision points}``; agents without any map to an empty tuple.
    """
    points: dict[str, list[CollisionPoint]] = {a.id: [] for a in agents}
    for encounter in encounters:
        point_a, point_b = encounter.points()
        follower = encounter.follower if rear_end == "follower" else None
        if follower != encounter.b:
            points[encounter.a].append(point_a)
        if follower != encounter.a:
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


def expire_shadows(
    agents: Sequence[Agent],
    points: dict[str, tuple[CollisionPoint, ...]],
    hi: NDArray[np.float64],
    blocked_by: list[str | None],
    config: ShadowingConfig,
) -> tuple[NDArray[np.float64], list[str | None], dict[str, tuple[str, float]]]:
    """Lift the shadows whose blocker leaves the agent's way before the horizon (beyond the paper).

    The paper ends an agent's area at its first collision point: "an agent will not be able to
    drive further". That holds while the blocker stays. A blocker that moves on (a truck turning
    off ahead of a car, a crossing agent) frees the way, and the blocked agent, predicted to
    wait at its collision point, drives on at its own speed for the rest of the horizon. Here:

    - the agent's way beyond its collision point is the area its footprint would sweep from
      there to where it would be at the horizon unblocked (``s + speed * horizon``);
    - the blocker, predicted at constant speed from the time of the collision on, *clears* at
      the first time after which its footprint stays ``d_thr`` or more away from that way; if
      it is still within ``d_thr`` at the horizon (or stands still), the shadow lasts and the
      area ends at the collision point as in the paper;
    - otherwise the area goes on to ``l_coll + speed * (horizon - t_clear)``: the agent's
      unblocked motion, delayed by its wait. Later collision points do not cut this extension
      (they were predicted without the wait, so they do not hold), which errs on the side of
      keeping agents.

    Args:
        agents: All agents of the scene.
        points: Collision points per agent id, sorted along the path.
        hi: ``(n,)`` ends of the reachability intervals (:func:`reachability_intervals`).
        blocked_by: Per agent, the id whose collision point ends its interval, or None.
        config: Filter settings (horizon, time step and ``d_thr``).

    Returns:
        ``(hi, blocked_by, cleared)``: the new interval ends, the blockers whose shadow lasts
        (None where it was lifted), and ``{agent id: (blocker id, t_clear)}`` for every lifted
        shadow.
    """
    hi = np.array(hi, dtype=float)
    blocked_by = list(blocked_by)
    cleared: dict[str, tuple[str, float]] = {}
    index = {a.id: k for k, a in enumerate(agents)}
    times = config.times
    for k, agent in enumerate(agents):
        blocker_id = blocked_by[k]
        if blocker_id is None:
            continue
        blocker = agents[index[blocker_id]]
        point = points[agent.id][0]
        free_end = agent.s + agent.speed * config.horizon
        if blocker.speed <= 0.0 or free_end <= point.l:
            continue  # a standing blocker stays; a standing agent goes nowhere anyway
        way = swept_areas([agent], [point.l], [free_end])[0]
        later = times[times >= point.tce - 1e-9]
        _, xy, direction = predict_poses([blocker], later)
        footprints = footprint_polygons(xy[0], direction[0], blocker.length, blocker.width)
        close = shapely.distance(way, footprints) < config.d_thr
        if close[-1]:
            continue  # still in the way at the horizon: the shadow lasts
        inside = np.nonzero(close)[0]
        t_clear = float(later[inside[-1] + 1]) if inside.size else float(later[0])
        hi[k] = point.l + agent.speed * (config.horizon - t_clear)
        blocked_by[k] = None
        cleared[agent.id] = (blocker_id, t_clear)
    return hi, blocked_by, cleared


def hypothesis_intervals(
    agents: Sequence[Agent],
    rows: HypothesisRows,
    encounters: Sequence[Encounter],
    horizon: float,
    rear_end: str = "follower",
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    list[str | None],
    dict[str, tuple[CollisionPoint, ...]],
]:
    """Return the reachability intervals under behaviour hypotheses (beyond the paper).

    A hypothesis (row) of agent i gets a *sure* collision point with agent j when every
    blocking hypothesis of j (``rows.blocking``; all of them unless a model says otherwise)
    gives it one (the rear-end rule applied per pair of rows); it lies at the
    furthest of those points along i's path (where j stops i at the latest). The row's area
    ends at its first sure point (ties: the earlier, then the smaller id), else at its free
    end. The agent's interval is its furthest-reaching row's: it is kept if any hypothesis
    reaches the ego. With one (constant-speed) row per agent this is exactly
    :func:`collision_points_by_agent` and :func:`reachability_intervals`.

    Args:
        agents: All agents of the scene.
        rows: Their hypotheses as rows.
        encounters: The colliding encounters between rows (row ids).
        horizon: The prediction horizon [s]: a row with no sure point ends where it is then.
        rear_end: ``ShadowingConfig.rear_end``.

    Returns:
        ``(lo, hi, blocked_by, points)`` per agent: interval ends, the blocker whose sure
        collision point ends the interval (where the furthest hypothesis runs free but another
        one is cut, the blocker of the cut hypothesis that would have reached furthest: the
        agent a shadow comes from; None: no hypothesis is cut), and the sure collision points
        of the furthest-reaching hypothesis, sorted along the path (``other`` an agent id).
    """
    index = {key: r for r, key in enumerate(rows.ids)}
    owner = rows.owner.tolist()
    free_end = rows.arclength(np.array([horizon]))[:, 0]
    blocking = rows.blocking
    blocks = blocking.tolist()
    count = np.bincount(rows.owner[blocking], minlength=len(agents))
    hits: list[dict[int, dict[int, CollisionPoint]]] = [{} for _ in owner]
    for encounter in encounters:
        ra, rb = index[encounter.a], index[encounter.b]
        point_a, point_b = encounter.points()
        follower = encounter.follower if rear_end == "follower" else None
        if follower != encounter.b and blocks[rb]:
            hits[ra].setdefault(owner[rb], {})[rb] = point_a
        if follower != encounter.a and blocks[ra]:
            hits[rb].setdefault(owner[ra], {})[ra] = point_b
    hi_row = free_end.copy()
    sure_points: list[list[CollisionPoint]] = []
    for r, found in enumerate(hits):
        sure = [
            dataclasses.replace(max(got.values(), key=lambda p: (p.l, p.tce)), other=agents[j].id)
            for j, got in found.items()
            if len(got) == count[j]
        ]
        sure.sort(key=lambda p: (p.l, p.tce, p.other))
        if sure:
            hi_row[r] = sure[0].l
        sure_points.append(sure)
    lo = np.array([a.s for a in agents], dtype=float)
    hi = np.empty(len(agents))
    blocked_by: list[str | None] = [None] * len(agents)
    points: dict[str, tuple[CollisionPoint, ...]] = {}
    for k, agent in enumerate(agents):
        mine = np.nonzero(rows.owner == k)[0]
        best = int(mine[np.argmax(hi_row[mine])])  # the first on a tie: constant speed
        hi[k] = hi_row[best]
        points[agent.id] = tuple(sure_points[best])
        if sure_points[best]:
            blocked_by[k] = sure_points[best][0].other
        else:  # a free furthest row; name the blocker of the furthest-reaching cut row
            cut = [int(r) for r in mine if sure_points[r]]
            if cut:
                blocked_by[k] = sure_points[max(cut, key=lambda r: free_end[r])][0].other
    return lo, hi, blocked_by, points
