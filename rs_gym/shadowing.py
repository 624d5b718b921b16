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

Fail closed: a NaN/inf or unrepresentable intermediate never filters an agent. Agents
outside the bounds of :mod:`rs_gym._validation` are kept and left out of the others' areas;
a non-finite reachability interval or area distance keeps its agent (:func:`_areas_near`);
a warning names them (:func:`risk_shadowing`).

Speed (what a call pays for): the overlap check decides in closed form where it can
(:func:`_areas_near`: boxes, then rectangle bounds from :func:`rs_gym.footprint.area_rectangles`)
and measures the exact shapely areas only where the bounds cannot decide; the results are the
same as measuring every area with shapely. What only explanations need is worked out on first
access: the reasons, the areas' distances and polygons (:attr:`ShadowingResult.areas`) and, in
scenes with many colliding pairs, the collision point objects. A filter call that only needs
``filtered`` / ``relevant`` (the planner's input, the gymnasium wrapper) pays for none of them.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable, ItemsView, Iterator, KeysView, Mapping, Sequence, ValuesView
from dataclasses import dataclass, field
from functools import cache, cached_property
from typing import Any, TypeVar

import numpy as np
import shapely
from numpy.typing import NDArray

from rs_gym import _kernels
from rs_gym._validation import MAX_ARC_LENGTH, MAX_SIZE, MAX_SPEED, unrepresentable
from rs_gym.agent import Agent, check_agents
from rs_gym.behaviour import HypothesisRows
from rs_gym.config import ShadowingConfig, check_scene_arrays
from rs_gym.encounter import CollisionPoint, Encounter, _collide, collision_encounters
from rs_gym.footprint import (
    BUFFER_SLACK,
    CURVE_SPACING,
    AreaScan,
    area_scans,
    band_table,
    half_diagonal,
    rectangle_gaps,
    rectangles_of,
    separation_gaps,
    swept_areas,
    swept_footprints_batch,
)
from rs_gym.reachability import (
    collision_points_by_agent,
    expire_shadows,
    hypothesis_intervals,
    reachability_intervals,
)

__all__ = ["REASONS", "ShadowingResult", "risk_shadowing"]

REASONS = ("relevant", "shadowed", "out_of_reach")  # values of ShadowingResult.reason
_SLACK = 1e-9  # x (1 + largest |coordinate|) [m]: rounding allowance of the closed-form bounds
_FEW_ENCOUNTERS = 4  # up to this many colliding pairs, build the points (cheaper than arrays)

_V = TypeVar("_V")


class _Lazy(dict[str, _V]):
    """A read-only dict built on first use (a field of :class:`ShadowingResult`).

    A real ``dict`` (``isinstance(x, dict)``, ``json.dumps``, ``dict(x)``, ``{**x}``): every
    read builds it first, then reads the dict itself. Until then the dict holds the ``keys``
    it will have (values None), so code that reads a dict's size or keys directly in C (e.g.
    ``json``'s check for an empty dict) sees the built one's. Writes raise
    :class:`TypeError`; a copy or a pickle is the plain dict.
    """

    __slots__ = ("_build",)

    def __init__(self, build: Callable[[], dict[str, _V]], keys: dict[str, None]) -> None:
        """Keep ``build`` for the first read; ``keys``: the built dict's keys, values None."""
        dict.update(self, keys)
        self._build: Callable[[], dict[str, _V]] | None = build

    def _get(self) -> dict[str, _V]:
        build = self._build
        if build is not None:
            data = build()
            dict.clear(self)
            dict.update(self, data)
            self._build = None
        return self

    def __getitem__(self, key: str) -> _V:
        if self._build is not None:
            self._get()
        return dict.__getitem__(self, key)

    def __iter__(self) -> Iterator[str]:
        return dict.__iter__(self._get())

    def __reversed__(self) -> Iterator[str]:
        return dict.__reversed__(self._get())

    def __len__(self) -> int:
        return dict.__len__(self._get())

    def __contains__(self, key: object) -> bool:
        return dict.__contains__(self._get(), key)

    def get(self, key: str, default: Any = None) -> Any:
        return dict.get(self._get(), key, default)

    def keys(self) -> KeysView[str]:  # type: ignore[override]
        return dict.keys(self._get())

    def values(self) -> ValuesView[_V]:  # type: ignore[override]
        return dict.values(self._get())

    def items(self) -> ItemsView[str, _V]:  # type: ignore[override]
        return dict.items(self._get())

    def copy(self) -> dict[str, _V]:
        return dict(dict.items(self._get()))

    def __or__(self, other: Any) -> Any:
        return dict.__or__(self.copy(), other)

    def __ror__(self, other: Any) -> Any:
        return dict.__ror__(self.copy(), other)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, _Lazy):
            other._get()
        return dict.__eq__(self._get(), other)

    def __ne__(self, other: object) -> bool:
        if isinstance(other, _Lazy):
            other._get()
        return dict.__ne__(self._get(), other)

    __hash__ = None  # a mapping, like dict

    def __repr__(self) -> str:
        return dict.__repr__(self._get())

    def __reduce__(self) -> tuple[Any, ...]:
        return dict, (self.copy(),)

    def _read_only(self, *args: Any, **kwargs: Any) -> Any:
        raise TypeError("a ShadowingResult's mappings are read-only: copy it with dict(...)")

    __setitem__ = __delitem__ = __ior__ = _read_only
    clear = pop = popitem = setdefault = update = _read_only


