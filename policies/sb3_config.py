"""Settings of a stable-baselines3 training run: arguments, YAML hyperparameters, environments.

The hyperparameters live in ``hyperparams/<algo>.yml``, rl-baselines3-zoo style: one section
per gymnasium id plus a ``default:`` section, plain YAML values only (nothing is evaluated
from strings). An env's hyperparameters are ``default`` updated with its own section, then
with the command-line overrides; every key is checked against the algorithm's constructor.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import yaml
from gymnasium.envs.registration import load_env_creator
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import NormalActionNoise

import rs_gym  # noqa: F401  (registers the environments)
from rs_gym.config import ShadowingConfig
from rs_gym.registration import ENV_IDS, SHORT_NAMES

__all__ = [
    "ALGOS",
    "HYPERPARAMS_DIR",
    "SHORT_NAMES",
    "TrainArgs",
    "algorithm_kwargs",
    "env_class",
    "hyperparams_keys",
    "load_hyperparams",
    "parse_assignments",
    "resolve_env_id",
    "resolve_scenarios",
    "yaml_load",
]

ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC, "td3": TD3}
HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "hyperparams"
# Constructor arguments that the run sets itself (not hyperparameters).
_RUN_SET = {"self", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model"}
# Constructor arguments that take classes or objects (not plain YAML values).
_NOT_PLAIN = {"rollout_buffer_class", "replay_buffer_class", "action_noise"}
# Plain stand-ins: ``action_noise_std: 0.1`` -> NormalActionNoise(0, 0.1) (off-policy only).
_EXTRA_OFF_POLICY = {"action_noise_std"}
_ACTIVATIONS: dict[str, type[torch.nn.Module]] = {
    "tanh": torch.nn.Tanh,
    "relu": torch.nn.ReLU,
    "elu": torch.nn.ELU,
    "leaky_relu": torch.nn.LeakyReLU,
}


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``1e-4`` (no dot) as a float, as YAML 1.2 does."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+][0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.VERBOSE,
    ),
    list("-+0123456789."),
)


def yaml_load(text: str) -> Any:
    """Parse YAML text into plain Python values (``1e-4`` is a float).

    Example:
        >>> yaml_load("learning_rate: 1e-4")
        {'learning_rate': 0.0001}
    """
    return yaml.load(text, Loader=_Loader)


@dataclass
class TrainArgs:
    """Arguments of one training run (``train.py`` fills them from the command line).

    Attributes:
        algo: Algorithm: ``ppo``, ``sac`` or ``td3``.
        env: Short env name (``intersection``, ``following``) or a gymnasium id.
        scenarios: Scenario names; several (or ``all``) make a mixture drawn per episode;
            empty: the env's default scenario.
        randomize: Perturb the scenario's starts and speeds every episode.
        shadowing: Wrap the env with :class:`rs_gym.wrappers.RiskShadowingObservation`.
        shadowing_config: Overrides of :class:`rs_gym.ShadowingConfig` fields (with
            ``shadowing``); the run folder stores the complete config.
        timesteps: Total environment steps of the run (on resume: the new total).
        seed: Seed of the model, the training envs (``seed + rank``) and nothing else.
        n_envs: Parallel training envs (``SubprocVecEnv`` when > 1).
        device: Torch device of the model (``cpu``, ``cuda``, ``auto``).
        hp: Hyperparameter overrides on top of the YAML file (plain values).
        hyperparams_file: YAML file of the hyperparameters (default
            ``hyperparams/<algo>.yml``).
        runs_dir: Folder under which the run folder is created.
        eval_freq: Environment steps between two evaluations (0: none).
        eval_episodes: Episodes per evaluation (fixed seeds, deterministic actions).
        checkpoint_freq: Environment steps between two checkpoints (0: none).
        torch_threads: ``torch.set_num_threads`` (1 is fastest for small MLPs on CPU).
        progress_bar: Show a progress bar.
        verbose: Verbosity of stable-baselines3 (0, 1, 2).
    """

    algo: str = "ppo"
    env: str = "intersection"
    scenarios: list[str] = field(default_factory=list)
    randomize: bool = False
    shadowing: bool = False
    shadowing_config: dict[str, float] = field(default_factory=dict)
    timesteps: int = 100_000
    seed: int = 0
    n_envs: int = 1
    device: str = "cpu"
    hp: dict[str, Any] = field(default_factory=dict)
    hyperparams_file: str | None = None
    runs_dir: str = "runs"
    eval_freq: int = 10_000
    eval_episodes: int = 20
    checkpoint_freq: int = 50_000
    torch_threads: int = 1
    progress_bar: bool = True
    verbose: int = 0

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"unknown algo {self.algo!r}; valid: {', '.join(ALGOS)}")
        for name in ("timesteps", "n_envs", "eval_episodes", "torch_threads"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        for name in ("eval_freq", "checkpoint_freq"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        fields = [f.name for f in dataclasses.fields(ShadowingConfig)]
        for key in self.shadowing_config:
            if key not in fields:
                raise ValueError(
                    f"unknown ShadowingConfig field {key!r}; valid: {', '.join(fields)}"
                )
        ShadowingConfig(**self.shadowing_config)  # raises on bad values

    def as_dict(self) -> dict[str, Any]:
        """Return the arguments as plain values (for ``args.yml``)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> TrainArgs:
        """Rebuild the arguments from :meth:`as_dict` (other keys are ignored)."""
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in values.items() if k in names})


