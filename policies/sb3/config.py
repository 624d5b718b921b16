"""Settings of a stable-baselines3 training run: arguments, YAML hyperparameters, environments.

The hyperparameters ship as package data, ``policies/sb3/hyperparams/<algo>.yml`` (read with
:mod:`importlib.resources`, so a wheel install finds them), rl-baselines3-zoo style: one
section per gymnasium id plus a ``default:`` section, plain YAML values only (nothing is
evaluated from strings). An env's hyperparameters are ``default`` updated with its own
section, then with the command-line overrides; every key is checked against the algorithm's
constructor.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import os
import re
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import torch
import yaml
from gymnasium.envs.registration import load_env_creator
from sb3_contrib import QRDQN
from stable_baselines3 import DQN, PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import NormalActionNoise

import rs_gym  # noqa: F401  (registers the environments)
from policies.sb3.attention import EgoAttentionExtractor
from policies.sb3.risk_averse import CVaRQRDQN
from rs_gym.behaviour import BehaviourModel
from rs_gym.config import ShadowingConfig
from rs_gym.registration import ENV_IDS, SHORT_NAMES, scenario_key
from rs_gym.wrappers import BLANK_MODES, sound_config

if TYPE_CHECKING:
    if sys.version_info >= (3, 11):
        from importlib.resources.abc import Traversable
    else:
        from importlib.abc import Traversable

    from envs.base import RouteEnv

__all__ = [
    "ALGOS",
    "EXTRACTORS",
    "MAX_N_ENVS",
    "SHORT_NAMES",
    "STOCK_ENV_IDS",
    "TrainArgs",
    "algorithm_kwargs",
    "check_device",
    "check_stock_options",
    "default_hyperparams_file",
    "env_class",
    "filter_config",
    "hyperparams_keys",
    "is_stock_env",
    "load_hyperparams",
    "parse_assignments",
    "read_yaml",
    "resolve_env_id",
    "resolve_scenarios",
    "scenario_key",
    "stock_shadowing_config",
    "yaml_load",
]

#: ``--algo``: SB3's algorithms, sb3-contrib's QR-DQN (distributional DQN: quantiles of the
#: return instead of its mean, which curbs the overestimation of risky actions) and its
#: risk-averse variant (:class:`policies.sb3.risk_averse.CVaRQRDQN`: actions ranked by CVaR).
ALGOS: dict[str, type[BaseAlgorithm]] = {
    "ppo": PPO,
    "sac": SAC,
    "td3": TD3,
    "dqn": DQN,
    "qrdqn": QRDQN,
    "qrdqn-cvar": CVaRQRDQN,
}
#: The most training envs one run takes (``--n-envs``): each is a process (SubprocVecEnv), and
#: spawning hundreds of them takes minutes in which the run cannot stop cleanly; more than
#: this is refused up front. One env per core is the useful range.
MAX_N_ENVS = 128
#: ``--extractor``: SB3's default (``mlp``: the flattened rows) or the ego-attention over the
#: rows (:class:`policies.sb3.attention.EgoAttentionExtractor`, on 2-D observations).
EXTRACTORS = ("mlp", "attention")
# Stock highway-env ids that train.py takes (`--env intersection-v0`): the single-agent envs
# with a Kinematics observation that envs.stock wraps (README "Using risk shadowing with
# highway-env"); they have no scenarios and no `randomize` (their traffic is drawn from the
# reset seed), and `--shadowing` wraps them with envs.stock.wrap.
STOCK_ENV_IDS = (
    "intersection-v0",
    "intersection-v1",
    "intersection-v2",
    "roundabout-v0",
    "highway-v0",
    "highway-fast-v0",
    "merge-v0",
)
# Constructor arguments that the run sets itself (not hyperparameters).
_RUN_SET = {"self", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model"}
# Constructor arguments that take classes or objects (not plain YAML values).
_NOT_PLAIN = {"rollout_buffer_class", "replay_buffer_class", "action_noise"}
# Plain stand-ins: ``action_noise_std: 0.1`` -> NormalActionNoise(0, 0.1) (SAC and TD3: the
# continuous off-policy algorithms; DQN explores with epsilon-greedy instead).
_EXTRA_OFF_POLICY = {"action_noise_std"}
_ACTION_NOISE_ALGOS = ("sac", "td3")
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

    Examples:
        >>> yaml_load("learning_rate: 1e-4")
        {'learning_rate': 0.0001}
    """
    return yaml.load(text, Loader=_Loader)


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """Describe a YAML error on one line (PyYAML's own message spans several)."""
    if isinstance(exc, yaml.MarkedYAMLError) and exc.problem:
        mark = exc.problem_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        return f"{exc.problem}{where}"
    if isinstance(exc, yaml.reader.ReaderError):
        code = exc.character if isinstance(exc.character, int) else ord(exc.character)
        return f"unacceptable character #x{code:04x} at position {exc.position}"
    return str(exc).splitlines()[0]


