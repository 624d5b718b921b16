"""The environments of a training run: scenario mixture, shadowing wrapper, vectorised envs."""

from __future__ import annotations

import signal
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

import rs_gym  # noqa: F401  (registers the environments)
from rs_gym.config import ShadowingConfig
from rs_gym.registration import make
from rs_gym.wrappers import RiskShadowingObservation

__all__ = [
    "MONITOR_KEYWORDS",
    "OBSERVATION_CONFIG",
    "ScenarioMixture",
    "make_run_env",
    "make_vec_env",
]

# Env config that a policy's observations depend on: training and evaluation must agree.
OBSERVATION_CONFIG: dict[str, Any] = {"observation_flatten": True}
# info keys written to the Monitor CSVs at the end of every episode.
MONITOR_KEYWORDS = ("crashed", "goal_reached")


class ScenarioMixture(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Draw the scenario of every episode uniformly from a list of scenario names.

    At each ``reset`` a name is drawn from the wrapper's own generator (seeded by the first
    ``reset(seed=...)``, so a seeded episode sequence is reproducible) and passed to the
    env as ``options={"config": {"scenario": name}}``; ``info["scenario"]`` reports it.

    Args:
        env: An rs-gym environment (its ``reset`` accepts ``options["config"]``).
        scenarios: The scenario names; all must have the same agent rows.

    Raises:
        ValueError: If ``scenarios`` is empty.

    Example:
        >>> import gymnasium as gym
        >>> import rs_gym
        >>> env = ScenarioMixture(gym.make("rs_gym/intersection-v0"), ["crossing", "turning"])
        >>> _, info = env.reset(seed=0)
        >>> info["scenario"] in ("crossing", "turning")
        True
    """

    def __init__(self, env: gym.Env, scenarios: Sequence[str]) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, scenarios=list(scenarios))
        gym.Wrapper.__init__(self, env)
        if not scenarios:
            raise ValueError("ScenarioMixture needs at least one scenario name")
        self.scenarios = list(scenarios)
        self._rng = np.random.default_rng()
        self.scenario = self.scenarios[0]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Draw a scenario, reconfigure the env with it and reset it."""
        if seed is not None:
            # a stream of its own, apart from the env's np_random
            self._rng = np.random.default_rng([seed, 0x5CE4])
        self.scenario = self.scenarios[int(self._rng.integers(len(self.scenarios)))]
        options = dict(options or {})
        options["config"] = {**options.get("config", {}), "scenario": self.scenario}
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, {**info, "scenario": self.scenario}

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        """Step the env; ``info["scenario"]`` names the episode's scenario."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, "scenario": self.scenario}


def make_run_env(
    env_id: str,
    scenarios: Sequence[str],
    *,
    randomize: bool,
    shadowing: bool,
    shadowing_config: Mapping[str, float] | None = None,
    env_config: Mapping[str, Any] | None = None,
) -> gym.Env:
    """Build one environment as a run trains on it.

    Args:
        env_id: Gymnasium id.
        scenarios: One scenario name, or several for a :class:`ScenarioMixture`.
        randomize: Perturb starts and speeds.
        shadowing: Wrap with :class:`rs_gym.wrappers.RiskShadowingObservation`.
        shadowing_config: Fields of its :class:`rs_gym.ShadowingConfig`.
        env_config: Further env config (default :data:`OBSERVATION_CONFIG`).

    Returns:
        The environment.
    """
    config = {
        **(OBSERVATION_CONFIG if env_config is None else env_config),
        "scenario": scenarios[0],
        "randomize": randomize,
    }
    env = make(env_id, config=config)
    if len(scenarios) > 1:
        env = ScenarioMixture(env, scenarios)
    if shadowing:
        env = RiskShadowingObservation(env, ShadowingConfig(**(shadowing_config or {})))
    return env


def make_vec_env(
    env_fn: Callable[[], gym.Env],
    n_envs: int,
    monitor_prefix: str | Path | None = None,
    info_keywords: Sequence[str] = MONITOR_KEYWORDS,
) -> VecEnv:
    """Vectorise ``n_envs`` copies of ``env_fn()``, each under a Monitor.

    Args:
        env_fn: Builds one environment (picklable: it runs in a worker process).
        n_envs: Number of envs: a ``DummyVecEnv`` for 1, a ``SubprocVecEnv`` (forkserver)
            above. Its workers ignore SIGINT and SIGTERM (a Ctrl-C reaches the whole process
            group): the main process decides when to stop, and the workers end with it.
        monitor_prefix: Monitor CSV path prefix; env ``k`` writes
            ``<prefix>-env<k>.monitor.csv`` (None: no CSV).
        info_keywords: ``info`` keys recorded per episode.

    Returns:
        The vectorised env (seed it with ``vec_env.seed(seed)`` or through the model).
    """

    def thunk(rank: int, worker: bool) -> Callable[[], gym.Env]:
        def build() -> gym.Env:
            if worker:
                for signum in (signal.SIGINT, signal.SIGTERM):
                    signal.signal(signum, signal.SIG_IGN)
            env = env_fn()
            filename = None if monitor_prefix is None else f"{monitor_prefix}-env{rank}"
            keywords = tuple(info_keywords)
            if _has_mixture(env):
                keywords += ("scenario",)
            return Monitor(env, filename=filename, info_keywords=keywords)

        return build

    fns = [thunk(rank, worker=n_envs > 1) for rank in range(n_envs)]
    if n_envs == 1:
        return DummyVecEnv(fns)
    return SubprocVecEnv(fns, start_method="forkserver")


def _has_mixture(env: gym.Env) -> bool:
    while isinstance(env, gym.Wrapper):
        if isinstance(env, ScenarioMixture):
            return True
        env = env.env
    return False
