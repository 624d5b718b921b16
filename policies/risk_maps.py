"""The Risk Maps agent, with ("risk shadowing") or without ("baseline") the upstream filter."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import shapely

from policies.base import EnvPolicy
from rs_gym.agent import Agent
from rs_gym.config import ShadowingConfig
from rs_gym.footprint import agent_footprints, path_bands
from rs_gym.multipath import risk_shadowing_multipath
from rs_gym.planner import Plan, PlannerConfig, RiskMapsPlanner
from rs_gym.shadowing import ShadowingResult, risk_shadowing

__all__ = [
    "MAX_PLAN_CHECKS",
    "PAPER",
    "QUEUE_GAP",
    "RETURN_DECELERATION",
    "SPEED_MARGIN",
    "START_SPEED",
    "START_SUFFIX",
    "STOPPED",
    "STOP_HORIZON_FACTOR",
    "RiskMapsPolicy",
]

MAX_PLAN_CHECKS = 3  # filter re-runs per decision at most (each may add agents, never removes)
SPEED_TOLERANCE = 0.05  # [m/s] a plan this little faster than the ego needs no check
START_SPEED = 3.0  # [m/s] pull-away hypothesis of a stopped agent (1.5 s of 2 m/s^2)
STOPPED = 0.5  # [m/s] an agent (or a plan's final speed) this slow counts as stopped
QUEUE_GAP = 10.0  # [m] a stopped agent with another one this close ahead is queued
SPEED_MARGIN = 3.0  # [m/s] how far the planner may exceed the scenario's speed, for a while
RETURN_DECELERATION = 1.0  # [m/s^2] how it comes back to the scenario's speed
STOP_HORIZON_FACTOR = 2  # the stop check looks this many horizons ahead
START_SUFFIX = "@start"  # id suffix of the pull-away hypothesis in the planner's input
PAPER = "paper"  # preset name of the paper's system (RiskMapsPolicy.paper)


class RiskMapsPolicy(EnvPolicy):
    """Plans the ego's acceleration with Risk Maps, optionally behind risk shadowing.

    Every decision reads ``env.unwrapped.agents()``, filters the other agents with
    :func:`rs_gym.risk_shadowing` when ``shadowing`` is on, plans with
    :class:`rs_gym.RiskMapsPlanner` on the remaining agents and returns the planned
    acceleration as an action. "Baseline" (``shadowing=False``) and "risk shadowing" differ
    only in the filter: same planner, same settings. The ego's current acceleration (for the
    planner's first jerk) is the env's measured one.

    **Plan check** (beyond the paper, on by default): the filter predicts the ego at its
    current speed, but the planner may choose to speed up. Near standstill that mismatch makes
    a limit cycle (the stopped ego's reachability area is its footprint, so crossing agents are
    filtered, the planner pulls away, they become relevant, it brakes, ...) that ended in
    collisions in the randomized ``truck_obstruction`` suite. So when the chosen plan reaches a
    higher top speed than the ego's current one, the filter runs again with the ego at that
    top speed; agents relevant there are added (the union of both is kept: never fewer
    agents than the paper's filter) and the planner plans again, up to
    ``MAX_PLAN_CHECKS`` times. When the chosen plan comes to a stop within the horizon (final
    speed under ``STOPPED``), a *stop check* follows: a stopped ego stays where it stopped,
    beyond the horizon too, so the filter runs once more with ``expiring_shadows``
    (:func:`rs_gym.reachability.expire_shadows`) over ``STOP_HORIZON_FACTOR`` horizons: an
    agent held back only by a blocker that leaves its way in that time is seen too.
    ``plan_check=False`` gives the paper's filter alone. (Measured on 100 randomized strict
    ``truck_obstruction`` episodes, where the ego stops for a slowly turning truck inside the
    way of the car queued behind it: collisions 24 % without the stop check, 10 % with it over
    one horizon, 0 % over two. Expiring shadows in every filter call instead made the truck
    relevant at once; the ego braked for it and waited in the car's way: 25 %.)

    **Pull-away hypothesis** (beyond the paper, on by default, both systems): the paper's
    constant-speed prediction keeps a stopped agent where it is, so a car queued behind a
    truck looks harmless until it has pulled away, and the ego crept into its way (79 % of
    the strict randomized ``truck_obstruction`` baseline episodes ended in that collision).
    A *queued* agent, one that stands (slower than ``STOPPED``) with another agent (not the
    ego) within ``d_thr`` of the next ``QUEUE_GAP`` metres of its way, waits for that agent and
    will pull away when it goes; it gets a second hypothesis: it drives at ``start_speed``
    (still constant speed, from where it stands). An agent standing with a free way ahead (a
    truck waiting at a stop line) or waiting for the ego keeps the paper's prediction: it may
    wait for a reason the ego cannot see, and a hypothesis for it would make the ego stop for
    every parked or yielding vehicle. The filter keeps an agent if
    either hypothesis reaches the ego (:func:`rs_gym.risk_shadowing_multipath`), and the
    planner sees both: the hypothesis as an extra agent with id ``<id>@start``
    (``START_SUFFIX``). ``start_speed=None`` turns it off.

    The planner's desired speed ``v_max`` is the scenario's (``env.unwrapped.
    ego_desired_speed``, the ego's nominal speed unless the spec sets one): like a speed limit
    it belongs to the scenario, not to the planner's tuning, and both systems use it. Every
    other setting is ``planner_config``'s, shared by all scenarios. Pass
    ``use_scenario_speed=False`` to keep ``planner_config.v_max`` everywhere. The default
    ``planner_config`` is ``PlannerConfig(speed_margin=SPEED_MARGIN,
    return_deceleration=RETURN_DECELERATION)``: the desired speed is a target, not a wall;
    the ego may exceed it by up to 3 m/s for a while and comes back to it at 1 m/s^2 (the
    paper's Fig. 5 baseline "accelerates from 0 to 3 seconds and then decelerates"; held to
    ``v_max`` our baseline could only brake there, and then waited for the car queued behind
    the truck). Measured over the 100-episode randomized suites: no collision either way; in
    strict ``truck_obstruction`` the goal rate rose from 0.18 to 0.75 (baseline) and from
    0.74 to 0.86 (risk shadowing).

    **The paper's system** is the preset :meth:`paper` (policies ``risk-maps-paper`` and
    ``risk-maps-shadowing-paper``): none of the additions above, see there.

    Args:
        env: An rs-gym environment.
        shadowing: Apply the filter upstream of the planner.
        planner_config: Planner settings, shared by both systems (default: see above).
        shadowing_config: Filter settings (default ``ShadowingConfig()``).
        use_scenario_speed: Take ``v_max`` from the scenario (see above).
        plan_check: Re-run the filter at the plan's top speed, and with expiring shadows
            when the plan stops (see above).
        start_speed: Speed of the pull-away hypothesis [m/s] (see above), or None.

    Attributes:
        last_result: The filter's result of the last decision at the ego's current speed,
            every agent at its current speed (None without shadowing).
        last_checks: The plan check's filter results of the last decision (ego at the plan's
            top speed, then the stop check), in order; empty when no check ran.
        last_filtered: Ids the planner did not see in the last decision.
        last_plan: The planner's last :class:`rs_gym.Plan`.
        preset: ``"paper"`` when built by :meth:`paper`, else None (the default system).
    """

    def __init__(
        self,
        env: gym.Env,
        shadowing: bool = True,
        planner_config: PlannerConfig | None = None,
        shadowing_config: ShadowingConfig | None = None,
        *,
        use_scenario_speed: bool = True,
        plan_check: bool = True,
        start_speed: float | None = START_SPEED,
    ) -> None:
        super().__init__(env)
        if start_speed is not None and not (
            isinstance(start_speed, (int, float))
            and math.isfinite(start_speed)
            and start_speed > 0.0
        ):
            raise ValueError(
                f"start_speed must be a positive finite speed [m/s] or None (no pull-away"
                f" hypothesis), got {start_speed!r}"
            )
        self.start_speed = start_speed
        self.shadowing = bool(shadowing)
        self.use_scenario_speed = bool(use_scenario_speed)
        self.plan_check = bool(plan_check)
        self.planner = RiskMapsPlanner(
            PlannerConfig(speed_margin=SPEED_MARGIN, return_deceleration=RETURN_DECELERATION)
            if planner_config is None
            else planner_config
        )
        self.shadowing_config = ShadowingConfig() if shadowing_config is None else shadowing_config
        self.last_result: ShadowingResult | None = None
        self.last_checks: tuple[ShadowingResult, ...] = ()
        self.last_filtered: tuple[str, ...] = ()
        self.last_plan: Plan | None = None
        self.preset: str | None = None

    @classmethod
    def paper(cls, env: gym.Env, shadowing: bool = True) -> RiskMapsPolicy:
        """Return the paper's system: the preset ``"paper"`` (DESIGN, section 2, "Presets").

        - the filter: ``ShadowingConfig(rear_end="both")``, the paper's literal rule (every
          collision point is recorded for both agents of the pair), every agent predicted at
          constant velocity (no pull-away hypothesis: ``start_speed=None``);
        - one filter call per decision: no plan check, no stop check (``plan_check=False``);
        - the planner: ``PlannerConfig()`` (no speed margin, no return deceleration: speeds
          are clipped to ``[0, v_max]``), except ``v_max``, which is the scenario's desired
          speed as in the default system (``use_scenario_speed=True``): like a speed limit it
          belongs to the scenario, not to the planner's tuning, and it keeps the paper preset
          and the default system comparable on the same scenario.

        As in the default system, "baseline" and "risk shadowing" differ only in the filter.

        Args:
            env: An rs-gym environment.
            shadowing: Apply the filter upstream of the planner (``risk-maps-shadowing-paper``),
                or not (``risk-maps-paper``).

        Returns:
            The policy; its :attr:`preset` is ``"paper"`` and its :attr:`name` ends in
            ``-paper``.
        """
        policy = cls(
            env,
            shadowing,
            PlannerConfig(),
            ShadowingConfig(rear_end="both"),
            use_scenario_speed=True,
            plan_check=False,
            start_speed=None,
        )
        policy.preset = PAPER
        return policy

    @property
    def name(self) -> str:  # type: ignore[override]
        """The policy name: ``"risk-maps[-shadowing]"``, with ``-paper`` for the paper preset."""
        base = "risk-maps-shadowing" if self.shadowing else "risk-maps"
        return base if self.preset is None else f"{base}-{self.preset}"

    def acceleration(self) -> float:
        """Filter (if enabled), plan, and return the planned acceleration [m/s^2]."""
        env = self.env.unwrapped
        if self.use_scenario_speed and self.planner.config.v_max != env.ego_desired_speed:
            config = dataclasses.replace(self.planner.config, v_max=env.ego_desired_speed)
            self.planner = RiskMapsPlanner(config)
        ego, others = env.agents()
        starts = self._pull_away(others)
        if not self.shadowing:
            self.last_filtered = ()
            self.last_plan = self.planner.plan(
                ego, self._planned(others, starts), acceleration=env.ego_acceleration
            )
            return self.last_plan.acceleration
        self.last_result, relevant = self._filter(ego, others, starts)

        def replan() -> Plan:
            seen = [a for a in others if a.id in relevant]
            return self.planner.plan(
                ego, self._planned(seen, starts), acceleration=env.ego_acceleration
            )

        plan = replan()
        checks: list[ShadowingResult] = []
        while self.plan_check and len(checks) < MAX_PLAN_CHECKS:
            top = float(np.max(plan.speeds))
            if top <= ego.speed + SPEED_TOLERANCE:
                break
            result, check = self._filter(dataclasses.replace(ego, speed=top), others, starts)
            checks.append(result)
            if check <= relevant:
                break
            relevant |= check
            plan = replan()
        stop = self.plan_check and not self.shadowing_config.expiring_shadows
        if stop and plan.speeds[-1] < STOPPED:  # the stop check
            lasting = dataclasses.replace(
                self.shadowing_config,
                expiring_shadows=True,
                horizon=STOP_HORIZON_FACTOR * self.shadowing_config.horizon,
            )
            result, check = self._filter(ego, others, starts, lasting)
            checks.append(result)
            if not check <= relevant:
                relevant |= check
                plan = replan()
        self.last_checks = tuple(checks)
        self.last_filtered = tuple(a.id for a in others if a.id not in relevant)
        self.last_plan = plan
        return plan.acceleration

    def _pull_away(self, others: tuple[Agent, ...]) -> dict[str, Agent]:
        """Return the pull-away hypothesis of every queued agent, by id.

        Queued: stopped (slower than ``STOPPED``) with another agent, the ego not counted,
        within ``d_thr`` of its way ahead: the ``QUEUE_GAP`` metres of its path in front of its
        front bumper, as wide as the agent.
        """
        if self.start_speed is None:
            return {}
        stopped = [a for a in others if a.speed < STOPPED]
        if not stopped or len(others) < 2:
            return {}
        bodies = agent_footprints(others)
        fronts = np.array([a.s + 0.5 * a.length for a in stopped])
        ways = path_bands(stopped, fronts, fronts + QUEUE_GAP, [0.5 * a.width for a in stopped])
        starts = {}
        for agent, way in zip(stopped, ways, strict=True):
            ahead = [body for other, body in zip(others, bodies, strict=True) if other is not agent]
            if np.any(shapely.distance(way, ahead) < self.shadowing_config.d_thr):
                starts[agent.id] = dataclasses.replace(agent, speed=self.start_speed)
        return starts

    @staticmethod
    def _planned(seen: list[Agent] | tuple[Agent, ...], starts: dict[str, Agent]) -> list[Agent]:
        """The planner's input: the seen agents plus their pull-away hypotheses."""
        hypotheses = (starts[a.id] for a in seen if a.id in starts)
        return [*seen, *(dataclasses.replace(h, id=h.id + START_SUFFIX) for h in hypotheses)]

    def _filter(
        self,
        ego: Agent,
        others: tuple[Agent, ...],
        starts: dict[str, Agent],
        config: ShadowingConfig | None = None,
    ) -> tuple[ShadowingResult, set[str]]:
        """Filter at the given ego; an agent is kept if either of its speed hypotheses is.

        Returns the paper's result (every agent at its current speed) and the relevant ids.
        """
        config = self.shadowing_config if config is None else config
        if not starts:
            result = risk_shadowing(ego, others, config)
            return result, set(result.relevant)
        scene = [(a, starts[a.id]) if a.id in starts else a for a in others]
        multi = risk_shadowing_multipath(ego, scene, config)
        return multi.results[0], set(multi.relevant)