@dataclass(frozen=True)
class ShadowingResult:
    """What risk shadowing found, with everything needed to explain it.

    Attributes:
        ego: The ego's id.
        filtered: Ids of the other agents that cannot reach the ego, in input order.
        relevant: Ids of the other agents to keep for the planner, in input order.
        reachability: 1-D reachability interval ``(lo, hi)`` along its own path of every agent,
            ego included [m].
        collision_points: Every agent's collision points, sorted along its path (in scenes
            with many colliding pairs built on first access: the intervals come from arrays).
        blocked_by: Per agent, the id whose collision point ends its reachability area (None:
            the area ends at the prediction horizon). With behaviour hypotheses, where the
            furthest-reaching hypothesis runs free but another is cut: the blocker of the cut
            hypothesis that would have reached furthest (the agent a shadow comes from).
        distances: Per other agent, the distance between its 2-D reachability area and the
            ego's [m] (shapely); filtered iff ``>= d_thr``. Where the areas' bands are far
            enough apart to prove this, the bands' distance. Measured on first access (the
            filter decides with closed-form bounds, module docstring).
        area_parts: Per agent, the pieces whose union is its 2-D reachability area: the band
            swept along its path and, where the path curves, the footprints that stick out of
            it (:mod:`rs_gym.footprint`); exact shapely polygons, built on first access.
        config: The settings used.
        cleared: With ``config.expiring_shadows``: ``{agent id: (blocker id, t_clear)}`` for
            every agent whose first collision point did not end its area because the blocker
            leaves its way at ``t_clear`` [s] (:func:`rs_gym.reachability.expire_shadows`).
        reason: Per other agent, in input order: ``"relevant"``, ``"shadowed"`` (filtered,
            but relevant if it were alone with the ego) or ``"out_of_reach"`` (filtered even
            alone with the ego); see the module docstring. Worked out on first access (a
            filter call that only needs ``filtered`` does not pay for it).

    ``distances``, ``area_parts``, ``reason`` and (with many colliding pairs)
    ``collision_points`` are read-only dicts built on first read (``isinstance(x, dict)``,
    ``json.dumps(result.reason)``; writes raise :class:`TypeError`; a copy or pickle is a
    plain dict); ``==`` and ``repr`` of the result build them.
    """

    ego: str
    filtered: tuple[str, ...]
    relevant: tuple[str, ...]
    reachability: dict[str, tuple[float, float]]
    collision_points: Mapping[str, tuple[CollisionPoint, ...]]
    blocked_by: dict[str, str | None]
    distances: Mapping[str, float]
    area_parts: Mapping[str, tuple[shapely.Polygon, ...]] = field(repr=False, compare=False)
    config: ShadowingConfig = field(default_factory=ShadowingConfig)
    cleared: dict[str, tuple[str, float]] = field(default_factory=dict)
    reason: Mapping[str, str] = field(default_factory=dict)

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
        """Return the relevant agents among ``others`` (the planner's input), in their order.

        Raises:
            ValueError: If ``others`` is not a sequence of :class:`rs_gym.Agent`.
        """
        keep = set(self.relevant)
        try:
            return [a for a in others if a.id in keep]
        except (AttributeError, TypeError):
            pass  # say what is wrong (the common case pays nothing for the checks)
        if isinstance(others, (str, bytes, Agent)) or not isinstance(others, Sequence):
            raise ValueError(
                f"select: others must be a sequence of rs_gym.Agent, got {type(others).__name__}"
                " (pass the list given to the filter)"
            )
        for k, agent in enumerate(others):
            if not isinstance(agent, Agent):
                raise ValueError(
                    f"select: others[{k}] must be an rs_gym.Agent, got {type(agent).__name__}"
                )
        raise ValueError("select: others must be a sequence of rs_gym.Agent")  # pragma: no cover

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

    Fails closed: an agent whose fields lie outside the representable bounds of
    :mod:`rs_gym._validation` (only possible past :class:`Agent`'s checks, e.g. with
    ``object.__setattr__``) is kept as relevant and left out of the others' areas; any NaN/inf
    reachability interval or area distance keeps its agent. Each with a
    :class:`RuntimeWarning` naming the agents; where the ego is concerned, every agent is kept.

    Raises:
        ValueError: On invalid agents (see :func:`rs_gym.agent.check_agents`) or config, or a
            scene whose arrays would take more than about 1 GB
            (:func:`rs_gym.config.check_scene_arrays`: counted on its agents, hypothesis rows
            and candidate pairs, before they are allocated).

    Examples:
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
    _check_single_path(config, "risk_shadowing(config=...)")
    others = check_agents(ego, others)
    agents = (ego, *others)
    for a in agents:  # Agent checks these when built: only a field set past that fails here
        if not (
            0.0 < a.length <= MAX_SIZE
            and 0.0 < a.width <= MAX_SIZE
            and 0.0 <= a.speed <= MAX_SPEED
            and -MAX_ARC_LENGTH <= a.s <= MAX_ARC_LENGTH
        ):
            unsure = {b.id: why for b in agents if (why := unrepresentable(b)) is not None}
            return _fail_closed(ego, others, config, unsure)
    return _filter(agents, config)


