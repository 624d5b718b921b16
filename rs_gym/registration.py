"""Registration of the rs-gym environments with gymnasium.

The entry points are strings, so registering imports neither ``envs`` nor highway-env; the
environment module is imported by ``gymnasium.make`` only.
"""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import load_env_creator, register, registry

__all__ = ["ENV_IDS", "SHORT_NAMES", "make", "register_envs", "scenario_key"]

ENV_IDS: dict[str, str] = {
    "rs_gym/intersection-v0": "envs.intersection:IntersectionEnv",
    "rs_gym/following-v0": "envs.following:FollowingEnv",
    "rs_gym/intersection-dense-v0": "envs.dense:DenseIntersectionEnv",
    # the RL task of issue 29 (discrete target speeds at 1 Hz, time cost, route observed)
    "rs_gym/intersection-dense-v1": "envs.dense:DenseIntersectionEnvV1",
}

# Short names for the command lines: "intersection" -> "rs_gym/intersection-v0".
SHORT_NAMES: dict[str, str] = {
    "intersection": "rs_gym/intersection-v0",
    "following": "rs_gym/following-v0",
    "dense": "rs_gym/intersection-dense-v0",
    "dense-v1": "rs_gym/intersection-dense-v1",
}


def register_envs() -> None:
    """Register every rs-gym environment id; calling it again is a no-op."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point)


def make(env_id: str, **kwargs: Any) -> gym.Env:
    """``gymnasium.make`` without highway-env's misleading "out of date" DeprecationWarning.

    Args:
        env_id: A gymnasium id (or a short name of :data:`SHORT_NAMES`).
        **kwargs: Passed to ``gymnasium.make`` (``config``, ``render_mode``, ...).
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        return gym.make(SHORT_NAMES.get(env_id, env_id), **kwargs)


def scenario_key(env_id: str) -> str:
    """Return the config key that selects a scenario of ``env_id``: its class's ``SCENARIO_KEY``.

    ``"scenario"`` for the scenario environments; ``"ego_route"`` for the dense intersection,
    whose scenario names are its ego routes; ``"scenario"`` for an id gymnasium does not know
    or an env class without the attribute (building the env then says what is wrong). The
    class is loaded from its entry point on the call, as ``gym.make`` would (this module
    imports no environment).

    Examples:
        >>> scenario_key("rs_gym/intersection-dense-v0"), scenario_key("rs_gym/following-v0")
        ('ego_route', 'scenario')
    """
    try:
        entry = gym.spec(env_id).entry_point
    except gym.error.Error:
        return "scenario"
    creator = load_env_creator(entry) if isinstance(entry, str) else entry
    return str(getattr(creator, "SCENARIO_KEY", "scenario"))