def default_hyperparams_file(algo: str) -> Traversable:
    """Return the shipped hyperparameters file of ``algo`` (package data, also in a wheel).

    Examples:
        >>> default_hyperparams_file("ppo").name
        'ppo.yml'
    """
    return files(__package__).joinpath("hyperparams", f"{algo}.yml")


def read_yaml(path: str | os.PathLike[str] | Traversable, what: str = "YAML file") -> Any:
    """Read and parse a YAML file, with errors that name the file on one line.

    Args:
        path: The file (a path, or a package resource from :mod:`importlib.resources`).
        what: What the file holds, for the messages (e.g. ``hyperparameters file``).

    Returns:
        The parsed content (plain values; an empty file gives None).

    Raises:
        FileNotFoundError: If the file does not exist.
        ValueError: If it cannot be read, is not UTF-8 text (e.g. a binary file) or is not
            valid YAML.
    """
    if isinstance(path, (str, os.PathLike)):
        path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such {what}") from None
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{path}: the {what} is not UTF-8 text (byte {exc.start}: {data[exc.start]:#04x});"
            " is it a binary file?"
        ) from None
    try:
        return yaml_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: the {what} is not valid YAML: {_yaml_problem(exc)}") from None


def check_device(device: str) -> str:
    """Check a torch device name as SB3 takes it (``auto``, ``cpu``, ``cuda``, ``cuda:1``, ...).

    A CUDA device on a machine without CUDA is accepted: SB3 then falls back to the CPU.

    Returns:
        ``device`` unchanged.

    Raises:
        ValueError: If torch does not know the device, or the CUDA index does not exist.
    """
    if device == "auto":
        return device
    try:
        parsed = torch.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(
            f"--device: unknown torch device {device!r}; valid: auto, cpu, cuda, cuda:<index>"
        ) from None
    if parsed.type == "cuda" and parsed.index is not None and torch.cuda.is_available():
        count = torch.cuda.device_count()
        if parsed.index >= count:
            raise ValueError(
                f"--device: {device!r} does not exist; this machine has {count} GPU(s)"
            )
    return device


@dataclass
class TrainArgs:
    """Arguments of one training run.

    :mod:`policies.sb3.cli` builds the command line of ``train.py`` / ``rs-gym-train`` from
    these fields: one option per field, ``--<name>`` with dashes (``metadata["flag"]``
    where it differs), its help the field's line below; a ``bool`` is a switch,
    a ``list`` takes one or more values, a ``dict`` one or more ``KEY=VALUE``.

    Attributes:
        algo: Algorithm: ``ppo``, ``sac``, ``td3`` or ``dqn`` (a discrete action space:
            ``rs_gym/intersection-dense-v1``, ``dense-v1``, or a stock highway-env env).
        extractor: Features extractor of the policy: ``mlp`` (SB3's default, the rows
            flattened) or ``attention`` (:class:`policies.sb3.attention.EgoAttentionExtractor`:
            ego-attention over the rows, rows with presence 0 masked; the env's observation
            stays 2-D, ``observation_flatten=False``; its settings via ``--hp
            "policy_kwargs={features_extractor_kwargs: {embed_dim: 64, heads: 2}}"``).
        env: Short env name (``intersection``, ``following``, ``dense``), an rs-gym id, or
            a stock highway-env id (``intersection-v0``, ...: :data:`STOCK_ENV_IDS`, with
            the env's own default config; no ``--scenario`` or ``--randomize``;
            ``--shadowing`` wraps it with :func:`envs.stock.wrap`).
        scenarios: Scenario names (on ``dense``: ego routes, straight/left/right); several
            (or ``all``) make a mixture drawn per episode; empty: the env's default scenario.
        randomize: Perturb the scenario's starts and speeds every episode.
        shadowing: Wrap the env with :class:`rs_gym.wrappers.RiskShadowingObservation`.
        blank: With ``shadowing``, the rows it blanks: ``filtered`` (every agent the filter
            drops), ``out_of_reach`` (a reach-only filter: shadowed agents stay visible) or
            ``random`` (the matched random mask: as many rows, drawn at random).
        shadowing_config: Overrides of :class:`rs_gym.ShadowingConfig` fields (with
            ``shadowing``); the run folder stores the complete config.
        env_options: Env config keys of the run's envs, e.g. ``flow_rate=light`` on the dense
            envs (not the scenario key nor ``randomize``: use ``--scenario``, ``--randomize``);
            stored with the observation settings in ``args.yml``'s ``env_config``, which the
            evaluation applies too (the run is evaluated on the env it trained on).
        ego_hypotheses: With ``shadowing``: the ego's own hypotheses, for a policy the
            filter cannot predict: on an rs-gym env the wrapper's sound default
            (``ego_behaviour="auto"``: the bounds of the env's action space), on a stock env
            :func:`envs.stock.wrap`'s speed and lane-change hypotheses; off: the ego at
            constant speed on its path (the paper's ego), as runs saved before this option
            (stock runs whose ``args.yml`` has no such key; rs-gym runs whose stored filter
            config has no behaviour model, :func:`filter_config`).
        timesteps: Total environment steps of the run (on resume: the new total).
        seed: Seed of the model, the training envs (``seed + rank``) and nothing else.
        n_envs: Parallel training envs (``SubprocVecEnv`` when > 1).
        device: Torch device of the model (``cpu``, ``cuda``, ``auto``).
        hp: Hyperparameter overrides on top of the YAML file (plain values).
        hyperparams_file: YAML file of the hyperparameters (default: the shipped
            ``policies/sb3/hyperparams/<algo>.yml``).
        runs_dir: Folder under which the run folder is created.
        eval_freq: Environment steps between two evaluations (0: none).
        eval_episodes: Episodes per evaluation (fixed seeds, deterministic actions).
        checkpoint_freq: Environment steps between two checkpoints (0: none).
        torch_threads: ``torch.set_num_threads`` (1 is fastest for small MLPs on CPU).
        progress_bar: Show a progress bar.
        verbose: Verbosity of stable-baselines3 (0, 1, 2).
    """

    algo: str = field(default="ppo", metadata={"choices": tuple(ALGOS)})
    extractor: str = field(default="mlp", metadata={"choices": EXTRACTORS})
    env: str = "intersection"
    scenarios: list[str] = field(default_factory=list, metadata={"flag": "--scenario"})
    randomize: bool = False
    shadowing: bool = False
    blank: str = field(default="filtered", metadata={"choices": BLANK_MODES})
    shadowing_config: dict[str, Any] = field(default_factory=dict)
    env_options: dict[str, Any] = field(default_factory=dict)
    ego_hypotheses: bool = True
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
        if self.extractor not in EXTRACTORS:
            raise ValueError(
                f"unknown extractor {self.extractor!r}; valid: {', '.join(EXTRACTORS)}"
            )
        for name in ("timesteps", "n_envs", "eval_episodes", "torch_threads"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if int(self.n_envs) > MAX_N_ENVS:
            raise ValueError(
                f"n_envs must be <= {MAX_N_ENVS} (one process per env), got {self.n_envs!r};"
                f" this machine has {os.cpu_count()} cores: use at most that many"
            )
        for name in ("eval_freq", "checkpoint_freq"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if self.blank not in BLANK_MODES:
            raise ValueError(f"unknown blank {self.blank!r}; valid: {', '.join(BLANK_MODES)}")
        if self.blank != "filtered" and not self.shadowing:
            raise ValueError(f"--blank {self.blank} needs --shadowing (it selects its rows)")
        filter_config(self.shadowing_config)  # raises on unknown fields and bad values
        for key in ("scenario", "ego_route", "randomize"):
            if key in self.env_options:
                flag = "--randomize" if key == "randomize" else "--scenario"
                raise ValueError(f"--env-options: set {key} with {flag}, not as an env option")
        check_device(self.device)

    def as_dict(self) -> dict[str, Any]:
        """Return the arguments as plain values (for ``args.yml``)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> TrainArgs:
        """Rebuild the arguments from :meth:`as_dict` (other keys are ignored)."""
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in values.items() if k in names})


def filter_config(fields: Mapping[str, Any] | None = None) -> ShadowingConfig:
    """Return the wrapper's filter settings of an rs-gym run from its plain fields.

    ``fields`` override :func:`rs_gym.wrappers.sound_config` (the wrapper's sound default);
    a ``behaviour`` given as a mapping (how ``args.yml`` stores the resolved config, with
    ``dataclasses.asdict``) is rebuilt as a :class:`rs_gym.behaviour.BehaviourModel`.

    Raises:
        ValueError: On an unknown field or a bad value (naming it).
    """
    values = dict(fields or {})
    known = [f.name for f in dataclasses.fields(ShadowingConfig)]
    for key in values:
        if key not in known:
            raise ValueError(f"unknown ShadowingConfig field {key!r}; valid: {', '.join(known)}")
    if isinstance(values.get("behaviour"), Mapping):
        try:
            values["behaviour"] = BehaviourModel(**values["behaviour"])
        except TypeError as exc:
            raise ValueError(f"shadowing_config.behaviour: {exc}") from None
    return dataclasses.replace(sound_config(), **values)


def is_stock_env(env_id: str) -> bool:
    """Whether ``env_id`` is a stock highway-env id that train.py takes (:data:`STOCK_ENV_IDS`).

    Examples:
        >>> is_stock_env("intersection-v0"), is_stock_env("rs_gym/intersection-v0")
        (True, False)
    """
    return env_id in STOCK_ENV_IDS


def resolve_env_id(env: str) -> str:
    """Return the gymnasium id of a short env name or id (rs-gym or stock highway-env).

    Raises:
        ValueError: If the env is neither an rs-gym env nor one of :data:`STOCK_ENV_IDS`
            (the message lists the valid ones).
    """
    env_id = SHORT_NAMES.get(env, env)
    if env_id not in ENV_IDS and not is_stock_env(env_id):
        raise ValueError(
            f"unknown env {env!r}; valid: {', '.join(SHORT_NAMES)}, {', '.join(ENV_IDS)}"
            f" or a stock highway-env id: {', '.join(STOCK_ENV_IDS)}"
        )
    return env_id


def stock_shadowing_config(overrides: Mapping[str, Any] | None = None) -> ShadowingConfig:
    """Return the filter settings of a stock-env run: :data:`envs.stock.STOCK_CONFIG` + overrides.

    A stock env is filtered as :func:`envs.stock.wrap` filters it by default: with the stock
    behaviour model (:data:`envs.stock.STOCK_BEHAVIOUR`), which is not a plain value and is
    therefore not overridable from the command line; the other fields are.

    Args:
        overrides: :class:`rs_gym.ShadowingConfig` fields (``--shadowing-config``); a
            ``behaviour`` key of None (a saved run's complete config) is ignored.

    Raises:
        ValueError: On an unknown field, a bad value, or a ``behaviour`` other than None.
    """
    from envs.stock import STOCK_CONFIG

    values = dict(overrides or {})
    if values.pop("behaviour", None) is not None:
        raise ValueError(
            "--shadowing-config behaviour: a stock env's filter uses envs.stock.STOCK_BEHAVIOUR"
            " (not settable from the command line)"
        )
    fields = [f.name for f in dataclasses.fields(ShadowingConfig) if f.name != "behaviour"]
    for key in values:
        if key not in fields:
            raise ValueError(f"unknown ShadowingConfig field {key!r}; valid: {', '.join(fields)}")
    return dataclasses.replace(STOCK_CONFIG, **values)


def stock_ego_options(ego_hypotheses: bool) -> dict[str, Any]:
    """Return the :func:`envs.stock.wrap` keywords of a stock run's ``ego_hypotheses``.

    On: none (``wrap``'s defaults, the ego's speed, lane-change and steering hypotheses); off:
    the ego at constant speed on its one path.

    Examples:
        >>> stock_ego_options(False)
        {'ego_behaviour': None, 'ego_lane_changes': False, 'ego_steering': False}
    """
    if ego_hypotheses:
        return {}
    return {"ego_behaviour": None, "ego_lane_changes": False, "ego_steering": False}


def check_stock_options(args: TrainArgs) -> None:
    """Reject the options a stock highway-env env does not have (``args.env`` resolved).

    Raises:
        ValueError: On ``--scenario``, ``--randomize`` or ``--blank out_of_reach`` with a
            stock env, or bad ``--shadowing-config`` fields (:func:`stock_shadowing_config`).
    """
    if not is_stock_env(args.env):
        return
    if args.scenarios:
        raise ValueError(
            f"--scenario: the stock env {args.env} has no scenarios (its traffic comes from the"
            " reset seed); leave --scenario out"
        )
    if args.randomize:
        raise ValueError(
            f"--randomize: the stock env {args.env} draws its traffic from the reset seed"
            " already; leave --randomize out"
        )
    if args.blank != "filtered":
        raise ValueError(
            f"--blank {args.blank}: a stock env's wrapper (envs.stock.wrap) blanks every"
            " filtered vehicle; only --blank filtered applies"
        )
    stock_shadowing_config(args.shadowing_config)


def env_class(env_id: str) -> type[RouteEnv]:
    """Return the environment class registered under ``env_id`` (without building an env)."""
    # gymnasium types the loaded entry point as an env-creating callable; an rs-gym id's entry
    # point (rs_gym.registration.ENV_IDS) is a RouteEnv subclass.
    return load_env_creator(str(gym.spec(env_id).entry_point))  # type: ignore[return-value]


def resolve_scenarios(env_id: str, names: Sequence[str]) -> list[str]:
    """Check scenario names (``all`` = the paper's; none = the env's default scenario).

    A stock highway-env env (:func:`is_stock_env`) has none: it returns ``[]``.

    A scenario name is the value of the env's :func:`scenario_key`: for the dense
    intersection (``rs_gym/intersection-dense-v0``) an ego route, ``straight``, ``left`` or
    ``right``; none gives its default route.

    ``all`` means the env's paper scenarios (``PAPER_SCENARIOS`` where the env has them: the
    crowded intersection scenes have other agent counts, so they cannot share one policy with
    them; name them explicitly), else every scenario: on the dense intersection every ego route
    (its observation has ``observation_count`` rows whatever the route, so they mix).

    Raises:
        ValueError: On an unknown name (the message lists the valid ones), or scenarios whose
            observation shapes differ (they cannot share one policy).
    """
    if is_stock_env(env_id):
        if names:
            raise ValueError(
                f"--scenario: the stock env {env_id} has no scenarios; leave --scenario out"
            )
        return []
    cls = env_class(env_id)
    valid = dict(cls.SCENARIOS)
    if not names:
        return [str(cls.default_config()[scenario_key(env_id)])]
    every = dict(getattr(cls, "PAPER_SCENARIOS", valid))
    resolved = list(every) if list(names) == ["all"] else list(dict.fromkeys(names))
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
    if algo in _ACTION_NOISE_ALGOS:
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


class _Bad(ValueError):
    """A value that breaks a rule; the message says what the rule expects."""


def _integer(minimum: int) -> Callable[[Any], Any]:
    """An integer >= ``minimum`` (an integral float such as ``1e6`` becomes an int)."""

    def check(value: Any) -> Any:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise _Bad(f"an integer >= {minimum}")
        return value

    return check


def _number(
    low: float | None = None, high: float | None = None, *, open_low: bool = False
) -> Callable[[Any], Any]:
    """A (finite) number in ``[low, high]`` (``(low, high]`` with ``open_low``)."""
    bounds = []
    if low is not None:
        bounds.append(f"{'>' if open_low else '>='} {low:g}")
    if high is not None:
        bounds.append(f"<= {high:g}")
    rule = "a number" + (f" {' and '.join(bounds)}" if bounds else "")

    def check(value: Any) -> Any:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Bad(rule)
        if not math.isfinite(value):
            raise _Bad(f"a finite number{rule[8:]}")
        if low is not None and (value <= low if open_low else value < low):
            raise _Bad(rule)
        if high is not None and value > high:
            raise _Bad(rule)
        return value

    return check


def _boolean(value: Any) -> Any:
    if not isinstance(value, bool):
        raise _Bad("true or false")
    return value


def _optional(check: Callable[[Any], Any]) -> Callable[[Any], Any]:
    def optional(value: Any) -> Any:
        if value is None:
            return None
        try:
            return check(value)
        except _Bad as exc:
            raise _Bad(f"null or {exc}") from None

    return optional


def _auto_or(check: Callable[[Any], Any], prefix: bool = False) -> Callable[[Any], Any]:
    """``auto`` (or ``auto_<number>`` with ``prefix``, SAC's ent_coef) or ``check``."""

    def auto_or(value: Any) -> Any:
        if value == "auto":
            return value
        if prefix and isinstance(value, str) and value.startswith("auto_"):
            try:
                if float(value[5:]) > 0:
                    return value
            except ValueError:
                pass
        try:
            return check(value)
        except _Bad as exc:
            extra = ", 'auto_<initial value>'" if prefix else ""
            raise _Bad(f"'auto'{extra} or {exc}") from None

    return auto_or


def _mapping(value: Any) -> Any:
    if value is not None and not isinstance(value, Mapping):
        raise _Bad("a mapping such as {key: value} (or null)")
    return value


def _train_freq(value: Any) -> Any:
    rule = "an integer >= 1 or [<integer >= 1>, step|episode]"
    if isinstance(value, list):
        if len(value) != 2 or value[1] not in ("step", "episode"):
            raise _Bad(rule)
        try:
            return [_integer(1)(value[0]), value[1]]
        except _Bad:
            raise _Bad(rule) from None
    try:
        return _integer(1)(value)
    except _Bad:
        raise _Bad(rule) from None


def _net_arch(value: Any) -> Any:
    rule = "a list of layer sizes (integers >= 1) or a mapping of such lists (pi, vf, qf)"
    layers = _integer(1)
    try:
        if isinstance(value, list):
            return [layers(size) for size in value]
        if isinstance(value, Mapping):
            return {key: [layers(size) for size in sizes] for key, sizes in value.items()}
    except (_Bad, TypeError):
        raise _Bad(rule) from None
    raise _Bad(rule)


def _activation(value: Any) -> Any:
    if value not in _ACTIVATIONS:
        raise _Bad(f"one of {', '.join(_ACTIVATIONS)}")
    return value


# The rule of every hyperparameter that has one (all others: only plain values); the model's
# constructor checks the rest (e.g. PPO's batch_size > 1 with normalize_advantage).
_RULES: dict[str, Callable[[Any], Any]] = {
    "learning_rate": _number(0, open_low=True),
    "n_steps": _integer(1),
    "batch_size": _integer(1),
    "n_epochs": _integer(1),
    "gamma": _number(0, 1),
    "gae_lambda": _number(0, 1),
    "clip_range": _number(0, open_low=True),
    "clip_range_vf": _optional(_number(0, open_low=True)),
    "normalize_advantage": _boolean,
    "ent_coef": _number(0),
    "vf_coef": _number(0),
    "max_grad_norm": _number(0, open_low=True),
    "use_sde": _boolean,
    "sde_sample_freq": _integer(-1),
    "target_kl": _optional(_number(0, open_low=True)),
    "stats_window_size": _integer(1),
    "buffer_size": _integer(1),
    "learning_starts": _integer(0),
    "tau": _number(0, 1),
    "train_freq": _train_freq,
    "gradient_steps": _integer(-1),
    "optimize_memory_usage": _boolean,
    "target_update_interval": _integer(1),
    "target_entropy": _auto_or(_number()),
    "use_sde_at_warmup": _boolean,
    "policy_delay": _integer(1),
    "target_policy_noise": _number(0),
    "target_noise_clip": _number(0),
    "action_noise_std": _optional(_number(0)),
    "exploration_fraction": _number(0, 1),
    "exploration_initial_eps": _number(0, 1),
    "exploration_final_eps": _number(0, 1),
    "policy_kwargs": _mapping,
    "rollout_buffer_kwargs": _mapping,
    "replay_buffer_kwargs": _mapping,
}
_OFF_POLICY_RULES: dict[str, Callable[[Any], Any]] = {"ent_coef": _auto_or(_number(0), True)}
_POLICY_KWARGS_RULES: dict[str, Callable[[Any], Any]] = {
    "net_arch": _net_arch,
    "activation_fn": _activation,
    "ortho_init": _boolean,
    "use_sde": _boolean,
    "log_std_init": _number(),
    "full_std": _boolean,
    "use_expln": _boolean,
    "squash_output": _boolean,
    "share_features_extractor": _boolean,
    "normalize_images": _boolean,
    "clip_mean": _number(0, open_low=True),
    "n_critics": _integer(1),
    "cvar_alpha": _number(0, 1, open_low=True),  # qrdqn-cvar: the worst share ranked by
    "features_extractor_kwargs": _mapping,
}


def _apply_rule(where: str, key: str, rule: Callable[[Any], Any], value: Any) -> Any:
    try:
        return rule(value)
    except _Bad as exc:
        raise ValueError(f"{where}: hyperparameter {key!r} must be {exc}, got {value!r}") from None


def constructor_parameters(cls: type) -> dict[str, inspect.Parameter]:
    """Return the named parameters of ``cls.__init__``, through ``**kwargs`` to its bases.

    A subclass that adds one keyword and passes ``*args, **kwargs`` on (e.g.
    :class:`policies.sb3.risk_averse.CVaRQRDQNPolicy`) takes its base's parameters too.
    """
    result: dict[str, inspect.Parameter] = {}
    for klass in cls.__mro__:
        if "__init__" not in vars(klass):
            continue
        parameters = inspect.signature(vars(klass)["__init__"]).parameters
        for name, parameter in parameters.items():
            if parameter.kind not in (parameter.VAR_POSITIONAL, parameter.VAR_KEYWORD):
                result.setdefault(name, parameter)
        if not any(p.kind is p.VAR_KEYWORD for p in parameters.values()):
            break
    return result


def _check_policy_kwargs(where: str, algo: str, policy: Any, kwargs: Mapping[str, Any]) -> dict:
    classes = ALGOS[algo].policy_aliases
    policy_class = classes.get(policy, classes["MlpPolicy"]) if isinstance(policy, str) else None
    if policy_class is None:
        return dict(kwargs)
    skip = {"self", "observation_space", "action_space", "lr_schedule"}
    valid = sorted(set(constructor_parameters(policy_class)) - skip)
    result = {}
    for key, value in kwargs.items():
        if key not in valid:
            raise ValueError(
                f"{where}: unknown policy_kwargs key {key!r} for the {algo} {policy};"
                f" valid: {', '.join(valid)}"
            )
        rule = _POLICY_KWARGS_RULES.get(key)
        result[key] = (
            value if rule is None else _apply_rule(where, f"policy_kwargs.{key}", rule, value)
        )
    return result


def _check_keys(
    where: str, params: Mapping[str, Any], algo: str, policy: Any = "MlpPolicy"
) -> dict[str, Any]:
    """Check the keys and values of one section; return it with integral floats as ints."""
    valid = hyperparams_keys(algo)
    result: dict[str, Any] = {}
    for key, value in params.items():
        if key not in valid:
            raise ValueError(
                f"{where}: unknown hyperparameter {key!r} for {algo}; valid: {', '.join(valid)}"
            )
        _check_plain(f"{where}: {key}", value)
        rule = (_OFF_POLICY_RULES if algo != "ppo" else {}).get(key, _RULES.get(key))
        if key == "policy":
            aliases = list(ALGOS[algo].policy_aliases)
            if value not in aliases:
                raise ValueError(
                    f"{where}: 'policy' must be one of {', '.join(aliases)}, got {value!r}"
                )
        elif rule is not None:
            value = _apply_rule(where, key, rule, value)
        if key == "policy_kwargs" and value:
            value = _check_policy_kwargs(where, algo, params.get("policy", policy), value)
        result[key] = value
    return result


def load_hyperparams(
    algo: str,
    env_id: str,
    path: str | os.PathLike[str] | Traversable | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Return the resolved hyperparameters of ``algo`` on ``env_id``.

    Args:
        algo: ``ppo``, ``sac``, ``td3`` or ``dqn``.
        env_id: Gymnasium id; its section (if any) updates the ``default`` section.
        path: YAML file (default :func:`default_hyperparams_file`, the shipped one).
        overrides: Values that update the file's (e.g. from ``--hp``; messages call them
            ``--hp``).

    Returns:
        The hyperparameters, plain values, keys sorted (integral floats of integer
        hyperparameters, e.g. ``buffer_size: 1e6``, as ints).

    Raises:
        FileNotFoundError: If the file does not exist.
        ValueError: If the file is not UTF-8 YAML, has no ``default`` section, a section
            that is not a registered env id, an unknown key (the message names it and lists
            the valid ones), a value that is not plain YAML or that breaks the key's rule
            (type and range: ``n_steps`` an integer >= 1, ``learning_rate`` a number > 0,
            ``policy_kwargs`` a mapping of the policy's arguments, ...); every message names
            the file and section (or ``--hp``) and the key, on one line.
    """
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; valid: {', '.join(ALGOS)}")
    if path is None:
        path = default_hyperparams_file(algo)
    elif isinstance(path, (str, os.PathLike)):
        path = Path(path)
    sections = read_yaml(path, "hyperparameters file") or {}
    if not isinstance(sections, Mapping) or "default" not in sections:
        raise ValueError(f"{path}: needs a 'default:' section, keyed like rl-baselines3-zoo")
    checked: dict[str, dict[str, Any]] = {}
    default = sections["default"]
    policy = default.get("policy", "MlpPolicy") if isinstance(default, Mapping) else None
    for name, section in sections.items():
        if name != "default" and name not in ENV_IDS and not is_stock_env(name):
            raise ValueError(
                f"{path}: unknown section {name!r}; valid: default, {', '.join(ENV_IDS)},"
                f" {', '.join(STOCK_ENV_IDS)}"
            )
        if not isinstance(section, Mapping):
            raise ValueError(f"{path}: section {name!r} must be a mapping, got {section!r}")
        checked[name] = _check_keys(f"{path} [{name}]", section, algo, policy)
    params = {**checked["default"], **checked.get(env_id, {})}
    params.update(_check_keys("--hp", dict(overrides or {}), algo, params.get("policy", policy)))
    if "policy" not in params:
        raise ValueError(f"{path}: 'policy' is missing (e.g. policy: MlpPolicy)")
    return dict(sorted(params.items()))


def parse_assignments(items: Iterable[str], what: str = "--hp") -> dict[str, Any]:
    """Parse ``key=value`` strings, each value a plain YAML scalar or flow collection.

    Examples:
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
            raise ValueError(
                f"{what}: the value of {key.strip()!r} is not valid YAML"
                f" ({_yaml_problem(exc)}): {text!r}"
            ) from None
    return result


def algorithm_kwargs(
    algo: str, params: Mapping[str, Any], action_dim: int, extractor: str = "mlp"
) -> dict[str, Any]:
    """Turn resolved plain hyperparameters into constructor keyword arguments.

    ``policy_kwargs.activation_fn`` names a torch activation (``tanh``, ``relu``, ``elu``,
    ``leaky_relu``); ``train_freq: [4, episode]`` becomes a tuple; ``action_noise_std``
    becomes a :class:`~stable_baselines3.common.noise.NormalActionNoise`; ``extractor``
    ``attention`` sets ``policy_kwargs.features_extractor_class`` to
    :class:`policies.sb3.attention.EgoAttentionExtractor` (its arguments:
    ``policy_kwargs.features_extractor_kwargs``).

    Raises:
        ValueError: On an unknown activation name or extractor.
    """
    kwargs = dict(params)
    policy_kwargs = dict(kwargs.get("policy_kwargs") or {})
    if extractor == "attention":
        policy_kwargs["features_extractor_class"] = EgoAttentionExtractor
    elif extractor != "mlp":
        raise ValueError(f"unknown extractor {extractor!r}; valid: {', '.join(EXTRACTORS)}")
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