def _filter(agents: tuple[Agent, ...], config: ShadowingConfig) -> ShadowingResult:
    """:func:`risk_shadowing` on checked, representable ``agents`` (the ego first)."""
    ego = agents[0]
    ids = [a.id for a in agents]
    every = dict.fromkeys(ids)  # the keys of the lazy dicts (_Lazy)
    rows = None
    points: Mapping[str, tuple[CollisionPoint, ...]]
    if config.behaviour is None:
        colliding = _collide(agents, config)
        encounters: Callable[[], Sequence[Encounter]] = colliding.encounters
        few = len(colliding) <= _FEW_ENCOUNTERS and not _kernels.ENABLED  # compiled: arrays
        if config.expiring_shadows or few:
            lo, hi, blocked_by, cleared, points = _intervals(agents, encounters(), config)
        else:  # the intervals from the arrays; the points only when asked for
            lo, hi, blocked_by = colliding.first_points(config.horizon, config.rear_end)
            cleared = {}
            points = _Lazy(
                lambda: collision_points_by_agent(agents, encounters(), config.rear_end), every
            )
    else:
        rows = config.behaviour.rows(agents, fixed=1, d_thr=config.d_thr)
        steps = round(config.horizon / config.dt) + 1
        check_scene_arrays("risk_shadowing's behaviour hypotheses", len(rows.ids), 0, steps)
        row_agents = [
            dataclasses.replace(agents[k], id=key)
            for k, key in zip(rows.owner.tolist(), rows.ids, strict=True)
        ]
        found = collision_encounters(
            row_agents, config, arclength=rows.arclength(config.times), groups=rows.owner
        )
        encounters = lambda: found  # noqa: E731
        lo, hi, blocked_by, cleared, points = _intervals(agents, found, config, rows)
    far = ~_areas_near(agents, lo, hi, config)
    geometry = _Geometry(agents, lo, hi, config)
    out = far.tolist()
    others = dict.fromkeys(ids[1:])
    result = ShadowingResult(
        ego=ego.id,
        filtered=tuple(key for key, gone in zip(ids[1:], out, strict=True) if gone),
        relevant=tuple(key for key, gone in zip(ids[1:], out, strict=True) if not gone),
        reachability=dict(zip(ids, zip(lo.tolist(), hi.tolist(), strict=True), strict=True)),
        collision_points=points,
        blocked_by=dict(zip(ids, blocked_by, strict=True)),
        distances=_Lazy(geometry.distances, others),
        area_parts=_Lazy(geometry.parts_by_id, every),
        config=config,
        cleared=cleared,
        reason=_Lazy(lambda: _reasons(agents, encounters(), hi, far, config, rows), others),
    )
    return result


