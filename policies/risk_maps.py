"""The Risk Maps agent, with ("risk shadowing") or without ("baseline") the upstream filter."""

from __future__ import annotations

import dataclasses
from typing import cast

import gymnasium as gym

from policies.base import EnvPolicy, SceneEnv
from rs_gym.pipeline import Decision, PipelineConfig, ShadowedPlanner
from rs_gym.planner import Plan
from rs_gym.shadowing import ShadowingResult

__all__ = ["PAPER", "PRESETS", "RiskMapsPolicy"]

PAPER = "paper"  # preset name of the paper's system (RiskMapsPolicy.paper)
PRESETS = {"default": PipelineConfig.default, PAPER: PipelineConfig.paper}


class RiskMapsPolicy(EnvPolicy):
    """Drives an rs-gym env with :class:`rs_gym.pipeline.ShadowedPlanner`: env -> agents -> action.

    Every decision reads ``env.unwrapped.agents()``, asks the pipeline for a
    :class:`rs_gym.pipeline.Decision` (filter, planner and checks; every setting a field of
    :class:`rs_gym.pipeline.PipelineConfig`) and returns the planned acceleration as an action
    (SB3-style ``predict``). "Baseline" (``shadowing=False``) and "risk shadowing" differ only
    in the filter: same planner, same settings. The ego's current acceleration (for the
    planner's first jerk) is the env's measured one.

    The planner's desired speed ``v_max`` is the scenario's (``env.unwrapped.
    ego_desired_speed``, the ego's nominal speed unless the spec sets one): like a speed limit
    it belongs to the scenario, not to the planner's tuning, and every system uses it. Pass
    ``use_scenario_speed=False`` to keep ``config.planner.v_max`` everywhere.

    Two presets (DESIGN section 2): the default system (``PipelineConfig.default``, policies
    ``risk-maps`` and ``risk-maps-shadowing``) and the paper's system (:meth:`paper`,
    ``PipelineConfig.paper``, policies ``risk-maps-paper`` and ``risk-maps-shadowing-paper``).

    Args:
        env: An rs-gym environment.
        shadowing: Apply the filter upstream of the planner.
        config: The pipeline's settings (default ``PipelineConfig.default()``); with
            ``shadowing=False`` its ``filter`` is dropped.
        use_scenario_speed: Take ``v_max`` from the scenario (see above).

    Raises:
        ValueError: If the env is not an rs-gym env, ``config`` is not a ``PipelineConfig``,
            or ``shadowing`` is on while ``config.filter`` is None.

    Attributes:
        pipeline: The :class:`rs_gym.pipeline.ShadowedPlanner`.
        last_decision: The last :class:`rs_gym.pipeline.Decision` (None before the first).
        preset: ``"paper"`` when built by :meth:`paper`, else None.
    """

    def __init__(
        self,
        env: gym.Env,
        shadowing: bool = True,
        config: PipelineConfig | None = None,
        *,
        use_scenario_speed: bool = True,
    ) -> None:
        super().__init__(env)
        config = PipelineConfig.default() if config is None else config
        if not isinstance(config, PipelineConfig):
            raise ValueError(f"config must be a PipelineConfig, got {type(config).__name__}")
        self.shadowing = bool(shadowing)
        if not self.shadowing:
            config = dataclasses.replace(config, filter=None)
        elif config.filter is None:
            raise ValueError(
                "shadowing=True needs config.filter (a ShadowingConfig); config.filter is None"
                " is the baseline: pass shadowing=False"
            )
        self.use_scenario_speed = bool(use_scenario_speed)
        self.pipeline = ShadowedPlanner(config)
        self.last_decision: Decision | None = None
        self.preset: str | None = None

    @classmethod
    def paper(cls, env: gym.Env, shadowing: bool = True) -> RiskMapsPolicy:
        """Return the paper's system: the preset ``"paper"`` (``PipelineConfig.paper``).

        The filter with the rear-end rule of the paper's text (``rear_end="follower"``; the
        literal rule is ``PipelineConfig.paper(rear_end="both")``) and constant-velocity
        prediction, one filter call per decision, the planner with ``PlannerConfig()``;
        ``v_max`` is the scenario's desired speed as in the default system (it belongs to the
        scenario, and it keeps the two systems comparable on the same scenario).

        Args:
            env: An rs-gym environment.
            shadowing: With the filter (``risk-maps-shadowing-paper``) or without
                (``risk-maps-paper``).

        Returns:
            The policy; its :attr:`preset` is ``"paper"`` and its :attr:`name` ends in
            ``-paper``.
        """
        policy = cls(env, shadowing, PipelineConfig.paper(shadowing))
        policy.preset = PAPER
        return policy

    @property
    def config(self) -> PipelineConfig:
        """The pipeline's settings."""
        return self.pipeline.config

    @property
    def name(self) -> str:  # type: ignore[override]  # a property where the base has a str
        """The policy name: ``"risk-maps[-shadowing]"``, with ``-paper`` for the paper preset."""
        base = "risk-maps-shadowing" if self.shadowing else "risk-maps"
        return base if self.preset is None else f"{base}-{self.preset}"

    @property
    def last_result(self) -> ShadowingResult | None:
        """The filter's result of the last decision (ego and others at their current speeds)."""
        return None if self.last_decision is None else self.last_decision.result

    @property
    def last_checks(self) -> tuple[ShadowingResult, ...]:
        """The plan and stop checks' filter results of the last decision, in order."""
        return () if self.last_decision is None else self.last_decision.checks

    @property
    def last_filtered(self) -> tuple[str, ...]:
        """Ids the planner did not see in the last decision."""
        return () if self.last_decision is None else self.last_decision.filtered

    @property
    def last_plan(self) -> Plan | None:
        """The planner's last :class:`rs_gym.Plan`."""
        return None if self.last_decision is None else self.last_decision.plan

    def acceleration(self) -> float:
        """Decide (filter if enabled, plan, check) and return the acceleration [m/s^2]."""
        env = cast(SceneEnv, self.env.unwrapped)  # checked in EnvPolicy.__init__
        ego, others = env.agents()
        self.last_decision = self.pipeline.decide(
            ego,
            others,
            acceleration=env.ego_acceleration,
            v_max=env.ego_desired_speed if self.use_scenario_speed else None,
        )
        return self.last_decision.acceleration
