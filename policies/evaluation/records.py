"""Recording an episode step by step, for metrics, figures and explanations.

**What counts as filtered, and why.** A step's ``filtered`` are the ids the planner did not
see at that decision. That can be fewer than the filter's ``result.filtered``: a policy may
look again (``RiskMapsPolicy``'s plan check, its pull-away hypothesis) and keep agents the
filter dropped, never the reverse. So every id in ``filtered`` is filtered in ``result`` as
well, and its reason (:attr:`rs_gym.ShadowingResult.reason`: ``"shadowed"`` or
``"out_of_reach"``) is the one of the filter's result of that decision. An agent the filter
dropped but the planner saw anyway counts as seen (neither shadowed nor out of reach).

**Per-decision counts.** Every recorded step is a decision (the final state included, as for
the fractions). At a step an agent is *present* if it is among the step's ``others``, the
agents the filter received (for a system without the filter: the agents the planner saw);
*shadowed* and *out of reach* are the ids of ``filtered`` by their reason; *relevant* are the
present agents the planner saw (present minus the two). :meth:`EpisodeRecord.metrics` gives the
episode's mean of each count (``present_per_decision``, ...): unlike the fractions, whose
denominator is every agent seen anywhere in the episode, they are not diluted where vehicles
come and go (``rs_gym/intersection-dense-v0``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import NDArray

from policies.evaluation.metrics import EpisodeMetrics, episode_metrics
from rs_gym.agent import Agent
from rs_gym.footprint import agent_footprints
from rs_gym.multipath import FilterResult

__all__ = [
    "FILTER_REASONS",
    "GAP_MODELS",
    "EpisodeRecord",
    "StepRecord",
    "body_gap",
    "footprint_gap",
]

FILTER_REASONS = ("shadowed", "out_of_reach")  # why an agent the planner did not see was filtered
#: What a gap is measured between: the simulator's bodies, or the filter's rectangles.
GAP_MODELS = ("bodies", "rectangles")


def footprint_gap(ego: Agent, others: Sequence[Agent]) -> float:
    """Return the smallest distance between the ego's footprint and any other's [m].

    Returns ``inf`` when there are no others, 0 when footprints touch or overlap.
    """
    if not others:
        return math.inf
    polygons = agent_footprints((ego, *others))
    return float(np.min(shapely.distance(polygons[0], polygons[1:])))


def body_gap(
    bodies: Mapping[str, NDArray[np.float64]], ego_id: str, others: Sequence[str]
) -> float:
    """Return the smallest distance between the ego's body and any other's [m].

    Bodies are the simulator's footprints (:attr:`StepRecord.bodies`: four corners each).
    Returns ``inf`` when there are no others, 0 when bodies touch or overlap.

    Raises:
        KeyError: If an id has no body.
    """
    if not others:
        return math.inf
    polygons = shapely.polygons(np.array([bodies[key] for key in (ego_id, *others)]))
    return float(np.min(shapely.distance(polygons[0], polygons[1:])))


@dataclass(frozen=True)
class StepRecord:
    """One recorded time step.

    Attributes:
        time: Simulation time [s].
        speed: Ego speed [m/s].
        acceleration: Ego acceleration [m/s^2].
        jerk: Ego jerk [m/s^3].
        ego: The ego as the filter saw it.
        others: The other agents.
        filtered: Ids the planner did not see at this step (empty without the filter); each
            is filtered in ``result`` too (see the module docstring).
        result: The filter's result, when the policy ran it.
        gap: Footprint distance from the ego to the nearest other agent [m]: between the
            simulator's bodies where ``bodies`` has them, else between the agents'
            rectangles along their paths.
        bodies: The vehicles' real footprints as the simulator has them, by agent id: the
            ``(4, 2)`` corners of highway-env's ``Vehicle.polygon()`` (position and heading
            of the simulated body, which turns off its route's direction in curves: the
            ego's kinematic bicycle by its slip angle, 7 to 15 degrees in the turns). None
            where the env gave none (:func:`policies.evaluation.rollout.simulator_bodies`).
    """

    time: float
    speed: float
    acceleration: float
    jerk: float
    ego: Agent
    others: tuple[Agent, ...]
    filtered: tuple[str, ...] = ()
    result: FilterResult | None = None
    gap: float = math.inf
    bodies: Mapping[str, NDArray[np.float64]] | None = None

    def has_bodies(self, ids: Sequence[str]) -> bool:
        """Whether :attr:`bodies` holds the ego's and every one of ``ids``."""
        return self.bodies is not None and all(key in self.bodies for key in (self.ego.id, *ids))

    def gap_to(self, agent_id: str, *, on: str = "bodies") -> float:
        """Return the distance from the ego to agent ``agent_id`` at this step [m].

        Args:
            agent_id: The other agent (``inf`` where it is not among :attr:`others`).
            on: ``"bodies"``: the simulator's footprints where :attr:`bodies` has both (else
                the rectangles); ``"rectangles"``: the agents' length x width rectangles along
                their paths, as the filter models them.

        Raises:
            ValueError: If ``on`` is neither.
        """
        if on not in GAP_MODELS:
            raise ValueError(f"on must be one of {', '.join(map(repr, GAP_MODELS))}, got {on!r}")
        other = [a for a in self.others if a.id == agent_id]
        if not other:
            return math.inf
        if on == "bodies" and self.has_bodies([agent_id]):
            assert self.bodies is not None
            return body_gap(self.bodies, self.ego.id, [agent_id])
        return footprint_gap(self.ego, other)

    @property
    def reasons(self) -> dict[str, str]:
        """Why each id of ``filtered`` was filtered: ``"shadowed"`` or ``"out_of_reach"``.

        Taken from ``result.reason`` (:meth:`EpisodeRecord.add` checks that it has one).
        """
        if self.result is None:
            return {}
        return {key: self.result.reason[key] for key in self.filtered}