def _fail_closed(
    ego: Agent, others: tuple[Agent, ...], config: ShadowingConfig, unsure: dict[str, str]
) -> ShadowingResult:
    """:func:`risk_shadowing` of a scene with agents outside the representable bounds.

    The filter fails closed: every agent in ``unsure`` (id: why) is kept as relevant, with a
    :class:`RuntimeWarning` naming it, and left out of the scene the others are filtered in
    (its collision points cut no area, so every other area can only get longer, and no
    agent is filtered that would be kept with it). Where the ego is among them, every agent
    is kept. An unsure agent's area ends at the horizon (``blocked_by`` None, no collision
    points, no area pieces) and its distance is NaN.
    """
    names = "; ".join(f"{key!r}: {why}" for key, why in unsure.items())
    keep_all = ego.id in unsure
    warnings.warn(
        f"risk_shadowing: agents outside the representable bounds of rs_gym._validation"
        f" ({names}): "
        + (
            "the ego is among them, so every agent is kept as relevant"
            if keep_all
            else "kept as relevant, the others filtered without them"
        )
        + " (the filter fails closed)",
        RuntimeWarning,
        stacklevel=3,
    )
    agents = (ego, *others)
    base = None if keep_all else _filter(tuple(a for a in agents if a.id not in unsure), config)
    done = () if base is None else base.filtered

    def free(agent: Agent) -> tuple[float, float]:
        return (agent.s, agent.s + agent.speed * config.horizon)

    def merged(field: str, fill: Any, among: Sequence[Agent]) -> Callable[[], dict[str, Any]]:
        def build() -> dict[str, Any]:
            if base is None:
                return {a.id: fill for a in among}
            known: Mapping[str, Any] = getattr(base, field)
            return {a.id: known[a.id] if a.id not in unsure else fill for a in among}

        return build

    every, rest = dict.fromkeys(a.id for a in agents), dict.fromkeys(a.id for a in others)
    return ShadowingResult(
        ego=ego.id,
        filtered=done,
        relevant=tuple(a.id for a in others if a.id not in done),
        reachability={
            a.id: free(a) if base is None or a.id in unsure else base.reachability[a.id]
            for a in agents
        },
        collision_points=_Lazy(merged("collision_points", (), agents), every),
        blocked_by={
            a.id: None if base is None or a.id in unsure else base.blocked_by[a.id] for a in agents
        },
        distances=_Lazy(merged("distances", math.nan, others), rest),
        area_parts=_Lazy(merged("area_parts", (), agents), every),
        config=config,
        cleared={} if base is None else dict(base.cleared),
        reason=_Lazy(merged("reason", "relevant", others), rest),
    )