def resolve_env_id(env: str) -> str:
    """Return the gymnasium id of a short env name or id.

    Raises:
        ValueError: If the env is not an rs-gym env (the message lists the valid ones).
    """
    env_id = SHORT_NAMES.get(env, env)
    if env_id not in ENV_IDS:
        raise ValueError(
            f"unknown env {env!r}; valid: {', '.join(SHORT_NAMES)} or {', '.join(ENV_IDS)}"
        )
    return env_id


def env_class(env_id: str) -> type[gym.Env]:
    """Return the environment class registered under ``env_id`` (without building an env)."""
    return load_env_creator(str(gym.spec(env_id).entry_point))  # type: ignore[return-value]


def resolve_scenarios(env_id: str, names: Sequence[str]) -> list[str]:
    """Check scenario names (``all`` = every one; none = the env's default scenario).

    Raises:
        ValueError: On an unknown name (the message lists the valid ones), or scenarios whose
            observation shapes differ (they cannot share one policy).
    """
    cls = env_class(env_id)
    valid = dict(cls.SCENARIOS)  # type: ignore[attr-defined]
    if not names:
        return [str(cls.default_config()["scenario"])]  # type: ignore[attr-defined]
    resolved = list(valid) if list(names) == ["all"] else list(dict.fromkeys(names))
    for name in resolved:
        if name not in valid:
            raise ValueError(
                f"unknown scenario {name!r} for {env_id}; valid: all, {', '.join(valid)}"
            )
    rows = {name: len(valid[name].agent_ids) for name in resolved}
    if len(set(rows.values())) > 1:
        raise ValueError(f"scenarios with different numbers of agents cannot be mixed: {rows}")
    return resolved


def hyperparams_keys(algo: str) -> list[str]:
    """Return the hyperparameter keys valid for ``algo`` (its constructor's, plain ones)."""
    cls = ALGOS[algo]
    names = set(inspect.signature(cls.__init__).parameters) - _RUN_SET - _NOT_PLAIN
    if algo != "ppo":
        names |= _EXTRA_OFF_POLICY
    return sorted(names)


def _check_plain(where: str, value: Any) -> None:
    if isinstance(value, Mapping):
        for key, item in value.items():
            if not isinstance(key, str):
                raise ValueError(f"{where}: keys must be strings, got {key!r}")
            _check_plain(f"{where}.{key}", item)
    elif isinstance(value, list):
        for k, item in enumerate(value):
            _check_plain(f"{where}[{k}]", item)
    elif not (value is None or isinstance(value, (bool, int, float, str))):
        raise ValueError(f"{where}: only plain YAML values are allowed, got {value!r}")


