"""Registration of the rs-gym environments with gymnasium.

The entry points are strings, so registering imports neither ``envs`` nor highway-env; the
environment module is imported by ``gymnasium.make`` only.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__all__ = ["ENV_IDS", "register_envs"]

ENV_IDS: dict[str, str] = {
    "rs_gym/intersection-v0": "envs.intersection:IntersectionEnv",
    "rs_gym/following-v0": "envs.following:FollowingEnv",
}


def register_envs() -> None:
    """Register every rs-gym environment id; calling it again is a no-op."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point)
