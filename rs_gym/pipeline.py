"""The decision: risk shadowing upstream of the Risk Maps planner, as one env-free component.

:class:`ShadowedPlanner` takes the ego and the other agents (plain ``rs_gym.Agent`` objects)
and returns a :class:`Decision`: the plan, the filter's results and the reasons. Every setting
is a field of :class:`PipelineConfig`; two presets name the systems that are compared:

- :meth:`PipelineConfig.paper`: exactly the paper's system (DESIGN section 2, Presets): the
  filter with the paper's literal rear-end rule (``rear_end="both"``) and constant-velocity
  prediction, one filter call per decision, the planner with ``PlannerConfig()``;
- :meth:`PipelineConfig.default`: the default system, which goes beyond the paper in four
  documented ways, each a field here: the follower-only rear-end rule
  (``ShadowingConfig.rear_end``), a planner that treats the scenario's speed as a target
  rather than a wall and expects followers to brake for the ego (``PlannerConfig.
  speed_margin``, ``return_deceleration``, ``followers_yield``), the pull-away hypothesis for
  queued agents (:class:`PullAway`), and the plan and stop checks (``plan_check``,
  ``stop_check``).

Either preset with ``shadowing=False`` is its baseline: the same planner with the same
settings, fed every agent (``PipelineConfig.filter`` is None).

**Plan check** (``plan_check``): the filter predicts the ego at its current speed, but the
planner may choose to speed up. Near standstill that mismatch made a limit cycle (the stopped
ego's reachability area is its footprint, so crossing agents are filtered, the planner pulls
away, they become relevant, it brakes, ...). So when the chosen plan reaches a higher top
speed than the ego's (by more than ``speed_tolerance``), the filter runs again with the ego
at that top speed; agents relevant there are added (never fewer agents than the paper's
filter) and the planner plans again, at most ``max_plan_checks`` times.

**Stop check** (``stop_check``): when the chosen plan stops (final speed below
``stop_speed``), a stopped ego stays where it stopped beyond the horizon too, so the filter
runs once more with ``expiring_shadows`` (:func:`rs_gym.reachability.expire_shadows`) over
``stop_horizon_factor`` horizons: an agent held back only by a blocker that leaves its way in
that time is seen too.

**Pull-away hypothesis** (``pull_away``, both systems): the constant-speed prediction keeps a
stopped agent where it is, so a car queued behind a truck looks harmless until it has pulled
away. A *queued* agent, one that stands (slower than ``PullAway.stopped``) with another agent
(not the ego) within ``d_thr`` of the next ``PullAway.queue_gap`` metres of its way, gets a
second hypothesis: it drives at ``PullAway.start_speed`` from where it stands. The filter keeps
an agent if either hypothesis reaches the ego (:func:`rs_gym.risk_shadowing_multipath`), and
the planner sees both (the hypothesis as an extra agent with id ``<id>@start``).

Example:
    >>> from rs_gym.examples import truck_example
    >>> ego, others = truck_example()
    >>> decision = ShadowedPlanner(PipelineConfig.paper()).decide(ego, others)
    >>> decision.filtered, decision.reasons
    (('car',), {'car': 'shadowed'})
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rs_gym.agent import Agent
from rs_gym.behaviour import BehaviourModel, queued_agents
from rs_gym.config import ShadowingConfig
from rs_gym.multipath import risk_shadowing_multipath
from rs_gym.planner import Plan, PlannerConfig, RiskMapsPlanner
from rs_gym.shadowing import ShadowingResult, risk_shadowing

__all__ = ["START_SUFFIX", "Decision", "PipelineConfig", "PullAway", "ShadowedPlanner"]

START_SUFFIX = "@start"  # id suffix of a pull-away hypothesis in the planner's input


def _positive(owner: str, name: str, value: object) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(value)
        or value <= 0
    ):
        raise ValueError(f"{owner}.{name} must be a positive finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class PullAway:
    """The pull-away hypothesis of queued agents (see the module docstring).

    Attributes:
        start_speed: Speed of the hypothesis [m/s] (1.5 s of 2 m/s^2).
        stopped: An agent slower than this counts as standing [m/s].
        queue_gap: A standing agent with another agent within ``d_thr`` of this many metres
            of its way ahead of its front bumper is queued [m].
    """

    start_speed: float = 3.0
    stopped: float = 0.5
    queue_gap: float = 10.0

    def __post_init__(self) -> None:
        for name in ("start_speed", "stopped", "queue_gap"):
            object.__setattr__(self, name, _positive("PullAway", name, getattr(self, name)))


def _default_planner() -> PlannerConfig:
    return PlannerConfig(speed_margin=3.0, return_deceleration=1.0, followers_yield=True)


@dataclass(frozen=True)
class PipelineConfig:
    """Every setting of the decision (filter, planner and the checks between them).

    Attributes:
        planner: The planner's settings, the same for the baseline and risk shadowing. Its
            ``v_max`` may be overridden per decision (:meth:`ShadowedPlanner.decide`).
            Default: ``PlannerConfig(speed_margin=3.0, return_deceleration=1.0,
            followers_yield=True)``: the desired speed is a target the ego may exceed by 3 m/s
            and return to at 1 m/s^2, and an agent following the ego in its lane is predicted
            to brake for it (it adds no risk, so the ego never creeps into a car ahead to
            escape a constant-speed follower).
        filter: The filter's settings, or None for the baseline (every agent planned with).
        plan_check: Re-run the filter at the plan's top speed (module docstring).
        max_plan_checks: At most this many plan-check filter runs per decision.
        speed_tolerance: A plan at most this much faster than the ego needs no check [m/s].
        stop_check: Re-run the filter with expiring shadows when the plan stops.
        stop_speed: A plan whose final speed is below this stops [m/s].
        stop_horizon_factor: The stop check looks this many filter horizons ahead.
        pull_away: The pull-away hypothesis of queued agents, or None.
        behaviour: Beyond the paper: the other agents' behaviour model
            (:mod:`rs_gym.behaviour`), used by the filter and the planner alike; it replaces
            ``pull_away`` and ``stop_check`` (they cannot be combined with it). None:
            constant speed.

    Raises:
        ValueError: If a field has the wrong type or range (naming the field).
    """

    planner: PlannerConfig = field(default_factory=_default_planner)
    filter: ShadowingConfig | None = field(default_factory=ShadowingConfig)
    plan_check: bool = True
    max_plan_checks: int = 3
    speed_tolerance: float = 0.05
    stop_check: bool = True
    stop_speed: float = 0.5
    stop_horizon_factor: int = 2
    pull_away: PullAway | None = field(default_factory=PullAway)
    behaviour: BehaviourModel | None = None

    def __post_init__(self) -> None:
        if self.behaviour is not None:
            if not isinstance(self.behaviour, BehaviourModel):
                raise ValueError(
                    "PipelineConfig.behaviour must be a BehaviourModel or None, got"
                    f" {type(self.behaviour).__name__}"
                )
            if self.pull_away is not None or self.stop_check:
                raise ValueError(
                    "PipelineConfig.behaviour replaces pull_away and stop_check: set"
                    " pull_away=None and stop_check=False with it"
                )
        if not isinstance(self.planner, PlannerConfig):
            raise ValueError(
                f"PipelineConfig.planner must be a PlannerConfig, got {type(self.planner).__name__}"
            )
        if self.filter is not None and not isinstance(self.filter, ShadowingConfig):
            raise ValueError(
                "PipelineConfig.filter must be a ShadowingConfig or None (the baseline), got"
                f" {type(self.filter).__name__}"
            )
        if self.pull_away is not None and not isinstance(self.pull_away, PullAway):
            raise ValueError(
                "PipelineConfig.pull_away must be a PullAway or None, got"
                f" {type(self.pull_away).__name__}"
            )
        for name in ("plan_check", "stop_check"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(
                    f"PipelineConfig.{name} must be True or False, got {getattr(self, name)!r}"
                )
        for name in ("max_plan_checks", "stop_horizon_factor"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"PipelineConfig.{name} must be an integer >= 1, got {value!r}")
        for name in ("speed_tolerance", "stop_speed"):
            object.__setattr__(self, name, _positive("PipelineConfig", name, getattr(self, name)))

    @classmethod
    def paper(cls, shadowing: bool = True) -> PipelineConfig:
        """Return exactly the paper's system (with or without its filter).

        The filter with the paper's literal rear-end rule (both agents of a rear end get the
        collision point) and constant-velocity prediction, one filter call per decision (no
        checks, no pull-away hypothesis), the planner with ``PlannerConfig()``.
        """
        return cls(
            planner=PlannerConfig(),
            filter=ShadowingConfig(rear_end="both") if shadowing else None,
            plan_check=False,
            stop_check=False,
            pull_away=None,
        )

    @classmethod
    def default(cls, shadowing: bool = True) -> PipelineConfig:
        """Return the default system (with or without its filter); see the module docstring."""
        return cls() if shadowing else cls(filter=None)


@dataclass(frozen=True, eq=False)
class Decision:
    """One decision of :class:`ShadowedPlanner`, with everything needed to explain it.

    Attributes:
        plan: The planner's :class:`rs_gym.Plan`; ``plan.acceleration`` is the command.
        result: The filter's result at the ego's current speed, every agent at its current
            speed (None for the baseline).
        checks: The plan and stop checks' filter results, in order (empty when none ran).
        filtered: Ids of the other agents the planner did not see, in input order.
        reasons: Why each of ``filtered`` was filtered: ``"shadowed"`` or ``"out_of_reach"``
            (from ``result.reason``).
        hypotheses: The pull-away hypotheses of the queued agents, by id.
    """

    plan: Plan
    result: ShadowingResult | None
    checks: tuple[ShadowingResult, ...]
    filtered: tuple[str, ...]
    reasons: dict[str, str]
    hypotheses: dict[str, Agent]

    @property
    def acceleration(self) -> float:
        """The command to apply now [m/s^2]."""
        return self.plan.acceleration


class ShadowedPlanner:
    """Risk shadowing upstream of Risk Maps: ``decide(ego, others) -> Decision``.

    Args:
        config: The settings (default ``PipelineConfig()``, the default system with its
            filter).
    """

    def __init__(self, config: PipelineConfig | None = None) -> None:
        config = PipelineConfig() if config is None else config
        if not isinstance(config, PipelineConfig):
            raise ValueError(f"config must be a PipelineConfig, got {type(config).__name__}")
        self.config = config
        self._planner = RiskMapsPlanner(config.planner)

    @property
    def planner(self) -> RiskMapsPlanner:
        """The planner of the last decision (its ``v_max`` that decision's)."""
        return self._planner

    def _planner_for(self, v_max: float | None) -> RiskMapsPlanner:
        """The planner at ``v_max`` (None: ``config.planner``'s); rebuilt only when it changes."""
        target = self.config.planner.v_max if v_max is None else v_max
        if target != self._planner.config.v_max:
            self._planner = RiskMapsPlanner(dataclasses.replace(self.config.planner, v_max=target))
        return self._planner

    def decide(
        self,
        ego: Agent,
        others: Sequence[Agent],
        *,
        acceleration: float = 0.0,
        v_max: float | None = None,
    ) -> Decision:
        """Filter (unless this is a baseline), plan, and return the decision.

        Args:
            ego: The ego agent.
            others: The other agents.
            acceleration: The ego's current acceleration [m/s^2] (the planner's first jerk).
            v_max: The desired speed of this decision [m/s] (e.g. the scenario's), overriding
                ``config.planner.v_max`` for this call; None: ``config.planner.v_max``.

        Returns:
            The :class:`Decision`.
        """
        planner = self._planner_for(v_max)
        others = tuple(others)
        config = self.config
        behaviour = config.behaviour
        starts = self._pull_away(others)
        queued = None
        if behaviour is not None and behaviour.queued_only:  # judged on the whole scene
            queued = queued_agents(
                others, stopped=behaviour.stopped, queue_gap=behaviour.queue_gap, d_thr=self._d_thr
            )
        if config.filter is None:
            plan = planner.plan(
                ego,
                self._planned(others, starts),
                acceleration=acceleration,
                behaviour=behaviour,
                queued=queued,
            )
            return Decision(plan, None, (), (), {}, starts)
        shadowing = config.filter
        if behaviour is not None:
            shadowing = dataclasses.replace(shadowing, behaviour=behaviour)
        result, relevant = self._filter(ego, others, starts, shadowing)

        def replan() -> Plan:
            seen = [a for a in others if a.id in relevant]
            return planner.plan(
                ego,
                self._planned(seen, starts),
                acceleration=acceleration,
                behaviour=behaviour,
                queued=queued,
            )

        plan = replan()
        checks: list[ShadowingResult] = []
        while config.plan_check and len(checks) < config.max_plan_checks:
            top = float(np.max(plan.speeds))
            if top <= ego.speed + config.speed_tolerance:
                break
            check_result, check = self._filter(
                dataclasses.replace(ego, speed=top), others, starts, shadowing
            )
            checks.append(check_result)
            if check <= relevant:
                break
            relevant |= check
            plan = replan()
        stop = config.stop_check and not config.filter.expiring_shadows
        if stop and plan.speeds[-1] < config.stop_speed:
            lasting = dataclasses.replace(
                config.filter,
                expiring_shadows=True,
                horizon=config.stop_horizon_factor * config.filter.horizon,
            )
            check_result, check = self._filter(ego, others, starts, lasting)
            checks.append(check_result)
            if not check <= relevant:
                relevant |= check
                plan = replan()
        filtered = tuple(a.id for a in others if a.id not in relevant)
        reasons = {key: result.reason[key] for key in filtered}
        return Decision(plan, result, tuple(checks), filtered, reasons, starts)

    def _pull_away(self, others: tuple[Agent, ...]) -> dict[str, Agent]:
        """Return the pull-away hypothesis of every queued agent, by id."""
        pull = self.config.pull_away
        if pull is None:
            return {}
        queued = queued_agents(
            others, stopped=pull.stopped, queue_gap=pull.queue_gap, d_thr=self._d_thr
        )
        return {
            a.id: dataclasses.replace(a, speed=pull.start_speed) for a in others if a.id in queued
        }

    @property
    def _d_thr(self) -> float:
        return (self.config.filter or ShadowingConfig()).d_thr

    @staticmethod
    def _planned(seen: Sequence[Agent], starts: dict[str, Agent]) -> list[Agent]:
        """The planner's input: the seen agents plus their pull-away hypotheses."""
        hypotheses = (starts[a.id] for a in seen if a.id in starts)
        return [*seen, *(dataclasses.replace(h, id=h.id + START_SUFFIX) for h in hypotheses)]

    @staticmethod
    def _filter(
        ego: Agent,
        others: tuple[Agent, ...],
        starts: dict[str, Agent],
        config: ShadowingConfig,
    ) -> tuple[ShadowingResult, set[str]]:
        """Filter at the given ego; an agent is kept if either of its speed hypotheses is.

        Returns the result with every agent at its current speed, and the relevant ids.
        """
        if not starts:
            result = risk_shadowing(ego, others, config)
            return result, set(result.relevant)
        scene = [(a, starts[a.id]) if a.id in starts else a for a in others]
        multi = risk_shadowing_multipath(ego, scene, config)
        return multi.results[0], set(multi.relevant)
