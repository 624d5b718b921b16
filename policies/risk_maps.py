"""The Risk Maps agent, with ("risk shadowing") or without ("baseline") the upstream filter."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np

from policies.base import EnvPolicy
from rs_gym.config import ShadowingConfig
from rs_gym.planner import Plan, PlannerConfig, RiskMapsPlanner
from rs_gym.shadowing import ShadowingResult, risk_shadowing

__all__ = ["MAX_PLAN_CHECKS", "RiskMapsPolicy"]

MAX_PLAN_CHECKS = 3  # filter re-runs per decision at most (each may add agents, never removes)
SPEED_TOLERANCE = 0.05  # [m/s] a plan this little faster than the ego needs no check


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
    ``MAX_PLAN_CHECKS`` times. ``plan_check=False`` gives the paper's filter alone.

    The planner's desired speed ``v_max`` is the scenario's (``env.unwrapped.
    ego_desired_speed``, the ego's nominal speed unless the spec sets one): like a speed limit
    it belongs to the scenario, not to the planner's tuning, and both systems use it. Every
    other setting is ``planner_config``'s, shared by all scenarios. Pass
    ``use_scenario_speed=False`` to keep ``planner_config.v_max`` everywhere.

    Args:
        env: An rs-gym environment.
        shadowing: Apply the filter upstream of the planner.
        planner_config: Planner settings (default ``PlannerConfig()``), shared by both systems.
        shadowing_config: Filter settings (default ``ShadowingConfig()``).
        use_scenario_speed: Take ``v_max`` from the scenario (see above).
        plan_check: Re-run the filter at the plan's top speed (see above).

    Attributes:
        last_result: The filter's result of the last decision at the ego's current speed
            (None without shadowing).
        last_checks: The plan check's filter results of the last decision (ego at the plan's
            top speed), in order; empty when the plan did not speed up.
        last_filtered: Ids the planner did not see in the last decision.
        last_plan: The planner's last :class:`rs_gym.Plan`.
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
    ) -> None:
        super().__init__(env)
        self.shadowing = bool(shadowing)
        self.use_scenario_speed = bool(use_scenario_speed)
        self.plan_check = bool(plan_check)
        self.planner = RiskMapsPlanner(planner_config)
        self.shadowing_config = ShadowingConfig() if shadowing_config is None else shadowing_config
        self.last_result: ShadowingResult | None = None
        self.last_checks: tuple[ShadowingResult, ...] = ()
        self.last_filtered: tuple[str, ...] = ()
        self.last_plan: Plan | None = None

    @property
    def name(self) -> str:  # type: ignore[override]
        """``"risk-maps-shadowing"`` or ``"risk-maps"``."""
        return "risk-maps-shadowing" if self.shadowing else "risk-maps"

    def acceleration(self) -> float:
        """Filter (if enabled), plan, and return the planned acceleration [m/s^2]."""
        env = self.env.unwrapped
        if self.use_scenario_speed and self.planner.config.v_max != env.ego_desired_speed:
            config = dataclasses.replace(self.planner.config, v_max=env.ego_desired_speed)
            self.planner = RiskMapsPlanner(config)
        ego, others = env.agents()
        if not self.shadowing:
            self.last_filtered = ()
            self.last_plan = self.planner.plan(ego, others, acceleration=env.ego_acceleration)
            return self.last_plan.acceleration
        self.last_result = risk_shadowing(ego, others, self.shadowing_config)
        relevant = set(self.last_result.relevant)
        plan = self.planner.plan(
            ego, self.last_result.select(others), acceleration=env.ego_acceleration
        )
        checks: list[ShadowingResult] = []
        while self.plan_check and len(checks) < MAX_PLAN_CHECKS:
            top = float(np.max(plan.speeds))
            if top <= ego.speed + SPEED_TOLERANCE:
                break
            checks.append(
                risk_shadowing(dataclasses.replace(ego, speed=top), others, self.shadowing_config)
            )
            added = set(checks[-1].relevant) - relevant
            if not added:
                break
            relevant |= added
            seen = [a for a in others if a.id in relevant]
            plan = self.planner.plan(ego, seen, acceleration=env.ego_acceleration)
        self.last_checks = tuple(checks)
        self.last_filtered = tuple(a.id for a in others if a.id not in relevant)
        self.last_plan = plan
        return plan.acceleration
