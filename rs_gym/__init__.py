"""rs_gym: risk shadowing (Puphal & Eggert, 2023) as a filter upstream of behavior planners.

The package holds the method itself (pure numpy/shapely): the path and agent model, the
closest encounter model, reachability areas and the overlap check, and the Risk Maps
behavior planner that the filter feeds, and the decision that composes them
(:mod:`rs_gym.pipeline`). Importing it registers the
environments ``rs_gym/intersection-v0`` and ``rs_gym/following-v0`` with gymnasium.
"""

from rs_gym.agent import Agent
from rs_gym.config import ShadowingConfig
from rs_gym.encounter import CollisionPoint, Encounter, closest_encounter
from rs_gym.multipath import MultiPathResult, risk_shadowing_multipath
from rs_gym.path import Path
from rs_gym.pipeline import Decision, PipelineConfig, ShadowedPlanner
from rs_gym.planner import Plan, PlannerConfig, RiskMapsPlanner
from rs_gym.registration import register_envs
from rs_gym.shadowing import ShadowingResult, risk_shadowing

__all__ = [
    "Agent",
    "CollisionPoint",
    "Decision",
    "Encounter",
    "MultiPathResult",
    "Path",
    "PipelineConfig",
    "Plan",
    "PlannerConfig",
    "RiskMapsPlanner",
    "ShadowedPlanner",
    "ShadowingConfig",
    "ShadowingResult",
    "closest_encounter",
    "risk_shadowing",
    "risk_shadowing_multipath",
]

register_envs()
