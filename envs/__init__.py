"""Gymnasium environments on highway-env: the intersection and following scenarios.

``import rs_gym`` registers ``rs_gym/intersection-v0`` (:class:`IntersectionEnv`),
``rs_gym/following-v0`` (:class:`FollowingEnv`) and ``rs_gym/intersection-dense-v0``
(:class:`DenseIntersectionEnv`, continuous traffic). Scenarios are data
(:class:`ScenarioSpec`); pass a name or your own spec as ``config["scenario"]``.
"""

from envs.dense import DenseIntersectionEnv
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
    "DenseIntersectionEnv",
    "FollowingEnv",
    "IntersectionEnv",
    "ScenarioSpec",
    "ScriptedEvent",
]
