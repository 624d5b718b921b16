"""Risk shadowing: filter the agents that cannot reach the ego (paper, section II).

Three steps, recomputed from scratch at every call (no memory):

1. closest encounter for every pair of all agents, ego included (group interactions, from
   every agent's perspective): :mod:`rs_gym.encounter`;
2. reachability areas ending at each agent's first collision point: :mod:`rs_gym.reachability`;
3. overlap check: another agent is *filtered* iff its area does not come within ``d_thr`` of
   the ego's area. The ego is never filtered.

Every other agent gets a reason (:attr:`ShadowingResult.reason`):

- ``"relevant"``: kept;
- ``"shadowed"``: filtered, but it would be relevant if it were alone with the ego: a third
  agent's collision point ends its area (or the ego's), the paper's group interaction;
- ``"out_of_reach"``: filtered even alone with the ego (too far, too slow, driving away): any
  single-agent reach filter would drop it too.

The reasons reuse the pair encounters already computed: alone with the ego, an agent's and the
ego's areas end at their mutual collision point or the horizon. With a behaviour model the two
keep the hypotheses they have in the scene (a queued agent may still pull away alone: what
holds it back is the agent it waits for, so it is shadowed). Where neither area is cut by a
third agent the areas are the same as in the scene, so no geometry is built; otherwise the two
alone areas are measured once.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache, cached_property

import numpy as np
import shapely

from rs_gym.agent import Agent, check_agents
from rs_gym.behaviour import HypothesisRows
from rs_gym.config import ShadowingConfig
from rs_gym.encounter import CollisionPoint, Encounter, collision_encounters
from rs_gym.footprint import half_diagonal, swept_areas, swept_footprints_batch
from rs_gym.reachability import (
    collision_points_by_agent,
    expire_shadows,
    hypothesis_intervals,
    reachability_intervals,
)

__all__ = ["REASONS", "ShadowingResult", "risk_shadowing"]

REASONS = ("relevant", "shadowed", "out_of_reach")  # values of ShadowingResult.reason


@dataclass(frozen=True)
class ShadowingResult:
    """What risk shadowing found, with everything needed to explain it.

    Attributes:
        ego: The ego's id.
        filtered: Ids of the other agents that cannot reach the ego, in input order.
        relevant: Ids of the other agents to keep for the planner, in input order.
        reachability: 1-D reachability interval ``(lo, hi)`` along its own path of every agent,
            ego included [m].
        collision_points: Every agent's collision points, sorted along its path.
        blocked_by: Per agent, the id whose collision point ends its reachability area (None:
            the area ends at the prediction horizon).
        distances: Per other agent, the distance between its 2-D reachability area and the
            ego's [m]; filtered iff ``>= d_thr``.
        area_parts: Per agent, the pieces whose union is its 2-D reachability area: the band
            swept along its path and, where the path curves, the footprints that stick out of
            it (:mod:`rs_gym.footprint`); the overlap check measures distances between them.
        config: The settings used.
        cleared: With ``config.expiring_shadows``: ``{agent id: (blocker id, t_clear)}`` for
            every agent whose first collision point did not end its area because the blocker
            leaves its way at ``t_clear`` [s] (:func:`rs_gym.reachability.expire_shadows`).
        reason: Per other agent, in input order: ``"relevant"``, ``"shadowed"`` (filtered,
            but relevant if it were alone with the ego) or ``"out_of_reach"`` (filtered even
            alone with the ego); see the module docstring.
    """

    ego: str
    filtered: tuple[str, ...]
    relevant: tuple[str, ...]
    reachability: dict[str, tuple[float, float]]
    collision_points: dict[str, tuple[CollisionPoint, ...]]
    blocked_by: dict[str, str | None]
    distances: dict[str, float]
    area_parts: dict[str, tuple[shapely.Polygon, ...]] = field(repr=False, compare=False)
    config: ShadowingConfig = field(default_factory=ShadowingConfig)
    cleared: dict[str, tuple[str, float]] = field(default_factory=dict)
    reason: dict[str, str] = field(default_factory=dict)

    @property
    def shadowed(self) -> tuple[str, ...]:
        """Ids filtered because a third agent blocks the way (reason ``"shadowed"``)."""
        return tuple(key for key, why in self.reason.items() if why == "shadowed")

    @property
    def out_of_reach(self) -> tuple[str, ...]:
        """Ids filtered even alone with the ego (reason ``"out_of_reach"``)."""
        return tuple(key for key, why in self.reason.items() if why == "out_of_reach")

    @cached_property
    def areas(self) -> dict[str, shapely.Geometry]:
        """The 2-D reachability area of every agent, ego included (margin included).

        The union of :attr:`area_parts`, built on first access (for plots and overlays; the
        filter itself never needs it).
        """
        return {key: shapely.union_all(parts) for key, parts in self.area_parts.items()}

    def select(self, others: Sequence[Agent]) -> list[Agent]:
        """Return the relevant agents among ``others`` (the planner's input), in their order."""
        keep = set(self.relevant)
        return [a for a in others if a.id in keep]

    def explain(self, agent_id: str) -> str:
        """Return one sentence saying why ``agent_id`` is filtered or kept.

        Raises:
            ValueError: If ``agent_id`` is not one of the agents of this result.
        """
        if agent_id not in self.reachability:
            raise ValueError(f"unknown agent id {agent_id!r}; known: {sorted(self.reachability)}")
        lo, hi = self.reachability[agent_id]
        blocker = self.blocked_by[agent_id]
        if agent_id in self.cleared:
            blocker_id, t_clear = self.cleared[agent_id]
            ends = (
                f"[{lo:.1f}, {hi:.1f}] m, past its collision point with {blocker_id!r}, which"
                f" leaves its way in {t_clear:.1f} s"
            )
        elif blocker is None:
            ends = f"[{lo:.1f}, {hi:.1f}] m, ends at the {self.config.horizon:g} s horizon"
        else:
            point = next(p for p in self.collision_points[agent_id] if p.other == blocker)
            ends = (
                f"[{lo:.1f}, {hi:.1f}] m, ends at its collision point with {blocker!r}"
                f" (in {point.tce:.1f} s, {point.dce:.2f} m apart)"
            )
        if agent_id == self.ego:
            return f"{agent_id}: the ego (never filtered); reachability area {ends}"
        gap = self.distances[agent_id]
        why = self.reason[agent_id]
        verdict = {
            "relevant": "relevant",
            "shadowed": "filtered, shadowed (relevant if alone with the ego)",
            "out_of_reach": "filtered, out of reach (even alone with the ego)",
        }[why]
        relation = "<" if why == "relevant" else ">="
        return (
            f"{agent_id}: {verdict}; reachability area {ends}; {gap:.2f} m from the ego's area"
            f" ({relation} d_thr {self.config.d_thr:g} m)"
        )

    def summary(self) -> str:
        """Return :meth:`explain` for every agent, one line each (ego first)."""
        return "\n".join(self.explain(key) for key in self.reachability)


def risk_shadowing(
    ego: Agent, others: Sequence[Agent], config: ShadowingConfig | None = None
) -> ShadowingResult:
    """Find the other agents that cannot reach the ego because others block their way.

    Args:
        ego: The ego agent.
        others: The other agents (unique ids, ego not among them).
        config: Settings; defaults to ``ShadowingConfig()``.

    Returns:
        The :class:`ShadowingResult`: filtered and relevant ids with the collision points,
        reachability areas and distances that explain them.

    Raises:
        ValueError: On invalid agents (see :func:`rs_gym.agent.check_agents`) or config.

    Example:
        >>> from rs_gym import Path
        >>> road = Path([[0.0, 0.0], [200.0, 0.0]])
        >>> ego = Agent("ego", road, s=10.0, speed=10.0)
        >>> middle = Agent("middle", road, s=30.0, speed=0.0)  # stopped ahead of the ego
        >>> front = Agent("front", road, s=60.0, speed=10.0)
        >>> risk_shadowing(ego, [middle, front]).filtered
        ('front',)
    """
    config = _default_config() if config is None else config
    if not isinstance(config, ShadowingConfig):
        raise ValueError(
            f"config must be a ShadowingConfig or None, got {type(config).__name__}"
            + (": build it with ShadowingConfig(**config)" if isinstance(config, dict) else "")
        )
    others = check_agents(ego, others)
    agents = (ego, *others)
    rows = None
    if config.behaviour is None:
        encounters = collision_encounters(agents, config)
    else:
        rows = config.behaviour.rows(agents, fixed=1, d_thr=config.d_thr)
        row_agents = [
            dataclasses.replace(agents[k], id=key)
            for k, key in zip(rows.owner.tolist(), rows.ids, strict=True)
        ]
        encounters = collision_encounters(
            row_agents, config, arclength=rows.arclength(config.times), groups=rows.owner
        )
    lo, hi, blocked_by, cleared, points = _intervals(agents, encounters, config, rows)
    parts = _area_parts(agents, lo, hi, config.margin)
    gaps = _area_gaps(agents, parts, config)
    far = gaps >= config.d_thr
    reason = _reasons(agents, encounters, hi, far, config, parts, rows)
    return ShadowingResult(
        ego=ego.id,
        filtered=tuple(a.id for a, out in zip(others, far, strict=True) if out),
        relevant=tuple(a.id for a, out in zip(others, far, strict=True) if not out),
        reachability={a.id: (float(lo[k]), float(hi[k])) for k, a in enumerate(agents)},
        collision_points=points,
        blocked_by={a.id: blocked_by[k] for k, a in enumerate(agents)},
        distances={a.id: float(gap) for a, gap in zip(others, gaps, strict=True)},
        area_parts={a.id: parts[k] for k, a in enumerate(agents)},
        config=config,
        cleared=cleared,
        reason=reason,
    )


def _intervals(
    agents: Sequence[Agent],
    encounters: Sequence[Encounter],
    config: ShadowingConfig,
    rows: HypothesisRows | None = None,
) -> tuple[
    np.ndarray,
    np.ndarray,
    list[str | None],
    dict[str, tuple[str, float]],
    dict[str, tuple[CollisionPoint, ...]],
]:
    """Return ``(lo, hi, blocked_by, cleared, points)``: the reachability step on ``agents``.

    With behaviour ``rows`` (the encounters between rows), per hypothesis
    (:func:`rs_gym.reachability.hypothesis_intervals`).
    """
    if rows is not None:
        lo, hi, blocked_by, points = hypothesis_intervals(
            agents, rows, encounters, config.horizon, config.rear_end
        )
        return lo, hi, blocked_by, {}, points
    points = collision_points_by_agent(agents, encounters, config.rear_end)
    lo, hi, blocked_by = reachability_intervals(agents, points, config.horizon)
    cleared: dict[str, tuple[str, float]] = {}
    if config.expiring_shadows:
        hi, blocked_by, cleared = expire_shadows(agents, points, hi, blocked_by, config)
    return lo, hi, blocked_by, cleared, points


def _reasons(
    agents: Sequence[Agent],
    encounters: Sequence[Encounter],
    hi: np.ndarray,
    far: np.ndarray,
    config: ShadowingConfig,
    parts: list[tuple[shapely.Polygon, ...]],
    rows: HypothesisRows | None = None,
) -> dict[str, str]:
    """Return every other agent's reason: relevant, shadowed or out of reach.

    A filtered agent is shadowed iff, alone with the ego (only their mutual encounter, the
    same rules), the two areas come within ``d_thr``. Alone, areas only get longer; where
    both alone intervals equal the scene's, the areas are the same and the agent is out of
    reach without any geometry.
    """
    ego = agents[0]
    with_ego: dict[int, list[Encounter]] = {}
    if rows is None:
        index = {a.id: k for k, a in enumerate(agents)}
        for e in encounters:
            if ego.id in (e.a, e.b):
                with_ego.setdefault(index[e.b if e.a == ego.id else e.a], []).append(e)
    else:
        owner = dict(zip(rows.ids, rows.owner.tolist(), strict=True))
        for e in encounters:
            a, b = owner[e.a], owner[e.b]
            if 0 in (a, b):
                with_ego.setdefault(b if a == 0 else a, []).append(e)
    reason: dict[str, str] = {}
    # Filtered agents whose alone areas differ from the scene's, grouped by the ego's alone
    # end (most share one: the ego's free end or its scene end), so that each group's
    # distances are one vectorised call; an agent's own alone area reuses its scene parts
    # where its interval is unchanged.
    groups: dict[float, list[tuple[int, float]]] = {}
    for k, agent in enumerate(agents[1:], start=1):
        if not far[k - 1]:
            reason[agent.id] = "relevant"
            continue
        pair = (ego, agent)
        mutual = with_ego.get(k, [])
        pair_rows = None if rows is None else rows.restrict([0, k])
        _, hi2, *_ = _intervals(pair, mutual, config, pair_rows)
        if hi2[0] == hi[0] and hi2[1] == hi[k]:
            reason[agent.id] = "out_of_reach"
            continue
        reason[agent.id] = "out_of_reach"  # until its alone areas are measured below
        groups.setdefault(float(hi2[0]), []).append((k, float(hi2[1])))
    # A cheap exact prune first: an area lies within its box (below); boxes at least d_thr
    # apart prove the alone areas apart (out of reach) without building them.
    ego_boxes = {end: _area_box(ego, ego.s, end, config.margin) for end in groups}
    for ego_end in list(groups):
        near = [
            (k, end)
            for k, end in groups[ego_end]
            if _box_gap(ego_boxes[ego_end], _area_box(agents[k], agents[k].s, end, config.margin))
            < config.d_thr
        ]
        if near:
            groups[ego_end] = near
        else:
            del groups[ego_end]
    if not groups:
        return reason
    ends = {k: end for members in groups.values() for k, end in members}
    redo = [k for k in sorted(ends) if ends[k] != hi[k]]
    fresh: dict[int, tuple[shapely.Polygon, ...]] = {}
    if redo:
        start = np.array([agents[k].s for k in redo], dtype=float)
        end = np.array([ends[k] for k in redo])
        fresh = dict(
            zip(
                redo, _area_parts([agents[k] for k in redo], start, end, config.margin), strict=True
            )
        )
    for ego_end, members in groups.items():
        ego_parts = (
            parts[0]
            if ego_end == hi[0]
            else _area_parts([ego], np.array([ego.s]), np.array([ego_end]), config.margin)[0]
        )
        scene = [ego, *(agents[k] for k, _ in members)]
        own = [fresh[k] if end != hi[k] else parts[k] for k, end in members]
        gaps = _area_gaps(scene, [ego_parts, *own], config)
        for (k, _), gap in zip(members, gaps, strict=True):
            if gap < config.d_thr:
                reason[agents[k].id] = "shadowed"
    return reason


_MITRE_LIMIT = 5.0  # shapely.buffer's default: a mitred join reaches at most this x the width


def _area_box(agent: Agent, lo: float, hi: float, margin: float) -> np.ndarray:
    """Return ``(xmin, ymin, xmax, ymax)`` containing the agent's area over ``[lo, hi]``.

    The band is the path piece ``[lo - length/2 - margin, hi + length/2 + margin]`` buffered by
    ``width/2 + margin`` with mitred joins (reaching at most ``_MITRE_LIMIT`` times that), and
    a curve footprint lies within its half diagonal (+ margin) of a centre on ``[lo, hi]``.
    """
    extra = 0.5 * agent.length + margin
    points = agent.path.piece(lo - extra, hi + extra)
    pad = max(
        _MITRE_LIMIT * (0.5 * agent.width + margin),
        float(half_diagonal(agent.length, agent.width)) + margin,
    )
    return np.concatenate([points.min(axis=0) - pad, points.max(axis=0) + pad])


def _box_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Return the distance between two axis-aligned boxes (0 when they meet)."""
    dx = max(0.0, a[0] - b[2], b[0] - a[2])
    dy = max(0.0, a[1] - b[3], b[1] - a[3])
    return float(np.hypot(dx, dy))


@cache
def _default_config() -> ShadowingConfig:
    """Return ``ShadowingConfig()``, built (and validated) once: it is frozen, so it is shared."""
    return ShadowingConfig()


def _area_parts(
    agents: Sequence[Agent], lo: np.ndarray, hi: np.ndarray, margin: float
) -> list[tuple[shapely.Polygon, ...]]:
    """Return each agent's area pieces: its swept band, then any curve footprints."""
    bands = swept_areas(agents, lo, hi, margin)
    curves = swept_footprints_batch(agents, lo, hi, margin)
    return [(band, *curve) for band, curve in zip(bands, curves, strict=True)]


def _area_gaps(
    agents: Sequence[Agent], parts: list[tuple[shapely.Polygon, ...]], config: ShadowingConfig
) -> np.ndarray:
    """Return the distance from the ego's area (``parts[0]``) to every other agent's area.

    The bands' distances come first, vectorised. A footprint sticks out of its band by at most
    its (margin-grown) half diagonal minus its half width, so only agents with curve pieces
    whose band gap is within ``d_thr`` plus both overhangs need the exact distance between
    the collections of pieces; for every other agent the band gap is exact or already proves
    the areas apart.
    """
    if len(agents) < 2:
        return np.empty(0)
    margin = config.margin
    gaps = shapely.distance(parts[0][0], [p[0] for p in parts[1:]])
    curved = np.array([len(p) > 1 for p in parts])
    if not np.any(curved):
        return gaps
    size = np.array([(a.length + 2 * margin, a.width + 2 * margin) for a in agents])
    half_width = np.array([0.5 * a.width + margin for a in agents])
    overhang = np.where(curved, half_diagonal(size[:, 0], size[:, 1]) - half_width, 0.0)
    refine = (curved[0] | curved[1:]) & (gaps < config.d_thr + overhang[0] + overhang[1:])
    for k in np.nonzero(refine)[0].tolist():
        gaps[k] = _parts_distance(parts[0], parts[k + 1])
    return gaps


def _parts_distance(
    first: tuple[shapely.Polygon, ...], second: tuple[shapely.Polygon, ...]
) -> float:
    """Return the distance between the unions of two collections of pieces.

    With a single piece on one side this is the minimum of the distances to the pieces on the
    other: GEOS measures the distance to a collection as exactly that minimum (a vertex of a
    piece inside a polygon gives 0, else the least segment-to-segment distance over all
    pieces), so the value is the same as with collections, without building them.
    """
    if len(first) == 1 or len(second) == 1:
        single, many = (first[0], second) if len(first) == 1 else (second[0], first)
        return float(np.min(shapely.distance(single, list(many))))
    return float(
        shapely.distance(
            shapely.geometrycollections(list(first)), shapely.geometrycollections(list(second))
        )
    )
