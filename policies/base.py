"""What the hand-written agents share: the SB3 predictor protocol on an rs-gym environment."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol, cast

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # for annotations only: importing policies.base imports nothing more
    import shapely

    from rs_gym.agent import Agent

__all__ = ["EnvPolicy", "SceneEnv"]


class SceneEnv(Protocol):
    """What the agents and the evaluation read from an rs-gym env's ``unwrapped``.

    :class:`envs.base.RouteEnv` offers it; ``gym.Env`` does not declare it, so the code that
    reads it casts ``env.unwrapped`` (:class:`EnvPolicy` checks the methods at construction).
    """

    @property
    def ego_acceleration(self) -> float:
        """The ego's current acceleration [m/s^2]."""
        ...

    @property
    def ego_desired_speed(self) -> float:
        """The ego's desired speed in this scenario [m/s]."""
        ...

    def agents(self) -> tuple[Agent, Sequence[Agent]]:
        """Return ``(ego, others)`` as :class:`rs_gym.Agent` objects."""
        ...

    def acceleration_to_action(self, acceleration: float) -> NDArray[np.float32]:
        """Return the action that commands ``acceleration`` [m/s^2]."""
        ...

    def set_overlay(
        self, areas: Mapping[str, shapely.Geometry] | None = None, filtered: Iterable[str] = ()
    ) -> None:
        """Show reachability areas and filtered agents on the rendered frames."""
        ...


class EnvPolicy:
    """Base of the hand-written agents: ``predict`` like a stable-baselines3 model.

    The agents read the scene from the environment they were built with (the paper's planner
    uses every agent's position, speed and path, more than an observation row holds), so one
    policy drives one (non-vectorised) environment. ``predict`` returns a ``(1,)`` float32
    action in the env's action space.

    Args:
        env: An rs-gym environment (wrappers allowed): its ``unwrapped`` offers ``agents()``
            and ``acceleration_to_action()``.

    Raises:
        ValueError: If the environment lacks that interface.
    """

    name = "policy"

    def __init__(self, env: gym.Env) -> None:
        for method in ("agents", "acceleration_to_action"):
            if not callable(getattr(env.unwrapped, method, None)):
                found = type(env.unwrapped).__name__
                raise ValueError(
                    f"{type(self).__name__} needs an rs-gym environment: {found} has no"
                    f" {method}() (use gym.make('rs_gym/intersection-v0') or"
                    " 'rs_gym/following-v0')"
                )
        self.env = env

    def acceleration(self) -> float:
        """Return the acceleration to command now [m/s^2]; subclasses decide."""
        raise NotImplementedError

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        """Return ``(action, None)`` for the current scene (SB3's predictor protocol).

        Args:
            observation: Ignored (the scene is read from the environment).
            state: Ignored (no recurrent state).
            episode_start: Ignored (nothing is carried over between decisions).
            deterministic: Ignored (the agents are deterministic).

        Raises:
            ValueError: If ``observation`` or ``episode_start`` holds more than one env (a
                vectorised env: SB3's ``evaluate_policy`` on a VecEnv with ``n_envs > 1``).
        """
        self._check_single_env(observation, episode_start)
        env = cast("SceneEnv", self.env.unwrapped)  # checked in __init__
        return env.acceleration_to_action(self.acceleration()), None

    def _check_single_env(self, observation: Any, episode_start: Any) -> None:
        """Refuse a batch of several envs: the agent reads its one env's scene."""
        shape = getattr(self.env.observation_space, "shape", None)
        batch = None
        if episode_start is not None and np.ndim(episode_start) == 1 and len(episode_start) > 1:
            batch = len(episode_start)
        elif shape and observation is not None and np.ndim(observation) == len(shape) + 1:
            batch = int(np.shape(observation)[0]) if np.shape(observation)[0] > 1 else None
        if batch is not None:
            raise ValueError(
                f"{type(self).__name__} drives the one env it was built with, but got a batch"
                f" of {batch} envs (a VecEnv with n_envs={batch}?): evaluate it on a single env,"
                " e.g. evaluate_policy(policy, DummyVecEnv([lambda: env])) with n_envs=1, or"
                " build one policy per env"
            )