def _check_keys(where: str, params: Mapping[str, Any], algo: str) -> None:
    valid = hyperparams_keys(algo)
    for key in params:
        if key not in valid:
            raise ValueError(
                f"{where}: unknown hyperparameter {key!r} for {algo}; valid: {', '.join(valid)}"
            )
        _check_plain(f"{where}: {key}", params[key])


def load_hyperparams(
    algo: str,
    env_id: str,
    path: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Return the resolved hyperparameters of ``algo`` on ``env_id``.

    Args:
        algo: ``ppo``, ``sac`` or ``td3``.
        env_id: Gymnasium id; its section (if any) updates the ``default`` section.
        path: YAML file (default ``hyperparams/<algo>.yml``).
        overrides: Values that update the file's (e.g. from ``--hp``).

    Returns:
        The hyperparameters, plain values, keys sorted.

    Raises:
        ValueError: If the file has no ``default`` section, a section that is not a
            registered env id, an unknown key (the message names it and lists the valid
            ones) or a value that is not plain YAML.
    """
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; valid: {', '.join(ALGOS)}")
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    sections = yaml_load(path.read_text()) or {}
    if not isinstance(sections, Mapping) or "default" not in sections:
        raise ValueError(f"{path}: needs a 'default:' section, keyed like rl-baselines3-zoo")
    for name, section in sections.items():
        if name != "default" and name not in ENV_IDS:
            raise ValueError(
                f"{path}: unknown section {name!r}; valid: default, {', '.join(ENV_IDS)}"
            )
        if not isinstance(section, Mapping):
            raise ValueError(f"{path}: section {name!r} must be a mapping, got {section!r}")
        _check_keys(f"{path} [{name}]", section, algo)
    params = {**sections["default"], **(sections.get(env_id) or {})}
    overrides = dict(overrides or {})
    _check_keys("override", overrides, algo)
    params.update(overrides)
    if "policy" not in params:
        raise ValueError(f"{path}: 'policy' is missing (e.g. policy: MlpPolicy)")
    return dict(sorted(params.items()))


def parse_assignments(items: Iterable[str], what: str = "--hp") -> dict[str, Any]:
    """Parse ``key=value`` strings, each value a plain YAML scalar or flow collection.

    Example:
        >>> parse_assignments(["learning_rate=1e-4", "policy_kwargs={net_arch: [32]}"])
        {'learning_rate': 0.0001, 'policy_kwargs': {'net_arch': [32]}}

    Raises:
        ValueError: If an item has no ``=`` or its value is not valid YAML.
    """
    result: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"{what}: expected key=value, got {item!r}")
        try:
            result[key.strip()] = yaml_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f"{what}: value of {key!r} is not valid YAML: {exc}") from None
    return result


def algorithm_kwargs(algo: str, params: Mapping[str, Any], action_dim: int) -> dict[str, Any]:
    """Turn resolved plain hyperparameters into constructor keyword arguments.

    ``policy_kwargs.activation_fn`` names a torch activation (``tanh``, ``relu``, ``elu``,
    ``leaky_relu``); ``train_freq: [4, episode]`` becomes a tuple; ``action_noise_std``
    becomes a :class:`~stable_baselines3.common.noise.NormalActionNoise`.

    Raises:
        ValueError: On an unknown activation name.
    """
    kwargs = dict(params)
    policy_kwargs = dict(kwargs.get("policy_kwargs") or {})
    if "activation_fn" in policy_kwargs:
        name = policy_kwargs["activation_fn"]
        if name not in _ACTIVATIONS:
            raise ValueError(f"unknown activation_fn {name!r}; valid: {', '.join(_ACTIVATIONS)}")
        policy_kwargs["activation_fn"] = _ACTIVATIONS[name]
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    std = kwargs.pop("action_noise_std", None)
    if std:
        kwargs["action_noise"] = NormalActionNoise(np.zeros(action_dim), np.full(action_dim, std))
    return kwargs
