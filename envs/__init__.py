"""Gymnasium environments on highway-env: the intersection and following scenarios.

``import rs_gym`` registers ``rs_gym/intersection-v0`` (:class:`IntersectionEnv`) and
``rs_gym/following-v0`` (:class:`FollowingEnv`). Scenarios are data
(:class:`ScenarioSpec`); pass a name or your own spec as ``config["scenario"]``.
"""

from envs.following import FollowingEnv
from envs.intersection import IntersectionEnv
from envs.scenarios import (
    FOLLOWING_SCENARIOS,
    INTERSECTION_SCENARIOS,
    AgentSpec,
    ScenarioSpec,
    ScriptedEvent,
)

__all__ = [
    "FOLLOWING_SCENARIOS",
    "INTERSECTION_SCENARIOS",
    "AgentSpec",
    "FollowingEnv",
    "IntersectionEnv",
    "ScenarioSpec",
    "ScriptedEvent",
]