class _Geometry:
    """The exact shapely areas of one filter call and their distances, built when asked."""

    def __init__(
        self, agents: Sequence[Agent], lo: np.ndarray, hi: np.ndarray, config: ShadowingConfig
    ) -> None:
        self.agents, self.lo, self.hi, self.config = agents, lo, hi, config

    @cached_property
    def parts(self) -> list[tuple[shapely.Polygon, ...]]:
        """Every agent's area pieces (:func:`_area_parts`)."""
        return _area_parts(self.agents, self.lo, self.hi, self.config.margin)

    def parts_by_id(self) -> dict[str, tuple[shapely.Polygon, ...]]:
        """Return :attr:`parts` keyed by agent id."""
        return {a.id: self.parts[k] for k, a in enumerate(self.agents)}

    def distances(self) -> dict[str, float]:
        """Return every other agent's distance to the ego's area (:func:`_area_gaps`)."""
        gaps = _area_gaps(self.agents, self.parts, self.config)
        return {a.id: float(gap) for a, gap in zip(self.agents[1:], gaps, strict=True)}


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
    rows: HypothesisRows | None = None,
) -> dict[str, str]:
    """Return every other agent's reason: relevant, shadowed or out of reach.

    A filtered agent is shadowed iff, alone with the ego (only their mutual encounter, the
    same rules), the two areas come within ``d_thr``. Alone, areas only get longer; where
    both alone intervals equal the scene's, the areas are the same and the agent is out of
    reach without any geometry. The others are measured with :func:`_areas_near`, grouped by
    the ego's alone end (most share one: the ego's free end or its scene end).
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
    groups: dict[float, list[tuple[int, float]]] = {}
    for k, agent in enumerate(agents[1:], start=1):
        if not far[k - 1]:
            reason[agent.id] = "relevant"
            continue
        pair = (ego, agent)
        mutual = with_ego.get(k, [])
        pair_rows = None if rows is None else rows.restrict([0, k])
        _, hi2, *_ = _intervals(pair, mutual, config, pair_rows)
        reason[agent.id] = "out_of_reach"  # unless its alone areas meet below
        if hi2[0] != hi[0] or hi2[1] != hi[k]:
            groups.setdefault(float(hi2[0]), []).append((k, float(hi2[1])))
    for ego_end, members in groups.items():
        scene = [ego, *(agents[k] for k, _ in members)]
        lo = np.array([a.s for a in scene])
        ends = np.array([ego_end, *(end for _, end in members)])
        for (k, _), near in zip(members, _areas_near(scene, lo, ends, config), strict=True):
            if near:
                reason[agents[k].id] = "shadowed"
    return reason


def _areas_near(
    agents: Sequence[Agent], lo: np.ndarray, hi: np.ndarray, config: ShadowingConfig
) -> np.ndarray:
    """Return per other agent (``agents[1:]``) whether its area comes within ``d_thr`` of the ego's.

    Exactly ``_area_gaps(...) < d_thr`` on the shapely areas of ``[lo, hi]``, decided where
    it can be in closed form (:func:`rs_gym.footprint.area_rectangles`): the distance between
    two areas is the least distance between their pieces, so with ``d`` the distance between
    a rectangle ``p`` of the ego and a rectangle ``q`` of the agent,
    ``min (d - grow_p - grow_q) >= d_thr`` proves the areas apart and
    ``min (d + shrink_p + shrink_q) < d_thr`` proves them near (each with a rounding
    allowance). In three rounds, each on what the previous one left open:

    1. an area lies within the box of :func:`rs_gym.footprint.area_scans` (the band's
       rectangle, or its piece's vertices padded by the mitred joins' reach, and the curve
       footprints' centres padded by their half diagonal): boxes ``d_thr`` apart prove the
       areas apart, without any numpy call;
    2. rectangle pairs: the separating-axis gap (at most ``d``) for the lower bound, and 0
       where it shows an overlap for the upper one;
    3. the exact rectangle distances.

    Only an agent that none decides (an area ending within a few centimetres of ``d_thr``
    from the ego's, or next to a band that turns) is measured with shapely, as
    :func:`_area_gaps` always did. With :data:`rs_gym._kernels.ENABLED` the scans and the
    three rounds run in one compiled call (:func:`rs_gym._kernels.areas_near`, the same
    decisions).
    """
    n = len(agents)
    if n < 2:
        return np.zeros(0, dtype=bool)
    if not math.isfinite(sum(hi.tolist()) - sum(lo.tolist())):  # NaN/inf: fail closed
        return _near_unsure(agents, lo, hi, config)
    d_thr = config.d_thr
    if _kernels.ENABLED:  # the same scans and rounds, compiled
        table, band = band_table(agents, lo, hi)
        near, open_ = _kernels.areas_near(
            table, band, config.margin, CURVE_SPACING, BUFFER_SLACK, d_thr, _SLACK
        )
        return _measure_open(agents, lo, hi, config, near, open_)
    scans = area_scans(agents, lo, hi, config.margin)
    ex0, ey0, ex1, ey1 = scans[0].box
    scale = max(abs(ex0), abs(ey0), abs(ex1), abs(ey1))
    ask = []
    for k, scan in enumerate(scans[1:], start=1):
        x0, y0, x1, y1 = scan.box
        gx, gy = max(0.0, x0 - ex1, ex0 - x1), max(0.0, y0 - ey1, ey0 - y1)
        scale = max(scale, abs(x0), abs(y0), abs(x1), abs(y1))
        if not gx * gx + gy * gy >= (d_thr + _SLACK * (1.0 + scale)) ** 2:  # else: apart
            ask.append(k)  # (a NaN is never proven apart: it goes on, and fails closed)
    near = np.zeros(n - 1, dtype=bool)
    if not ask:
        return near
    pick = [0, *ask]
    chosen = [agents[k] for k in pick]
    picked = np.array(pick)
    near[picked[1:] - 1] = _rectangles_near(
        chosen, lo[picked], hi[picked], config, [scans[k] for k in pick], _SLACK * (1.0 + scale)
    )
    return near


def _rectangles_near(
    agents: Sequence[Agent],
    lo: np.ndarray,
    hi: np.ndarray,
    config: ShadowingConfig,
    scans: Sequence[AreaScan],
    slack: float,
) -> np.ndarray:
    """Rounds 2, 3 and shapely of :func:`_areas_near`, on the agents the boxes left open.

    ``slack``: the rounding allowance for coordinates as large as the areas' boxes.
    """
    n = len(agents)
    d_thr = config.d_thr
    rects = rectangles_of(agents, scans)
    near = np.zeros(n - 1, dtype=bool)
    xy, grow, radius, owner = rects.xy, rects.grow, rects.radius, rects.owner
    open_ = ~(rects.exact[1:] & rects.exact[0])
    mine = owner == 0
    p, q = mine.nonzero()[0], (~mine).nonzero()[0]
    # Every (other, ego) rectangle pair whose centres are close enough for d < d_thr + grow.
    reach = (radius[q] + grow[q] + (d_thr + slack))[:, None] + (radius[p] + grow[p])
    delta = xy[q][:, None] - xy[p]
    other, ego = (delta.real**2 + delta.imag**2 < reach * reach).nonzero()
    if len(other):
        p, q = p[ego], q[other]
        u, length, width, shrink = rects.direction, rects.length, rects.width, rects.shrink
        pieces = (xy[p], u[p], length[p], width[p], xy[q], u[q], length[q], width[q])
        gap = separation_gaps(*pieces)
        # The separating-axis gap is at most the rectangles' distance d, and d = 0 where it
        # shows an overlap: bounds for every agent at once.
        owner, grow = owner[q] - 1, grow[p] + grow[q]
        lower = np.full(n - 1, np.inf)
        upper = np.full(n - 1, np.inf)
        np.minimum.at(lower, owner, gap - grow)
        meet = gap < -slack
        np.minimum.at(upper, owner[meet], shrink[p[meet]] + shrink[q[meet]])
        near = upper < d_thr - slack
        undecided = ~near & ~(lower >= d_thr + slack)  # NaN: undecided, measured below
        if undecided.any():  # round 3: the exact rectangle distances of the agents still open
            again = undecided[owner]
            dist = rectangle_gaps(*(piece[again] for piece in pieces))
            owner, p, q = owner[again], p[again], q[again]
            lower[undecided] = np.inf
            np.minimum.at(lower, owner, dist - grow[again])
            np.minimum.at(upper, owner, dist + shrink[p] + shrink[q])
            near = upper < d_thr - slack
            undecided &= ~near & ~(lower >= d_thr + slack)
        open_ |= undecided
    return _measure_open(agents, lo, hi, config, near, open_)


def _measure_open(
    agents: Sequence[Agent],
    lo: np.ndarray,
    hi: np.ndarray,
    config: ShadowingConfig,
    near: np.ndarray,
    open_: np.ndarray,
) -> np.ndarray:
    """Return ``near`` with the ``open_`` agents measured on their shapely areas.

    A NaN distance keeps its agent (near), with a :class:`RuntimeWarning`: the filter fails
    closed.
    """
    if open_.any():
        ask = open_.nonzero()[0]
        scene = [agents[0], *(agents[k + 1] for k in ask.tolist())]
        pick = np.concatenate([[0], ask + 1])
        parts = _area_parts(scene, lo[pick], hi[pick], config.margin)
        gaps = _area_gaps(scene, parts, config)
        near[ask] = ~(gaps >= config.d_thr)
        if np.isnan(gaps).any():
            _warn_unsure(
                [a.id for a, gap in zip(scene[1:], gaps.tolist(), strict=True) if gap != gap],
                "a NaN distance between its reachability area and the ego's",
                ego=False,
            )
    return near


def _near_unsure(
    agents: Sequence[Agent], lo: np.ndarray, hi: np.ndarray, config: ShadowingConfig
) -> np.ndarray:
    """:func:`_areas_near` where an interval holds NaN/inf: those agents fail closed.

    Every agent whose interval is not finite is near (kept), with a :class:`RuntimeWarning`
    naming it; the others are decided as usual. Where it is the ego's, every agent is near.
    """
    bad = ~np.isfinite(hi - lo)  # NaN or inf at either end (or an overflowing difference)
    _warn_unsure(
        [a.id for a, b in zip(agents, bad.tolist(), strict=True) if b],
        "a reachability interval that is not finite",
        ego=bool(bad[0]),
    )
    near = np.ones(len(agents) - 1, dtype=bool)
    if bad[0]:
        return near
    good = (~bad[1:]).nonzero()[0] + 1
    if len(good):
        pick = np.concatenate([[0], good])
        near[good - 1] = _areas_near([agents[k] for k in pick.tolist()], lo[pick], hi[pick], config)
    return near


def _warn_unsure(ids: Sequence[str], what: str, *, ego: bool) -> None:
    """Warn that the agents ``ids`` are kept because of a non-finite ``what`` (fail closed)."""
    kept = "every agent is kept (the ego is among them)" if ego else "kept as relevant"
    warnings.warn(
        f"risk shadowing: {', '.join(map(repr, ids))} with {what}: {kept} (the filter fails"
        " closed)",
        RuntimeWarning,
        stacklevel=4,
    )


@cache
def _check_single_path(config: ShadowingConfig, where: str) -> None:
    """Refuse a config :func:`risk_shadowing` cannot run: behaviour and expiring shadows.

    It lifts shadows at constant speed only; :func:`rs_gym.multipath.risk_shadowing_hypotheses`
    lifts a sure stop per behaviour row. ``where`` names the caller's setting in the message.
    """
    if config.behaviour is not None and config.expiring_shadows:
        raise ValueError(
            f"{where}: ShadowingConfig.behaviour and expiring_shadows cannot be combined with"
            " rs_gym.risk_shadowing, which does not combine them (it lifts shadows at constant"
            " speed only): drop one, or filter with rs_gym.multipath.risk_shadowing_hypotheses"
            " (one path per agent is allowed; envs.stock.wrap does)"
        )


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
    gaps: NDArray[np.float64] = shapely.distance(parts[0][0], [p[0] for p in parts[1:]])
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
