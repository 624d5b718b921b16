"""The decision: risk shadowing upstream of the Risk Maps planner, as one env-free component.

:class:`ShadowedPlanner` takes the ego and the other agents (plain ``rs_gym.Agent`` objects)
and returns a :class:`Decision`: the plan, the filter's results and the reasons. Every setting
is a field of :class:`PipelineConfig`; two presets name the systems that are compared:

- :meth:`PipelineConfig.paper`: the paper's system (DESIGN section 2, Presets): the filter
  with constant-velocity prediction and the rear-end rule that gives the paper's stated
  result (``rear_end="follower"``; the literal rule ``"both"`` is
  ``PipelineConfig.paper(rear_end="both")``, see :meth:`PipelineConfig.paper` and
  ``docs/paper.md``), one filter call per decision, the planner with ``PlannerConfig()``;
- :meth:`PipelineConfig.default`: the default system, which goes beyond the paper in
  documented ways, each a field here: the follower-only rear-end rule
  (``ShadowingConfig.rear_end``), a planner that treats the scenario's speed as a target
  rather than a wall and predicts an agent seen braking to a stand to stop (``PlannerConfig.
  speed_margin``, ``return_deceleration``, ``braking_stops``), a behaviour model in which
  queued agents may pull away and every agent may keep its observed acceleration
  (``behaviour``, :mod:`rs_gym.behaviour`), a filter that also lets moving agents speed up
  and standing ones pull away (``filter_speed_up``, ``filter_pull_away``), and the plan and
  stop checks (``plan_check``, ``stop_check``).

Either preset with ``shadowing=False`` is its baseline: the same planner with the same
settings, fed every agent (``PipelineConfig.filter`` is None).

**Behaviour model** (``behaviour``, both systems): the constant-speed prediction keeps a
stopped agent where it is, so a car queued behind a truck looks harmless until it has pulled
away (with the paper's system the ego crept into such a car's way: 9 % collisions of the
strict randomized ``truck_obstruction`` baseline). By default a *queued* agent, one that stands
with another agent (not the ego) just ahead of it (:func:`rs_gym.behaviour.queued_agents`),
may also pull away at 2 m/s^2 up to 3 m/s, and an agent that accelerates or brakes now
(``Agent.acceleration``, at least 0.2 m/s^2) may keep doing so, up to 12 m/s or down to a
stop. The filter keeps an agent if any hypothesis reaches
the ego, a blocker's shadow counts only if it holds under every hypothesis of the blocker, and
the planner takes each agent's closest hypothesis at each time: polynomial in the number of
agents (this replaced a per-agent speed hypothesis evaluated over every joint combination,
which raised at 10 queued cars; the two gave identical episodes on 1,600 randomized ones).

**Decisive in crowds** (``PlannerConfig.braking_stops``, issue 30; it replaced
``PlannerConfig.followers_yield`` in the default system). Crowded scenes with traffic that
yields to the ego froze the default system (goal 0.00 / 0.01 in ``crowded_20``, 0.00 / 0.02
in ``crowded_40``): the crossing cars brake toward their stop before the ego's lane because
they wait for the ego, the planner predicted them at constant speed (its worst hypothesis)
driving on across it, so it waited for them; and with ``followers_yield`` no push from the
follower was left to break the tie (the paper's planner crosses because its follower's
constant-speed risk pushes it). So the yield is now read from what a car does rather than
assumed from a rule: a car whose observed deceleration brings it to a stand within the
horizon is predicted by that braking alone (:func:`rs_gym.planner.stopping_rows`). Of the
issue's two options this is the interaction-aware hypothesis, from deceleration: the
crossing cars here already show their yield (they brake), while a creep at the stop line
would need its own constants (how far, how slow) and would still meet constant-speed
predictions of the cars that wait for it; and from deceleration, not from right of way,
because the env-free scene (``rs_gym.Agent``) holds no rules of priority, and a rule
assumed is a yield that may not come: ``followers_yield`` assumed every follower brakes,
and in strict crowded traffic (followers that do not react to the ego) the follower ran into
the default ego (docs/results.md). A follower is now like every other agent: braking for
the ego, it adds no risk; not braking, it pushes the ego as in the paper. Its limits: the
yield a braking car shows may be for someone else (strict ``crowded_20`` seed 1001: a car
brakes for the car ahead of the ego, the ego follows across, the car goes again; telling
"for whom" from the scene, by the first collision point of the braking car, did not help:
there the ego's point was first); and a follower closing without braking pushes a boxed-in
ego into the car ahead, as it did the paper's planner (strict xfails in
``tests/test_crowded.py`` and ``tests/test_planner.py``).

**Plan check** (``plan_check``): the filter predicts the ego at its current speed, but the
planner may choose to speed up. Near standstill that mismatch made a limit cycle (the stopped
ego's reachability area is its footprint, so crossing agents are filtered, the planner pulls
away, they become relevant, it brakes, ...). So when the chosen plan reaches a higher top
speed than the ego's (by more than ``speed_tolerance``), the filter runs again with the ego
at that top speed; agents relevant there are added (never fewer agents than the paper's
filter) and the planner plans again, at most ``max_plan_checks`` times.

**Kept acceleration** (``BehaviourModel.keep_acceleration``): a car that has just started to
pull away from its hold line (1 m/s, 2 m/s^2) is "slow" at constant speed, so it was out of
reach and the planner let the ego turn in front of it; the dense-traffic collisions of both
systems were of this kind (``rs_gym/intersection-dense-v0``, left turns). Keeping the observed
acceleration as a hypothesis needs no threshold on speed and no rule about who waits for whom:
the agent shows what it does.

**Stop check** (``stop_check``): when the chosen plan stops (final speed below
``stop_speed``), a stopped ego stays where it stopped beyond the horizon too, so the filter
runs once more with ``expiring_shadows`` (:func:`rs_gym.reachability.expire_shadows`, constant
speed) over ``stop_horizon_factor`` horizons: an agent held back only by a blocker that leaves
its way in that time is seen too. The kept acceleration does not replace it. Measured on 100
strict randomized ``turning`` episodes (seeds 1000-1099, default system with its filter):
without either, 1 collision (seed 1004: the oncoming car slows to 0.4 m/s behind the turning
truck, is out of reach while the ego creeps, then pulls away into it); with the kept
acceleration and no stop check, none, and the same goal rate (0.91). But the stop check
covers what no acceleration shows: a car at a steady 10 m/s held up by a truck that crosses
its way and leaves it while the ego stands in the car's way
(``test_stop_check_sees_an_agent_whose_blocker_leaves_before_the_horizon``), so it stays on.
Letting every slow agent with another just ahead pull away (``BehaviourModel(stopped=2.0)``
with ``queued_only``) instead gave 9 collisions in ``turning``: the planner's worst case over
the hypotheses then made it dart ahead of cars it used to wait for.

**Filter speed-up** (``filter_speed_up``, ``filter_speed_gain``, ``filter_speed_up_blocks``,
beyond the paper, on in the default system): the filter alone gives every moving agent one
more hypothesis, speeding up at 1 m/s^2 by up to 2 m/s, that counts for the agent's own reach
only (``BehaviourModel.speed_up_blocks=False``); the planner keeps the shared model. It can
only keep more agents. An agent held up to a crawl behind a slow truck is "out of reach" at
its current speed, but it speeds up as soon as the truck lets it; that was every false filter
of the strict ``turning`` suite (the car slowing behind the turning truck while the ego
stands in its way). Measured on 100 strict randomized ``turning`` episodes (seeds
1000-1099, default shadowing system): false filters 91 entries in 9 episodes -> 1 entry
(seed 1027: the car, shadowed by the truck at 6.2 s, comes within 0.88 m at 14.2 s, the
horizon's last step), shadowed fraction 0.25 both, goal rate 0.91 both, no collision. The
blocker's own speed-up is left out of its shadow on purpose: counted there too
(``filter_speed_up_blocks=True``), false filters went to 0 but the slow truck no longer
"surely" holds the car in the paper's own constellations (the car turns relevant in
``crossing``, ``following`` and ``turning``: the paper's point undone) and the shadowed
fraction fell to 0.20. The filter takes longer (79 dense scenes: median 0.86 -> 2.12 ms with
the symmetric variant, a small part of a decision).

**Filter pull-away** (``filter_pull_away``, beyond the paper, on in the default system): the
filter alone also lets every standing agent that the shared model keeps standing (one with a
free way ahead, e.g. a car waiting at its hold line for a gap) pull away at 2 m/s^2 up to
``behaviour.pull_away_speed`` (3 m/s), for its own reach only
(``BehaviourModel.free_pull_away``): as a blocker it is still judged standing, so a truck at a
stop line keeps shadowing the car queued behind it. The planner keeps the shared model, in
which such a car stays where it is, so the ego is not made to wait for every car that might
start (letting every standing agent pull away at 2 m/s^2 up to 8 m/s in the planner too made
both systems time out in the three dense left turns tried, an earlier round). The case that
asked for it: dense right 1063, where the ego came to stand beside a car waiting at its hold
line; standing, it was out of reach, then it pulled away and passed within 0.88 m (9
false-filter entries). Measured on the default shadowing system: dense suite (201 episodes,
seed 1000) false filters 9 entries in 1 episode -> 0, the same collisions (0), goals (199)
and comfort, 0.08-0.27 more agents kept per decision; the strict and yielding suites (100
randomized episodes per scenario) identical outcomes, comfort and false filters; the crowded
suites (100 each) the same collisions (0), goals and false filters (0), 0.2-0.5 more agents
kept per decision.

Examples:
    >>> from rs_gym.examples import truck_example
    >>> ego, others = truck_example()
    >>> decision = ShadowedPlanner(PipelineConfig.paper()).decide(ego, others)
    >>> decision.filtered, decision.reasons
    (('car',), {'car': 'shadowed'})
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rs_gym._validation import check_non_negative, check_positive
from rs_gym.agent import Agent
from rs_gym.behaviour import BehaviourModel, queued_agents
from rs_gym.config import REAR_END_RULES, ShadowingConfig
from rs_gym.planner import Plan, PlannerConfig, RiskMapsPlanner
from rs_gym.shadowing import ShadowingResult, _check_single_path, risk_shadowing

__all__ = ["Decision", "PipelineConfig", "ShadowedPlanner"]


def _default_planner() -> PlannerConfig:
    return PlannerConfig(speed_margin=3.0, return_deceleration=1.0, braking_stops=True)


def _default_behaviour() -> BehaviourModel:
    return BehaviourModel(
        pull_away=2.0,
        pull_away_speed=3.0,
        queued_only=True,
        keep_acceleration=True,
        keep_speed=12.0,
    )


@dataclass(frozen=True)
class PipelineConfig:
    """Every setting of the decision (filter, planner and the checks between them).

    Attributes:
        planner: The planner's settings, the same for the baseline and risk shadowing. Its
            ``v_max`` may be overridden per decision (:meth:`ShadowedPlanner.decide`).
            Default: ``PlannerConfig(speed_margin=3.0, return_deceleration=1.0,
            braking_stops=True)``: the desired speed is a target the ego may exceed by 3 m/s
            and return to at 1 m/s^2, and an agent seen braking to a stand within the horizon
            is predicted to stop (module docstring, "Decisive in crowds").
        filter: The filter's settings, or None for the baseline (every agent planned with).
            Its own ``behaviour`` is replaced by this config's ``filter_behaviour``.
        behaviour: The other agents' behaviour model (:mod:`rs_gym.behaviour`), the same for
            the filter and the planner; None: constant speed (the paper). Default:
            ``BehaviourModel(pull_away=2.0, pull_away_speed=3.0, queued_only=True,
            keep_acceleration=True, keep_speed=12.0)``: a queued agent may pull away at 2 m/s^2
            up to 3 m/s, and an accelerating or braking agent may keep its acceleration (up to
            12 m/s, or to a stop).
        filter_speed_up: Beyond the paper: the filter alone also lets every moving agent
            speed up at this acceleration [m/s^2] (``BehaviourModel.speed_up``, on top of
            ``behaviour``; the planner keeps ``behaviour``); 0: the filter uses ``behaviour``
            as it is (the paper's preset). The filter must not drop an agent that may still
            reach the ego, the planner must not wait for every agent that might: a
            hypothesis the filter adds can only keep more agents, so the shadowing system
            stays between the behaviour model's filter and the baseline. Default 1 m/s^2
            (module docstring, "Filter speed-up").
        filter_speed_gain: ... by at most this much [m/s] (``BehaviourModel.speed_gain``).
            Default 2 m/s.
        filter_speed_up_blocks: Whether an agent's filter speed-up also counts against its
            shadow over others (``BehaviourModel.speed_up_blocks``): True, a slow truck that
            may speed up no longer surely holds up the car behind it; False (default), the
            speed-up counts for the agent's own reach only.
        filter_pull_away: Beyond the paper: the filter alone also lets every standing agent
            that the behaviour model keeps standing (with ``queued_only``: one with a free way
            ahead, e.g. a car waiting at its hold line) pull away at this acceleration
            [m/s^2] up to ``behaviour.pull_away_speed``, for its own reach only
            (``BehaviourModel.free_pull_away``); 0: it stands (the paper's preset). Like the
            filter speed-up it can only keep more agents. Default 2 m/s^2 (module docstring,
            "Filter pull-away").
        plan_check: Re-run the filter at the plan's top speed (module docstring).
        max_plan_checks: At most this many plan-check filter runs per decision.
        speed_tolerance: A plan at most this much faster than the ego needs no check [m/s].
        stop_check: Re-run the filter with expiring shadows when the plan stops.
        stop_speed: A plan whose final speed is below this stops [m/s].
        stop_horizon_factor: The stop check looks this many filter horizons ahead.

    Raises:
        ValueError: If a field has the wrong type or range (naming the field).
    """

    planner: PlannerConfig = field(default_factory=_default_planner)
    filter: ShadowingConfig | None = field(default_factory=ShadowingConfig)
    behaviour: BehaviourModel | None = field(default_factory=_default_behaviour)
    filter_speed_up: float = 1.0
    filter_speed_gain: float = 2.0
    filter_speed_up_blocks: bool = False
    filter_pull_away: float = 2.0
    plan_check: bool = True
    max_plan_checks: int = 3
    speed_tolerance: float = 0.05
    stop_check: bool = True
    stop_speed: float = 0.5
    stop_horizon_factor: int = 2

    def __post_init__(self) -> None:
        for name, kind, none in (
            ("planner", PlannerConfig, False),
            ("filter", ShadowingConfig, True),
            ("behaviour", BehaviourModel, True),
        ):
            value = getattr(self, name)
            if not isinstance(value, kind) and not (none and value is None):
                allowed = f"a {kind.__name__}" + (" or None" if none else "")
                raise ValueError(
                    f"PipelineConfig.{name} must be {allowed}, got {type(value).__name__}"
                )
        for name in ("plan_check", "stop_check", "filter_speed_up_blocks"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(
                    f"PipelineConfig.{name} must be True or False, got {getattr(self, name)!r}"
                )
        for name in ("max_plan_checks", "stop_horizon_factor"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"PipelineConfig.{name} must be an integer >= 1, got {value!r}")
        for name in ("speed_tolerance", "stop_speed"):
            value = check_positive(f"PipelineConfig.{name}", getattr(self, name))
            object.__setattr__(self, name, value)
        for name in ("filter_speed_up", "filter_speed_gain", "filter_pull_away"):
            value = check_non_negative(f"PipelineConfig.{name}", getattr(self, name))
            object.__setattr__(self, name, value)
        if self.filter_speed_up > 0.0 and self.filter_speed_gain == 0.0:
            raise ValueError(
                "PipelineConfig.filter_speed_gain must be > 0 when filter_speed_up is set"
                f" ({self.filter_speed_up}); or set filter_speed_up=0 to switch it off"
            )
        if self.filter is not None:  # the pipeline filters with rs_gym.risk_shadowing
            behaviour = self.filter.behaviour
            behaviour = self.filter_behaviour if behaviour is None else behaviour
            _check_single_path(
                dataclasses.replace(self.filter, behaviour=behaviour),
                "PipelineConfig.filter.expiring_shadows with a filter behaviour model"
                " (filter.behaviour, behaviour, filter_speed_up, filter_pull_away; set those"
                " to None / 0)",
            )

    @property
    def filter_behaviour(self) -> BehaviourModel | None:
        """The filter's model: ``behaviour`` plus ``filter_speed_up`` and ``filter_pull_away``."""
        if self.filter_speed_up == 0.0 and self.filter_pull_away == 0.0:
            return self.behaviour
        base = BehaviourModel() if self.behaviour is None else self.behaviour
        if self.filter_speed_up > 0.0:
            base = dataclasses.replace(
                base,
                speed_up=max(base.speed_up, self.filter_speed_up),
                speed_gain=max(base.speed_gain, self.filter_speed_gain),
                speed_up_blocks=self.filter_speed_up_blocks,
            )
        if self.filter_pull_away > 0.0:
            base = dataclasses.replace(
                base, free_pull_away=max(base.free_pull_away, self.filter_pull_away)
            )
        return base

    @classmethod
    def paper(cls, shadowing: bool = True, *, rear_end: str = "follower") -> PipelineConfig:
        """Return the paper's system (with or without its filter).

        The filter with constant-velocity prediction, one filter call per decision (no
        checks), the planner with ``PlannerConfig()``.

        **The rear-end rule** (issue 31). The paper's equations record every collision point
        for both agents of a pair, so the leader of a rear end gets one too (``rear_end=
        "both"``, the literal rule). Its text says why an area ends at the first collision
        point, "an agent will not be able to drive further than this first collision point",
        and what the introduction example gives, "the truck is thus considered". Both hold
        for the follower of a rear end only: a truck does not stop because a car would run
        into its back. In all four of our intersection scenes the fast car approaches behind
        the truck in its lane, and the literal rule cuts the truck's area at the point where
        the car would hit it (3.0 s ahead in ``truck_obstruction``: 98-101.3 m instead of
        98-106.8 m), so the truck is ``"shadowed"`` by the car and the shadowing planner sees
        nobody: the opposite of the paper's Fig. 4. The scenes' geometry could change
        instead, but measured at the first decision over 1,500 random variants of each scene
        (ego start -20/+10 m, speed +-3 m/s; car start -40/+20 m, speed +-4 m/s; truck start
        +-15 m, speed 0-5 m/s) the literal rule gave the paper's constellation (car shadowed
        by the truck, truck relevant) in 144-339 variants per scene, and in those the
        shadowing planner kept its speed (|a| <= 0.1) while the baseline reacted (|a| >= 1)
        in 0 of ``truck_obstruction``, ``crossing`` and ``turning`` and 4 of ``following``:
        where the literal rule keeps the truck, the truck is so close to the ego's way that
        the ego must react to it. So the preset takes the rule that the paper's text and its
        stated results describe, and the literal rule stays one argument away.

        Args:
            shadowing: With the filter (True) or the baseline, every agent planned with.
            rear_end: The filter's ``ShadowingConfig.rear_end``: ``"follower"`` (default, the
                paper's text and results) or ``"both"`` (the paper's literal equations).

        Returns:
            The pipeline settings.

        Raises:
            ValueError: If ``rear_end`` is not one of :data:`rs_gym.config.REAR_END_RULES`.
        """
        if rear_end not in REAR_END_RULES:  # also for the baseline, which has no filter
            raise ValueError(
                f"PipelineConfig.paper: rear_end must be one of"
                f" {', '.join(map(repr, REAR_END_RULES))}, got {rear_end!r}"
            )
        return cls(
            planner=PlannerConfig(),
            filter=ShadowingConfig(rear_end=rear_end) if shadowing else None,
            behaviour=None,
            filter_speed_up=0.0,
            filter_pull_away=0.0,
            plan_check=False,
            stop_check=False,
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
        result: The filter's result at the ego's current speed (None for the baseline).
        checks: The plan and stop checks' filter results, in order (empty when none ran).
        filtered: Ids of the other agents the planner did not see, in input order.
        reasons: Why each of ``filtered`` was filtered: ``"shadowed"`` or ``"out_of_reach"``
            (from ``result.reason``).
        queued: Ids of the agents the behaviour model took as queued (they may pull away).
    """

    plan: Plan
    result: ShadowingResult | None
    checks: tuple[ShadowingResult, ...]
    filtered: tuple[str, ...]
    reasons: dict[str, str]
    queued: frozenset[str] = frozenset()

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
        self._filter = None
        if config.filter is not None:
            self._filter = dataclasses.replace(config.filter, behaviour=config.filter_behaviour)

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
        queued: frozenset[str] = frozenset()
        if behaviour is not None and behaviour.queued_only:  # judged on the whole scene
            d_thr = (config.filter or ShadowingConfig()).d_thr
            queued = frozenset(
                queued_agents(
                    others, stopped=behaviour.stopped, queue_gap=behaviour.queue_gap, d_thr=d_thr
                )
            )

        def plan_with(seen: Sequence[Agent]) -> Plan:
            return planner.plan(
                ego, seen, acceleration=acceleration, behaviour=behaviour, queued=queued
            )

        if self._filter is None:
            return Decision(plan_with(others), None, (), (), {}, queued)
        result = risk_shadowing(ego, others, self._filter)
        relevant = set(result.relevant)

        def replan() -> Plan:
            return plan_with([a for a in others if a.id in relevant])

        plan = replan()
        checks: list[ShadowingResult] = []
        while config.plan_check and len(checks) < config.max_plan_checks:
            top = float(np.max(plan.speeds))
            if top <= ego.speed + config.speed_tolerance:
                break
            check = risk_shadowing(dataclasses.replace(ego, speed=top), others, self._filter)
            checks.append(check)
            if set(check.relevant) <= relevant:
                break
            relevant |= set(check.relevant)
            plan = replan()
        stop = config.stop_check and not self._filter.expiring_shadows
        if stop and plan.speeds[-1] < config.stop_speed:
            lasting = dataclasses.replace(
                self._filter,
                behaviour=None,
                expiring_shadows=True,
                horizon=config.stop_horizon_factor * self._filter.horizon,
            )
            check = risk_shadowing(ego, others, lasting)
            checks.append(check)
            if not set(check.relevant) <= relevant:
                relevant |= set(check.relevant)
                plan = replan()
        filtered = tuple(a.id for a in others if a.id not in relevant)
        reasons = {key: result.reason[key] for key in filtered}
        return Decision(plan, result, tuple(checks), filtered, reasons, queued)
