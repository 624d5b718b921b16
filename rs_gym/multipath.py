"""Risk shadowing when other agents may take one of several paths (beyond the paper).

The paper assumes one driving path per agent and names more as a limitation (section IV-C):
"It is possible to consider multiple path options for one agent by applying risk shadowing on
each path and only filtering out another agent if it is obstructed on all its paths." Here an
agent may come with several path hypotheses (e.g. straight on, turn left, turn right at the
next intersection). An agent is filtered only if it cannot reach the ego in EVERY joint
hypothesis: for every path it may take, and whichever path each potential blocker takes (a
blocker that might turn away must not be trusted to block). This is exact for that rule and
conservative (it never filters an agent that some combination of paths lets reach the ego),
at the price of one :func:`rs_gym.risk_shadowing` call per combination of hypotheses.

:func:`risk_shadowing_hypotheses` is the polynomial form for scenes with many agents (a
highway with 50 vehicles, each with up to three lane hypotheses, has far more joint
combinations than can be enumerated). It bounds every joint hypothesis at once: per path
hypothesis of an agent (and per behaviour hypothesis on it, ``ShadowingConfig.behaviour``), a
blocker's collision point ends the area only if EVERY hypothesis of the blocker (all its
paths, all its behaviours) gives it one, at the furthest of those points; the agent's area on
a path is the furthest over its behaviour hypotheses, and the ego's area is bounded the same
way. Because the pair encounters do not depend on third agents, these are exactly the
largest areas over all joint combinations, so an agent it filters is filtered in every
combination: never less conservative than :func:`risk_shadowing_multipath` (it may keep an
agent that the enumeration filters, when the ego's largest area and the agent's come from
different combinations). With one path per agent it equals :func:`rs_gym.risk_shadowing`
with the same config (the behaviour model's sure-blocker rule,
:func:`rs_gym.reachability.hypothesis_intervals`).

With ``ShadowingConfig.expiring_shadows`` (beyond the paper), :func:`risk_shadowing_hypotheses`
lifts a sure stop where some hypothesis of the blocker leaves the stopped row's way within the
horizon (:func:`rs_gym.reachability.expire_shadows` per pair of rows): the row waits until the
blocker has cleared, then drives on; a blocker that may brake to a stop in the way keeps the
stop only if every one of its hypotheses does (a crossing car that may also drive on frees the
way). At constant speed it equals :func:`rs_gym.risk_shadowing` with ``expiring_shadows``.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from rs_gym.agent import Agent, check_agents
from rs_gym.behaviour import (
    BehaviourModel,
    HypothesisRows,
    queued_agents,
)
from rs_gym.config import ShadowingConfig
from rs_gym.encounter import Encounter, collision_encounters
from rs_gym.footprint import footprint_polygons, swept_areas
from rs_gym.prediction import predict_poses
from rs_gym.shadowing import (
    ShadowingResult,
    _area_parts,
    _areas_near,
    _default_config,
    risk_shadowing,
)

__all__ = [
    "FilterResult",
    "HypothesesResult",
    "MultiPathResult",
    "risk_shadowing_hypotheses",
    "risk_shadowing_multipath",
]

MAX_COMBINATIONS = 512  # default cap on the joint hypotheses evaluated


@dataclass(frozen=True)
class MultiPathResult:
    """What risk shadowing found over every joint path hypothesis.

    Attributes:
        filtered: Ids of the other agents filtered in every combination, in input order.
        relevant: Ids of the other agents kept in at least one combination, in input order.
        combinations: Per combination, the hypothesis index chosen for every other agent.
        results: The :class:`rs_gym.ShadowingResult` of every combination (same order).
        witness: Per relevant agent, the index of the first combination in which it is kept:
            ``results[witness[id]].explain(id)`` says how it reaches the ego.
    """

    filtered: tuple[str, ...]
    relevant: tuple[str, ...]
    combinations: tuple[dict[str, int], ...]
    results: tuple[ShadowingResult, ...]
    witness: dict[str, int]


def _hypotheses(
    where: str, entry: Agent | Sequence[Agent], *, owner: str = "one agent"
) -> tuple[Agent, ...]:
    """Return one entry's path hypotheses: an Agent, or a non-empty sequence with one id.

    ``where`` names the entry in the messages (``"others[2]"``, ``"ego"``), ``owner`` whose
    hypotheses they are.
    """
    if isinstance(entry, Agent):
        return (entry,)
    if isinstance(entry, (str, bytes)) or not isinstance(entry, Sequence):
        raise ValueError(
            f"{where} must be an Agent or a sequence of Agents, found {type(entry).__name__}"
        )
    options = tuple(entry)
    if not options:
        raise ValueError(
            f"{where} has no path hypothesis: give an Agent or a non-empty sequence of Agents"
        )
    for option in options:
        if not isinstance(option, Agent):
            raise ValueError(
                f"{where} must be an Agent or a sequence of Agents: every path hypothesis"
                f" must be an Agent, found {type(option).__name__}"
            )
    if len({option.id for option in options}) != 1:
        ids = sorted({option.id for option in options})
        raise ValueError(f"{where}: the hypotheses of {owner} must share its id, got {ids}")
    return options


def risk_shadowing_multipath(
    ego: Agent,
    others: Sequence[Agent | Sequence[Agent]],
    config: ShadowingConfig | None = None,
    *,
    max_combinations: int = MAX_COMBINATIONS,
) -> MultiPathResult:
    """Filter the agents that cannot reach the ego whatever path each other agent takes.

    Args:
        ego: The ego agent (its own path is its plan: one path).
        others: Per other agent, an :class:`Agent` (one path) or a non-empty sequence of
            Agents with the same id, one per path hypothesis (speed and position may differ).
        config: Filter settings; defaults to ``ShadowingConfig()``.
        max_combinations: Largest number of joint hypotheses to evaluate.

    Returns:
        The :class:`MultiPathResult`.

    Raises:
        ValueError: On invalid agents, hypotheses of one agent with different ids, or more
            joint hypotheses than ``max_combinations``.

    Examples:
        >>> from rs_gym.examples import straight_path, truck_example
        >>> ego, (car, truck) = truck_example()
        >>> swerve = Agent("car", straight_path((-60.0, 0.0), (0.0, -16.0)), s=0.0, speed=16.0)
        >>> risk_shadowing_multipath(ego, [[car], truck]).filtered
        ('car',)
        >>> risk_shadowing_multipath(ego, [[car, swerve], truck]).filtered
        ()
    """
    if isinstance(others, (str, bytes, Agent)) or not isinstance(others, Sequence):
        raise ValueError(
            f"others must be a sequence of Agents or of hypothesis lists, got"
            f" {type(others).__name__}"
        )
    options = [_hypotheses(f"others[{k}]", entry) for k, entry in enumerate(others)]
    count = 1
    for agent_options in options:
        count *= len(agent_options)
    if count > max_combinations:
        raise ValueError(
            f"{count} joint path hypotheses exceed max_combinations={max_combinations};"
            " prune unlikely paths or raise max_combinations"
        )
    ids = [agent_options[0].id for agent_options in options]
    combinations, results = [], []
    for choice in itertools.product(*(range(len(o)) for o in options)):
        scene = [options[k][index] for k, index in enumerate(choice)]
        results.append(risk_shadowing(ego, scene, config))
        combinations.append(dict(zip(ids, choice, strict=True)))
    witness: dict[str, int] = {}
    for index, result in enumerate(results):
        for key in result.relevant:
            witness.setdefault(key, index)
    return MultiPathResult(
        filtered=tuple(key for key in ids if key not in witness),
        relevant=tuple(key for key in ids if key in witness),
        combinations=tuple(combinations),
        results=tuple(results),
        witness=witness,
    )


@dataclass(frozen=True)
class HypothesesResult:
    """What :func:`risk_shadowing_hypotheses` found.

    Attributes:
        ego: The ego's id.
        filtered: Ids of the other agents that cannot reach the ego on any path hypothesis
            (whatever the others do), in input order.
        relevant: Ids of the other agents kept, in input order.
        reason: Per other agent: ``"relevant"``, ``"shadowed"`` (filtered, but relevant if it
            were alone with the ego) or ``"out_of_reach"`` (filtered even alone with the
            ego), as :attr:`rs_gym.ShadowingResult.reason`.
        paths: Per agent (ego first), its path hypotheses as given (the ego: one, unless it
            was given several).
        reachability: Per agent, the 1-D interval ``(lo, hi)`` along each of its path
            hypotheses [m]: the furthest over its behaviour hypotheses.
        blocked_by: Per agent, per path hypothesis, whose sure collision point ends that
            interval (None: the horizon, or, with ``expiring_shadows``, a lifted stop).
        witness: Per relevant agent, the index of its first path hypothesis whose area comes
            within ``d_thr`` of the ego's.
        config: The settings used.
    """

    ego: str
    filtered: tuple[str, ...]
    relevant: tuple[str, ...]
    reason: dict[str, str]
    paths: dict[str, tuple[Agent, ...]]
    reachability: dict[str, tuple[tuple[float, float], ...]]
    blocked_by: dict[str, tuple[str | None, ...]]
    witness: dict[str, int]
    config: ShadowingConfig

    @property
    def shadowed(self) -> tuple[str, ...]:
        """Ids filtered because a third agent blocks the way (reason ``"shadowed"``)."""
        return tuple(key for key, why in self.reason.items() if why == "shadowed")

    @property
    def out_of_reach(self) -> tuple[str, ...]:
        """Ids filtered even alone with the ego (reason ``"out_of_reach"``)."""
        return tuple(key for key, why in self.reason.items() if why == "out_of_reach")

    @property
    def areas(self) -> dict[str, shapely.Geometry]:
        """The 2-D reachability area of every agent, ego included (margin included).

        Per agent the union of its areas on each path hypothesis (``reachability``): each the
        swept band plus the curve footprints, the pieces of
        :attr:`rs_gym.ShadowingResult.areas` (for plots and overlays; the filter never needs
        it). Built on every access.
        """
        found = {}
        for key, paths in self.paths.items():
            lo, hi = (np.array(x) for x in zip(*self.reachability[key], strict=True))
            parts = _area_parts(list(paths), lo, hi, self.config.margin)
            found[key] = shapely.union_all([piece for part in parts for piece in part])
        return found


#: What a filter call returns: one path per agent (:func:`rs_gym.risk_shadowing`) or
#: hypotheses (:func:`risk_shadowing_hypotheses`); both have ``filtered``, ``relevant``,
#: ``reason``, ``blocked_by``, ``areas`` and ``config``.
FilterResult = ShadowingResult | HypothesesResult


@dataclass(frozen=True, eq=False)
class _Scene:
    """The flattened hypotheses of one call: path agents, behaviour rows and their owners."""

    paths: list[Agent]  # ego first, then every path hypothesis of every other agent
    owner: NDArray[np.intp]  # (paths,) agent index (0: ego) of every path hypothesis
    rows: HypothesisRows  # behaviour rows over ``paths`` (rows.owner: path index)
    agent_of_row: NDArray[np.intp]  # (rows,) agent index of every row
    encounters: list[Encounter]
    row_index: dict[str, int]  # row id -> row
    count: NDArray[np.intp]  # (agents,) blocking rows per agent
    blocks: list[bool]  # (rows,) whether each row counts as a blocker (rows.blocking)
    owner_first: NDArray[np.intp]  # (agents,) index of every agent's first path hypothesis


def _renamed(agent: Agent, key: str) -> Agent:
    """Return a copy of a validated ``agent`` with the id ``key``.

    ``dataclasses.replace`` without re-running the validation: the other fields are already
    checked, and a highway scene renames several hundred rows per call.
    """
    new = object.__new__(Agent)
    new.__dict__.update(agent.__dict__)
    new.__dict__["id"] = key
    return new


def _near_ego(
    paths: Sequence[Agent],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    n_ego: int,
    config: ShadowingConfig,
) -> NDArray[np.bool_]:
    """Return per path after the ego's first ``n_ego`` whether its area comes near any of them.

    The ego's area is the union of its areas on each path, and the distance to a union is
    the least distance to its parts: one :func:`rs_gym.shadowing._areas_near` per ego path.
    """
    near = _areas_near(paths[n_ego - 1 :], lo[n_ego - 1 :], hi[n_ego - 1 :], config)
    rest = list(paths[n_ego:])
    for j in range(n_ego - 1):
        if near.all():
            break
        ask = np.nonzero(~near)[0]
        scene = [paths[j], *(rest[k] for k in ask.tolist())]
        pick = np.concatenate([[j], ask + n_ego])
        near[ask] = _areas_near(scene, lo[pick], hi[pick], config)
    return near


def _rows_of(
    paths: list[Agent],
    first: Sequence[Agent],
    config: ShadowingConfig,
    ego_behaviour: BehaviourModel | None = None,
    *,
    fixed: int = 1,
) -> HypothesisRows:
    """Return the behaviour rows of every path hypothesis, ego first (one row: constant speed).

    Without a model every path gets its constant-speed row; ``ego_behaviour`` gives the ego
    (its ``fixed`` path hypotheses, ``paths[:fixed]``) that model's hypotheses instead of
    constant speed alone. Queued agents are judged on the main hypotheses (``first``) only.
    """
    model = BehaviourModel() if config.behaviour is None else config.behaviour
    queued: set[str] = set()
    if model.queued_only and model.pull_away > 0:
        queued = queued_agents(
            first, stopped=model.stopped, queue_gap=model.queue_gap, d_thr=config.d_thr, skip=1
        )
    return model.rows(paths, fixed=fixed, queued=queued, fixed_behaviour=ego_behaviour)


def _row_ends(
    scene: _Scene, encounters: Sequence[Encounter], rear_end: str
) -> tuple[dict[int, tuple[float, int]], dict[int, dict[int, tuple[float, float]]]]:
    """Return ``{row: (end, blocker agent)}`` for every row that a blocker SURELY stops.

    A blocker surely stops a row when every blocking row of the blocker (all its paths and
    behaviours, ``HypothesisRows.blocking``) gives it a collision point (the rear-end rule
    per pair of rows); the furthest of those points counts, and the nearest such blocker
    ends the row's area. Rows not in the dict run to their free end. Second: per stopped
    row, ``{blocker row: (collision point along the row, its time)}`` of that blocker.
    """
    index = scene.row_index
    agent = scene.agent_of_row
    hits: dict[int, dict[int, dict[int, tuple[float, float]]]] = {}
    blocks = scene.blocks
    for e in encounters:
        ra, rb = index[e.a], index[e.b]
        follower = e.follower if rear_end == "follower" else None
        if follower != e.b and blocks[rb]:
            hits.setdefault(ra, {}).setdefault(int(agent[rb]), {})[rb] = (e.l_a, e.tce)
        if follower != e.a and blocks[ra]:
            hits.setdefault(rb, {}).setdefault(int(agent[ra]), {})[ra] = (e.l_b, e.tce)
    ends: dict[int, tuple[float, int]] = {}
    when: dict[int, dict[int, tuple[float, float]]] = {}
    for r, found in hits.items():
        best: tuple[float, int] | None = None
        for j, got in found.items():
            if len(got) == scene.count[j]:
                end = max(point[0] for point in got.values())
                if best is None or end < best[0]:
                    best = (end, j)
        if best is not None:
            ends[r] = best
            when[r] = found[best[1]]
    return ends, when


def _expire(
    row_agents: Sequence[Agent],
    arclength: NDArray[np.float64],
    travel: NDArray[np.float64],
    free_end: NDArray[np.float64],
    stops: tuple[dict[int, tuple[float, int]], dict[int, dict[int, tuple[float, float]]]],
    config: ShadowingConfig,
) -> tuple[dict[int, tuple[float, int]], dict[int, float]]:
    """Lift the sure stops that some hypothesis of the blocker frees (``expiring_shadows``).

    :func:`rs_gym.reachability.expire_shadows` per pair of rows. A row's way beyond the
    collision point ``l`` that a blocking row gives it is the area its footprint sweeps from
    ``l`` to its free end; the blocking row, predicted on its own hypothesis from the time of
    that point on, *clears* at the first time ``t_clear`` after which its footprint stays
    ``d_thr`` or more away from that way (never, if it is within ``d_thr`` at the horizon:
    it stands, brakes to a stop or is still crossing there). Under a clearing hypothesis the
    row waits until ``t_clear`` and then drives on as its own hypothesis would, to
    ``l + travelled(horizon - t_clear)`` (at most its free end); later collision points do
    not cut that (they were predicted without the wait), which errs on the side of keeping
    agents. The row's end is the furthest over the blocker's hypotheses (as the sure-stop
    rule takes the furthest point): so one hypothesis of the blocker that leaves the way in
    time lifts the stop, and a leader that stays ahead of its follower keeps it.

    Args:
        row_agents: The behaviour rows as agents (their ids are the row ids).
        arclength: ``(rows, T)`` every row's arc length at ``config.times``.
        travel: ``(rows, T)`` every row's distance from its start after
            ``config.horizon - config.times`` [m].
        free_end: ``(rows,)`` every row's arc length at the horizon, unblocked.
        stops: What :func:`_row_ends` returned.
        config: Filter settings (times, ``d_thr``).

    Returns:
        ``(ends, lifted)``: the stops that last, and ``{row: new end}`` for the lifted ones.
    """
    ends, when = stops
    times = config.times
    kept: dict[int, tuple[float, int]] = {}
    lifted: dict[int, float] = {}
    for r, (end, j) in ends.items():
        furthest = end
        for rb, (point, tce) in when[r].items():
            if furthest >= free_end[r]:
                break  # lifted to the free end already: no blocker can lift it further
            if free_end[r] <= point:
                continue
            later = np.nonzero(times >= tce - 1e-9)[0]
            blocker = row_agents[rb]
            _, xy, direction = predict_poses([blocker], times[later], arclength[rb : rb + 1, later])
            way = swept_areas([row_agents[r]], [point], [free_end[r]])[0]
            last = footprint_polygons(xy[0, -1:], direction[0, -1:], blocker.length, blocker.width)
            if shapely.distance(way, last[0]) < config.d_thr:
                continue  # still in the way at the horizon: under this hypothesis it lasts
            polygons = footprint_polygons(xy[0], direction[0], blocker.length, blocker.width)
            inside = np.nonzero(shapely.distance(way, polygons) < config.d_thr)[0]
            clear = int(later[inside[-1] + 1]) if inside.size else int(later[0])
            furthest = max(furthest, min(point + float(travel[r, clear]), float(free_end[r])))
        if furthest > end:
            lifted[r] = furthest
        else:
            kept[r] = (end, j)
    return kept, lifted


def _row_stops(
    scene: _Scene,
    encounters: Sequence[Encounter],
    free_end: NDArray[np.float64],
    config: ShadowingConfig,
    expiry: tuple[Sequence[Agent], NDArray[np.float64], NDArray[np.float64]] | None,
    free_rows: int = 0,
) -> tuple[dict[int, tuple[float, int]], NDArray[np.float64]]:
    """Return the lasting sure stops (:func:`_row_ends`) and every row's interval end.

    ``expiry`` (the row agents, their arc lengths and :func:`_expire`'s ``travel``) lifts
    the stops whose blocker leaves the way; None keeps every stop (the paper's areas). The
    first ``free_rows`` rows (the ego's, with ``ego_stops=False``) are never stopped.
    """
    stops = _row_ends(scene, encounters, config.rear_end)
    if free_rows:
        ends, when = stops
        stops = (
            {r: end for r, end in ends.items() if r >= free_rows},
            {r: got for r, got in when.items() if r >= free_rows},
        )
    hi_row = free_end.copy()
    if expiry is None:
        ends = stops[0]
    else:
        ends, lifted = _expire(*expiry, free_end, stops, config)
        for r, end in lifted.items():
            hi_row[r] = end
    for r, (end, _) in ends.items():
        hi_row[r] = end
    return ends, hi_row


def _path_ends(
    scene: _Scene, hi_row: NDArray[np.float64], ends: dict[int, tuple[float, int]]
) -> tuple[NDArray[np.float64], list[str | None]]:
    """Return every path hypothesis' interval end (its furthest row) and that row's blocker."""
    owner = scene.rows.owner
    hi = np.full(len(scene.paths), -np.inf)
    np.maximum.at(hi, owner, hi_row)
    # the first row reaching that end (constant speed on a tie): rows are grouped by path
    at_max = np.nonzero(hi_row == hi[owner])[0]
    best = at_max[np.unique(owner[at_max], return_index=True)[1]]
    blocker: list[str | None] = []
    for r in best.tolist():
        got = ends.get(r)
        blocker.append(None if got is None else scene.paths[int(scene.owner_first[got[1]])].id)
    return hi, blocker


def risk_shadowing_hypotheses(
    ego: Agent | Sequence[Agent],
    others: Sequence[Agent | Sequence[Agent]],
    config: ShadowingConfig | None = None,
    *,
    ego_behaviour: BehaviourModel | None = None,
    ego_stops: bool = True,
) -> HypothesesResult:
    """Filter the agents that cannot reach the ego on any path, bounding all joint hypotheses.

    Polynomial in the number of hypotheses (one closest-encounter computation over all
    (path, behaviour) rows, pairs of one agent skipped); see the module docstring for the
    rule and why it never filters an agent that some joint hypothesis lets reach the ego.
    ``config.behaviour`` (if set) gives every path hypothesis its behaviour hypotheses; the
    ego keeps its path (or each of its path hypotheses), at constant speed unless
    ``ego_behaviour`` is given.

    Args:
        ego: The ego agent (its own path is its plan), or, beyond the paper, a non-empty
            sequence of Agents with the ego's id, one per path the ego may take (e.g. a policy
            that may change lanes): the ego's area is then the union of its areas on every
            path, so an agent is kept if it comes within ``d_thr`` of any of them, and the ego
            blocks another agent only under every one of its (path, behaviour) hypotheses.
        others: Per other agent, an :class:`Agent` or a non-empty sequence of Agents with the
            same id, one per path hypothesis (the first is its main one).
        config: Filter settings; defaults to ``ShadowingConfig()``. ``expiring_shadows``
            lifts the sure stops some hypothesis of the blocker frees (module docstring),
            with or without a behaviour model.
        ego_behaviour: Beyond the paper: speed hypotheses of the ego too (e.g. when the ego
            is driven by a policy that the filter does not know, such as an RL agent that
            reads the filtered observation): the ego's area runs to its furthest hypothesis,
            and the ego blocks another agent only under every one of them. None (default):
            the ego keeps constant speed, its plan.
        ego_stops: Whether a sure collision point ends the ego's area, as it ends every
            other agent's (the paper: the ego's area ends at its first collision point).
            False (beyond the paper): the ego's area always runs to its free end, the
            furthest its hypotheses drive in the horizon. A policy the filter does not know
            may wait until a blocker has left and then drive on past the blocker's point, so
            only an uncut area bounds every position it can reach; with ``ego_behaviour``
            bounding its speed (:func:`envs.ego.ego_speed_model`), an agent filtered then
            cannot come within ``d_thr`` of the ego however it drives (the wrapper's sound
            default, :class:`rs_gym.wrappers.RiskShadowingObservation`).

    Returns:
        The :class:`HypothesesResult`.

    Raises:
        ValueError: On invalid agents, hypotheses of one agent with different ids, or a
            config that is not a :class:`ShadowingConfig`.

    Examples:
        >>> from rs_gym.examples import straight_path, truck_example
        >>> ego, (car, truck) = truck_example()
        >>> swerve = Agent("car", straight_path((-60.0, 0.0), (0.0, -16.0)), s=0.0, speed=16.0)
        >>> risk_shadowing_hypotheses(ego, [car, truck]).filtered
        ('car',)
        >>> risk_shadowing_hypotheses(ego, [[car, swerve], truck]).filtered
        ()
    """
    config = _default_config() if config is None else config
    if not isinstance(config, ShadowingConfig):
        raise ValueError(f"config must be a ShadowingConfig or None, got {type(config).__name__}")
    if isinstance(others, (str, bytes, Agent)) or not isinstance(others, Sequence):
        raise ValueError(
            f"others must be a sequence of Agents or of hypothesis lists, got"
            f" {type(others).__name__}"
        )
    egos = _hypotheses("ego", ego, owner="the ego")
    ego = egos[0]
    n_ego = len(egos)
    options = [_hypotheses(f"others[{k}]", entry) for k, entry in enumerate(others)]
    first = (ego, *check_agents(ego, [o[0] for o in options]))
    paths = [*egos, *(h for o in options for h in o)]
    owner = np.array(
        [0] * n_ego + [k for k, o in enumerate(options, start=1) for _ in o], dtype=np.intp
    )
    rows = _rows_of(paths, first, config, ego_behaviour, fixed=n_ego)
    agent_of_row = owner[rows.owner]
    row_agents = [
        _renamed(paths[p], key) for p, key in zip(rows.owner.tolist(), rows.ids, strict=True)
    ]
    arclength = rows.arclength(config.times)
    found = collision_encounters(row_agents, config, arclength=arclength, groups=agent_of_row)
    starts = np.searchsorted(owner, np.arange(len(first) + 1))
    blocking = rows.blocking
    scene = _Scene(
        paths,
        owner,
        rows,
        agent_of_row,
        found,
        row_index={key: r for r, key in enumerate(rows.ids)},
        count=np.bincount(agent_of_row[blocking], minlength=len(first)),
        blocks=blocking.tolist(),
        owner_first=starts[:-1],
    )
    lo = np.array([a.s for a in paths], dtype=float)
    free_end = rows.arclength(np.array([config.horizon]))[:, 0]
    expiry = None
    if config.expiring_shadows:
        expiry = (row_agents, arclength, rows.travelled(config.horizon - config.times))
    free_rows = 0 if ego_stops else int(np.count_nonzero(agent_of_row == 0))
    stops, hi_row = _row_stops(scene, found, free_end, config, expiry, free_rows)
    hi, blocker = _path_ends(scene, hi_row, stops)
    near = _near_ego(paths, lo, hi, n_ego, config)
    ids = [a.id for a in first]
    witness: dict[str, int] = {}
    with_ego: dict[int, list[Encounter]] = {}
    for e in found:
        a, b = agent_of_row[scene.row_index[e.a]], agent_of_row[scene.row_index[e.b]]
        if a == 0 or b == 0:
            with_ego.setdefault(int(b if a == 0 else a), []).append(e)
    for k in range(1, len(first)):
        reached = np.nonzero(near[starts[k] - n_ego : starts[k + 1] - n_ego])[0]
        if reached.size:
            witness[ids[k]] = int(reached[0])
    reason: dict[str, str] = {}
    for k in range(1, len(first)):
        if ids[k] in witness:
            reason[ids[k]] = "relevant"
            continue
        part = slice(starts[k], starts[k + 1])
        reason[ids[k]] = "out_of_reach"
        # alone with the ego: only their mutual sure points end their rows
        _, mutual_hi = _row_stops(scene, with_ego.get(k, []), free_end, config, expiry, free_rows)
        pair_rows = np.nonzero((agent_of_row == 0) | (agent_of_row == k))[0]
        pair_hi = np.full(len(paths), -np.inf)
        np.maximum.at(pair_hi, rows.owner[pair_rows], mutual_hi[pair_rows])
        mine = slice(0, n_ego)
        if np.any(pair_hi[mine] != hi[mine]) or np.any(pair_hi[part] != hi[part]):
            pair = [*egos, *paths[part]]
            pair_lo = np.concatenate([lo[mine], lo[part]])
            pair_end = np.concatenate([pair_hi[mine], pair_hi[part]])
            if np.any(_near_ego(pair, pair_lo, pair_end, n_ego, config)):
                reason[ids[k]] = "shadowed"
    grouped = {key: tuple(paths[starts[k] : starts[k + 1]]) for k, key in enumerate(ids)}
    ends = list(zip(lo.tolist(), hi.tolist(), strict=True))
    return HypothesesResult(
        ego=ego.id,
        filtered=tuple(key for key in ids[1:] if key not in witness),
        relevant=tuple(key for key in ids[1:] if key in witness),
        reason=reason,
        paths=grouped,
        reachability={key: tuple(ends[starts[k] : starts[k + 1]]) for k, key in enumerate(ids)},
        blocked_by={key: tuple(blocker[starts[k] : starts[k + 1]]) for k, key in enumerate(ids)},
        witness=witness,
        config=config,
    )