@dataclass
class EpisodeRecord:
    """The steps of one episode and how it ended.

    Attributes:
        policy: Name of the policy that drove the ego.
        scenario: Name of the scenario.
        seed: Reset seed.
        steps: The recorded steps, in time order.
        collided: Whether the ego collided.
        goal_reached: Whether the ego reached its goal.
    """

    policy: str
    scenario: str
    seed: int | None
    steps: list[StepRecord] = field(default_factory=list)
    collided: bool = False
    goal_reached: bool = False

    def add(
        self,
        *,
        time: float,
        speed: float,
        acceleration: float,
        jerk: float,
        ego: Agent,
        others: Sequence[Agent],
        result: FilterResult | None = None,
        filtered: Sequence[str] | None = None,
        bodies: Mapping[str, NDArray[np.float64]] | None = None,
    ) -> StepRecord:
        """Record one step (the gap to the nearest other agent is computed here).

        ``filtered`` are the ids the planner did not see; default: ``result.filtered``.
        ``bodies`` are the simulator's footprints by id (:attr:`StepRecord.bodies`); the gap
        is measured between them when they cover the ego and every other agent.

        Raises:
            ValueError: If ``filtered`` is not empty without a ``result``, or names an id that
                ``result`` did not filter (it has no reason ``"shadowed"`` or
                ``"out_of_reach"`` there).
        """
        reason = {} if result is None else result.reason
        if filtered is not None:
            ids = tuple(filtered)
        else:
            ids = result.filtered if result is not None else ()
        wrong = [key for key in ids if reason.get(key) not in FILTER_REASONS]
        if wrong:
            where = "no result was given" if result is None else "result gives no such reason"
            raise ValueError(
                f"filtered names {wrong!r}, but {where}: every id the planner did not see needs"
                " the filter's reason, shadowed or out_of_reach (result.reason)"
            )
        others = tuple(others)
        ids_others = [a.id for a in others]
        if bodies is not None and all(key in bodies for key in (ego.id, *ids_others)):
            gap = body_gap(bodies, ego.id, ids_others)
        else:
            gap = footprint_gap(ego, others)
        step = StepRecord(
            time=float(time),
            speed=float(speed),
            acceleration=float(acceleration),
            jerk=float(jerk),
            ego=ego,
            others=others,
            filtered=ids,
            result=result,
            gap=gap,
            bodies=bodies,
        )
        self.steps.append(step)
        return step

    def series(self, name: str) -> NDArray[np.float64]:
        """Return a per-step scalar (``time``, ``speed``, ``acceleration``, ``jerk``, ``gap``)."""
        return np.array([getattr(step, name) for step in self.steps], dtype=float)

    @property
    def other_ids(self) -> list[str]:
        """Ids of every other agent seen in the episode, in first-seen order."""
        ids: dict[str, None] = {}
        for step in self.steps:
            ids.update(dict.fromkeys(a.id for a in step.others))
        return list(ids)

    def present_matrix(self) -> NDArray[np.bool_]:
        """Return ``(T, n_others)`` booleans: was agent k among the others at step t.

        Columns follow :attr:`other_ids` (as :meth:`filtered_matrix`); ``(T, 0)`` without
        other agents.
        """
        ids = self.other_ids
        column = {key: k for k, key in enumerate(ids)}
        flags = np.zeros((len(self.steps), len(ids)), dtype=bool)
        for t, step in enumerate(self.steps):
            for agent in step.others:
                flags[t, column[agent.id]] = True
        return flags

    def filtered_matrix(self, reason: str | None = None) -> NDArray[np.bool_]:
        """Return ``(T, n_others)`` booleans: did the planner not see agent k at step t.

        Columns follow :attr:`other_ids`.

        Args:
            reason: Only the agents filtered for this reason (``"shadowed"`` or
                ``"out_of_reach"``, see :attr:`StepRecord.reasons`); None: all of them.

        Raises:
            ValueError: If ``reason`` is not one of those.
        """
        if reason is not None and reason not in FILTER_REASONS:
            raise ValueError(
                f"reason must be one of {', '.join(map(repr, FILTER_REASONS))} or None,"
                f" got {reason!r}"
            )
        ids = self.other_ids
        column = {key: k for k, key in enumerate(ids)}
        flags = np.zeros((len(self.steps), len(ids)), dtype=bool)
        for t, step in enumerate(self.steps):
            why = step.reasons if reason is not None else {}
            for key in step.filtered:
                if reason is None or why[key] == reason:
                    flags[t, column[key]] = True
        return flags

    def metrics(self) -> EpisodeMetrics:
        """Return the :class:`policies.evaluation.metrics.EpisodeMetrics` of the episode.

        The shadowed and out-of-reach fractions count (step, other agent) entries over every
        other agent seen in the episode (:attr:`other_ids`): 0 for a system without the filter,
        NaN for an episode without other agents. The per-decision counts
        (``present_per_decision``, ``shadowed_per_decision``, ``out_of_reach_per_decision``,
        ``relevant_per_decision``) are means over the steps of the numbers of agents present,
        shadowed, out of reach and relevant at each step (see the module docstring): 0 for an
        episode without other agents; shadowed and out of reach 0 and relevant = present for a
        system without the filter.

        Raises:
            ValueError: If nothing was recorded.
        """
        if not self.steps:
            raise ValueError("the episode has no recorded steps")
        gap = self.series("gap")
        return episode_metrics(
            self.series("time"),
            self.series("speed"),
            self.series("acceleration"),
            jerk=self.series("jerk"),
            gap=gap if np.all(np.isfinite(gap)) else None,
            # (T, 0) without other agents: NaN fractions, zero counts
            shadowed=self.filtered_matrix("shadowed"),
            out_of_reach=self.filtered_matrix("out_of_reach"),
            present=self.present_matrix(),
            collided=self.collided,
            goal_reached=self.goal_reached,
        )
