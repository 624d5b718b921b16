"""The environments of a training run: scenario mixture, shadowing wrapper, vectorised envs.

Vectorising is stable-baselines3's :func:`~stable_baselines3.common.env_util.make_vec_env`
(a Monitor per env, ``DummyVecEnv`` or ``SubprocVecEnv``); this module builds the one env it
copies (:func:`make_run_env`, a picklable :func:`env_factory` for the worker processes) and
marks the episode's success for SB3 (:class:`SuccessInfo`).
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv, VecEnv

import rs_gym  # noqa: F401  (registers the environments)
from envs.stock import applied_acceleration, wrap
from policies.sb3.config import (
    filter_config,
    is_stock_env,
    scenario_key,
    stock_ego_options,
    stock_shadowing_config,
)
from rs_gym.registration import make
from rs_gym.wrappers import BlankMode, RiskShadowingObservation

__all__ = [
    "ATTENTION_OBSERVATION_CONFIG",
    "MONITOR_KEYWORDS",
    "OBSERVATION_CONFIG",
    "ScenarioMixture",
    "StockInfo",
    "SuccessInfo",
    "env_factory",
    "make_run_env",
    "make_run_vec_env",
    "observation_config_of",
]

# Env config that a policy's observations depend on: training and evaluation must agree.
OBSERVATION_CONFIG: dict[str, Any] = {"observation_flatten": True}
# ... with the ego-attention extractor, which reads the (rows, features) array.
ATTENTION_OBSERVATION_CONFIG: dict[str, Any] = {"observation_flatten": False}
# A stock highway-env env keeps its own config (highway-env's baseline configuration).
STOCK_OBSERVATION_CONFIG: dict[str, Any] = {}
# info keys written to the Monitor CSVs at the end of every episode.
MONITOR_KEYWORDS = ("crashed", "goal_reached")
# Second word of the mixture's seed sequence: a stream apart from the env's np_random.
_MIXTURE_STREAM = 0x5CE4


class ScenarioMixture(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Draw the scenario of every episode uniformly from a list of scenario names.

    At each ``reset`` a name is drawn from the wrapper's own generator and passed to the
    env as ``options={"config": {key: name}}``, ``key`` the env class's ``SCENARIO_KEY``
    (``"scenario"`` where it has none; ``"ego_route"`` on the dense intersection, whose
    scenarios are its ego routes); ``info["scenario"]`` reports the name. The
    generator is seeded from ``seed`` and reseeded by every ``reset(seed=...)`` (a stream of
    its own, apart from the env's ``np_random``), so an episode sequence is reproducible
    with or without reset seeds.

    Args:
        env: An rs-gym environment (its ``reset`` accepts ``options["config"]``).
        scenarios: The scenario names; all must have the same agent rows.
        seed: Seed of the draws until the first ``reset(seed=...)`` (e.g. the run's).

    Raises:
        ValueError: If ``scenarios`` is empty.

    Examples:
        >>> import gymnasium as gym
        >>> import rs_gym
        >>> env = ScenarioMixture(gym.make("rs_gym/intersection-v0"), ["crossing", "turning"])
        >>> _, info = env.reset(seed=0)
        >>> info["scenario"] in ("crossing", "turning")
        True
    """

    def __init__(self, env: gym.Env, scenarios: Sequence[str], seed: int = 0) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, scenarios=list(scenarios), seed=seed)
        gym.Wrapper.__init__(self, env)
        if not scenarios:
            raise ValueError("ScenarioMixture needs at least one scenario name")
        self.scenarios = list(scenarios)
        self.key = str(getattr(type(env.unwrapped), "SCENARIO_KEY", "scenario"))
        self._rng = np.random.default_rng([seed, _MIXTURE_STREAM])
        self.scenario = self.scenarios[0]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Draw a scenario, reconfigure the env with it and reset it."""
        if seed is not None:
            self._rng = np.random.default_rng([seed, _MIXTURE_STREAM])
        self.scenario = self.scenarios[int(self._rng.integers(len(self.scenarios)))]
        options = dict(options or {})
        options["config"] = {**options.get("config", {}), self.key: self.scenario}
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, {**info, "scenario": self.scenario}

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        """Step the env; ``info["scenario"]`` names the episode's scenario."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, "scenario": self.scenario}


