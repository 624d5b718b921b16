"""The Risk Maps agent, with ("risk shadowing") or without ("baseline") the upstream filter."""

from __future__ import annotations

import dataclasses

import gymnasium as gym

from policies.base import EnvPolicy
from rs_gym.config import ShadowingConfig
from rs_gym.planner import Plan, PlannerConfig, RiskMapsPlanner
from rs_gym.shadowing import ShadowingResult, risk_shadowing

__all__ = ["RiskMapsPolicy"]


class RiskMapsPolicy(EnvPolicy):
    """Plans the ego's acceleration with Risk Maps, optionally behind risk shadowing.

    Every decision reads ``env.unwrapped.agents()``, filters the other agents with
    :func:`rs_gym.risk_shadowing` when ``shadowing`` is on, plans with
    :class:`rs_gym.RiskMapsPlanner` on the remaining agents and returns the planned
    acceleration as an action. "Baseline" (``shadowing=False``) and "risk shadowing" differ
    only in the filter: same planner, same settings. The ego's current acceleration (for the
    planner's first jerk) is the env's measured one.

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

    Attributes:
        last_result: The filter's result of the last decision (None without shadowing).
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
    ) -> None:
        super().__init__(env)
        self.shadowing = bool(shadowing)
        self.use_scenario_speed = bool(use_scenario_speed)
        self.planner = RiskMapsPlanner(planner_config)
        self.shadowing_config = ShadowingConfig() if shadowing_config is None else shadowing_config
        self.last_result: ShadowingResult | None = None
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
        if self.shadowing:
            self.last_result = risk_shadowing(ego, others, self.shadowing_config)
            others = self.last_result.select(others)
        self.last_plan = self.planner.plan(ego, others, acceleration=env.ego_acceleration)
        return self.last_plan.acceleration
