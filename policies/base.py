"""What the hand-written agents share: the SB3 predictor protocol on an rs-gym environment."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

__all__ = ["EnvPolicy"]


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
        """
        return self.env.unwrapped.acceleration_to_action(self.acceleration()), None