class SuccessInfo(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Copy ``info["goal_reached"]`` to ``info["is_success"]``, the key SB3 reads.

    stable-baselines3's :class:`~stable_baselines3.common.callbacks.EvalCallback` logs
    ``eval/success_rate`` from ``info["is_success"]`` at the end of each episode.

    Examples:
        >>> import gymnasium as gym
        >>> import rs_gym
        >>> env = SuccessInfo(gym.make("rs_gym/intersection-v0"))
        >>> _, info = env.reset(seed=0)
        >>> info["is_success"]
        False
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the env; ``info["is_success"]`` is False (no goal yet)."""
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, {**info, "is_success": bool(info.get("goal_reached", False))}

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        """Step the env; ``info["is_success"]`` is ``info["goal_reached"]``."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        success = bool(info.get("goal_reached", False))
        return obs, reward, terminated, truncated, {**info, "is_success": success}


def observation_config_of(env_id: str, extractor: str = "mlp") -> dict[str, Any]:
    """Return the env config of a new run's envs: :data:`OBSERVATION_CONFIG` for rs-gym envs.

    A stock highway-env env (:func:`policies.sb3.config.is_stock_env`) keeps its default
    config, highway-env's own (:data:`STOCK_OBSERVATION_CONFIG`, empty): its ``Kinematics``
    observation is a ``(vehicles_count, features)`` Box that SB3's MLP policies flatten.
    With ``extractor="attention"`` (:class:`policies.sb3.attention.EgoAttentionExtractor`)
    the rs-gym envs keep their 2-D rows (:data:`ATTENTION_OBSERVATION_CONFIG`).
    """
    if is_stock_env(env_id):
        return dict(STOCK_OBSERVATION_CONFIG)
    return dict(ATTENTION_OBSERVATION_CONFIG if extractor == "attention" else OBSERVATION_CONFIG)


class StockInfo(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Add the ``info`` keys of the rs-gym envs to a stock highway-env env's ``info``.

    A run's Monitor CSVs and periodic evaluations read ``time``, ``speed``, ``acceleration``,
    ``jerk``, ``crashed`` and ``goal_reached`` (as :mod:`envs.base` reports them); highway-env
    reports ``speed`` and ``crashed`` only. Added, for the observer (first controlled) vehicle:

    - ``time``: the env's clock [s] (``env.unwrapped.time``, one policy period a step);
    - ``acceleration``: its applied longitudinal acceleration
      (:func:`envs.stock.applied_acceleration`: highway-env's last simulation frame) [m/s^2];
    - ``jerk``: the change of that acceleration over the step divided by the policy period
      (``1 / policy_frequency``; 0 at reset) [m/s^3], coarse at highway-env's 1 Hz policies;
    - ``goal_reached``: the env's own arrival test, ``env.unwrapped.has_arrived(vehicle)``
      (``intersection-v*``: 25 m into its exit lane, the ``arrived_reward`` term), False for
      envs without one (``highway-v0``, ``merge-v0``, ``roundabout-v0``).

    Examples:
        >>> import highway_env  # noqa: F401
        >>> from rs_gym.registration import make
        >>> env = StockInfo(make("intersection-v0"))
        >>> _, info = env.reset(seed=0)
        >>> info["time"], info["jerk"], info["goal_reached"]
        (0.0, 0.0, False)
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        self._acceleration = 0.0

    def _extend(self, info: dict[str, Any], reset: bool) -> dict[str, Any]:
        base: Any = self.env.unwrapped
        vehicle = base.vehicle
        acceleration = applied_acceleration(vehicle)
        period = 1.0 / float(base.config["policy_frequency"])
        jerk = 0.0 if reset else (acceleration - self._acceleration) / period
        self._acceleration = acceleration
        arrived = getattr(base, "has_arrived", None)
        return {
            **info,
            "time": float(base.time),
            "speed": float(vehicle.speed),
            "acceleration": acceleration,
            "jerk": jerk,
            "crashed": bool(vehicle.crashed),
            "goal_reached": bool(arrived(vehicle)) if callable(arrived) else False,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the env; ``info`` gets the rs-gym keys (``jerk`` 0)."""
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, self._extend(info, reset=True)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        """Step the env; ``info`` gets the rs-gym keys."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._extend(info, reset=False)


def make_run_env(
    env_id: str,
    scenarios: Sequence[str],
    *,
    randomize: bool,
    shadowing: bool,
    shadowing_config: Mapping[str, Any] | None = None,
    env_config: Mapping[str, Any] | None = None,
    seed: int = 0,
    ignore_signals: bool = False,
    blank: BlankMode = "filtered",
    ego_hypotheses: bool = True,
) -> gym.Env:
    """Build one environment as a run trains on it.

    Args:
        env_id: Gymnasium id.
        scenarios: One scenario name, or several for a :class:`ScenarioMixture`; a name goes
            to the env's :func:`policies.sb3.config.scenario_key` (the ego route on the
            dense intersection).
        randomize: Perturb starts and speeds.
        shadowing: Wrap with :class:`rs_gym.wrappers.RiskShadowingObservation`.
        shadowing_config: Fields of its :class:`rs_gym.ShadowingConfig` that override
            the wrapper's sound default (:func:`rs_gym.wrappers.sound_config`).
        env_config: Further env config (default :data:`OBSERVATION_CONFIG`).
        seed: Seed of the scenario mixture's draws before the first seeded reset.
        ignore_signals: Ignore SIGINT and SIGTERM in this process (for ``SubprocVecEnv``
            workers: a Ctrl-C reaches the whole process group, and the main process
            decides when to stop; the workers end with it).
        blank: With ``shadowing``, the wrapper's ``blank`` mode: ``"filtered"`` (every
            filtered agent's row) or ``"out_of_reach"`` (reach-only: shadowed agents stay).
        ego_hypotheses: With ``shadowing`` on a stock env, the ego's own hypotheses
            (:func:`policies.sb3.config.stock_ego_options`); unused by rs-gym envs.

    A stock highway-env id (:data:`policies.sb3.config.STOCK_ENV_IDS`) is built with
    ``env_config`` alone (default: its own config), gets the rs-gym ``info`` keys
    (:class:`StockInfo`) and, with ``shadowing``, :func:`envs.stock.wrap` with
    :func:`policies.sb3.config.stock_shadowing_config`; it takes no scenarios, no
    ``randomize`` and only ``blank="filtered"``.

    Returns:
        The environment, its ``info`` with ``is_success`` (:class:`SuccessInfo`).

    Raises:
        ValueError: On scenarios, ``randomize`` or ``blank="out_of_reach"`` with a stock env.
    """
    if ignore_signals:
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, signal.SIG_IGN)
    if is_stock_env(env_id):
        return _make_stock_env(
            env_id,
            scenarios,
            randomize=randomize,
            shadowing=shadowing,
            shadowing_config=shadowing_config,
            env_config=env_config,
            blank=blank,
            ego_hypotheses=ego_hypotheses,
        )
    config = {
        **(OBSERVATION_CONFIG if env_config is None else env_config),
        scenario_key(env_id): scenarios[0],
        "randomize": randomize,
    }
    env: gym.Env = SuccessInfo(make(env_id, config=config))
    if len(scenarios) > 1:
        env = ScenarioMixture(env, scenarios, seed=seed)
    if shadowing:
        # the wrapper's sound default (any policy), with the run's fields on top
        ego: Literal["auto", "constant_speed"] = "auto" if ego_hypotheses else "constant_speed"
        env = RiskShadowingObservation(
            env, filter_config(shadowing_config), blank=blank, ego_behaviour=ego
        )
    return env


def _make_stock_env(
    env_id: str,
    scenarios: Sequence[str],
    *,
    randomize: bool,
    shadowing: bool,
    shadowing_config: Mapping[str, Any] | None,
    env_config: Mapping[str, Any] | None,
    blank: BlankMode,
    ego_hypotheses: bool,
) -> gym.Env:
    """Build a stock highway-env env as a run trains on it (see :func:`make_run_env`)."""
    if scenarios or randomize or blank != "filtered":
        given = "scenarios" if scenarios else "randomize" if randomize else f"blank={blank!r}"
        raise ValueError(
            f"the stock env {env_id} takes no {given}: its traffic comes from the reset seed and"
            " envs.stock.wrap blanks every filtered vehicle"
        )
    config = dict(STOCK_OBSERVATION_CONFIG if env_config is None else env_config)
    env: gym.Env = SuccessInfo(StockInfo(make(env_id, config=config)))
    if shadowing:
        filter_config = stock_shadowing_config(shadowing_config)
        env = wrap(env, filter_config, **stock_ego_options(ego_hypotheses))
    return env


def env_factory(
    env_id: str,
    scenarios: Sequence[str],
    *,
    randomize: bool,
    shadowing: bool,
    shadowing_config: Mapping[str, Any] | None = None,
    env_config: Mapping[str, Any] | None = None,
    seed: int = 0,
    ignore_signals: bool = False,
    blank: BlankMode = "filtered",
    ego_hypotheses: bool = True,
) -> Callable[[], gym.Env]:
    """Return a picklable function that builds :func:`make_run_env` with these arguments."""
    return partial(
        make_run_env,
        env_id,
        list(scenarios),
        randomize=randomize,
        shadowing=shadowing,
        shadowing_config=dict(shadowing_config or {}),
        env_config=None if env_config is None else dict(env_config),
        seed=seed,
        ignore_signals=ignore_signals,
        blank=blank,
        ego_hypotheses=ego_hypotheses,
    )


def make_run_vec_env(
    env_id: str,
    scenarios: Sequence[str],
    *,
    randomize: bool,
    shadowing: bool,
    shadowing_config: Mapping[str, Any] | None = None,
    env_config: Mapping[str, Any] | None = None,
    n_envs: int = 1,
    seed: int | None = None,
    monitor_dir: str | Path | None = None,
    start_index: int = 0,
    subprocesses: bool | None = None,
    blank: BlankMode = "filtered",
    ego_hypotheses: bool = True,
) -> VecEnv:
    """Vectorise ``n_envs`` run envs with SB3's ``make_vec_env``, each under a Monitor.

    The first six arguments are those of :func:`make_run_env`.

    Args:
        env_id: Gymnasium id.
        scenarios: One scenario name, or several for a :class:`ScenarioMixture` (then the
            Monitor CSVs also record each episode's ``scenario``).
        randomize: Perturb starts and speeds.
        shadowing: Wrap with :class:`rs_gym.wrappers.RiskShadowingObservation`.
        shadowing_config: Fields of its :class:`rs_gym.ShadowingConfig` that override
            the wrapper's sound default (:func:`rs_gym.wrappers.sound_config`).
        env_config: Further env config (default :data:`OBSERVATION_CONFIG`).
        n_envs: Number of envs: a ``DummyVecEnv`` for 1, a ``SubprocVecEnv`` (forkserver)
            above (see ``subprocesses``), whose workers ignore SIGINT and SIGTERM.
        seed: Env ``k`` is first reset with ``seed + k``, and seeds its mixture with it
            (None: unseeded resets, mixtures seeded with 0).
        monitor_dir: Folder of the Monitor CSVs, ``<monitor_dir>/<rank>.monitor.csv`` with
            ``rank = start_index + k`` (SB3's names; None: no CSV).
        start_index: Rank of the first env (number the CSVs on after existing ones).
        subprocesses: A ``SubprocVecEnv`` (True) or a ``DummyVecEnv`` (False); None:
            ``SubprocVecEnv`` when ``n_envs > 1``.
        blank: With ``shadowing``, which rows the wrapper blanks (see :func:`make_run_env`).
        ego_hypotheses: With ``shadowing`` on a stock env, the ego's own hypotheses (see
            :func:`make_run_env`).

    Returns:
        The vectorised env.
    """
    if subprocesses is None:
        subprocesses = n_envs > 1
    keywords = MONITOR_KEYWORDS + (("scenario",) if len(scenarios) > 1 else ())
    make_env = env_factory(
        env_id,
        scenarios,
        randomize=randomize,
        shadowing=shadowing,
        shadowing_config=shadowing_config,
        env_config=env_config,
        seed=0 if seed is None else seed,
        ignore_signals=subprocesses,
        blank=blank,
        ego_hypotheses=ego_hypotheses,
    )
    return make_vec_env(
        make_env,
        n_envs=n_envs,
        seed=seed,
        start_index=start_index,
        monitor_dir=None if monitor_dir is None else str(monitor_dir),
        monitor_kwargs={"info_keywords": keywords},
        vec_env_cls=SubprocVecEnv if subprocesses else None,
        vec_env_kwargs={"start_method": "forkserver"} if subprocesses else None,
    )
