"""Training sweeps on Ray Tune: a grid of training runs, then one evaluation of them all.

``train.py --sweep SWEEP.yml`` (``rs-gym-train --sweep``) runs every combination of a grid
over the :class:`~policies.sb3.config.TrainArgs` fields (algorithm, env, scenarios,
shadowing, seed, hyperparameters, ...) as one Ray Tune trial, on a local Ray instance or the
cluster of ``--ray-address``. Ray is an optional extra (``pip install -e ".[ray]"``); it is
imported only when a sweep runs.

The sweep file (every key optional but ``param_space``; unknown keys are refused)::

    name: shadowing-ppo          # the sweep folder <storage_path>/<name> (default: file stem)
    storage_path: runs/sweeps    # (default; relative to the working directory)
    param_space:                 # TrainArgs fields; {grid_search: [...]} at any depth
      env: intersection
      scenarios: truck_obstruction        # a name or a list
      randomize: true
      shadowing: {grid_search: [false, true]}
      seed: {grid_search: [0, 1, 2]}
      timesteps: 100000
      hp:
        learning_rate: {grid_search: [3.0e-4, 1.0e-4]}
    resources_per_trial: {cpu: 1}  # Ray resources of one trial (tune.with_resources)
    max_concurrent_trials: 0       # 0: as many as the resources allow
    max_failures: 0                # restarts of a failed trial (tune.FailureConfig)
    evaluate:                      # the final evaluation, the same episodes for every trial
      episodes: 10                 # per scenario
      seed: 0                      # seeds seed .. seed + episodes - 1
      randomize: true
      others_yield: false
      scenarios: null              # default: per env, every scenario its trials trained on
      policies: [risk-maps]        # hand-written references run on the same episodes

``{grid_search: [...]}`` is Ray Tune's own search-space form (``tune.grid_search``); the
trials are the cartesian product of every such list (no other search algorithm: the seeds
are a grid axis like any other). Command-line options of ``train.py`` given with
``--sweep`` (e.g. ``--timesteps 256``) replace the file's value for every trial.

The sweep folder ``<storage_path>/<name>/`` is Ray Tune's experiment folder (its
``tuner.pkl``, experiment state, one result folder per trial) plus:

- ``sweep.yml``: the sweep as run (file and command-line options), checked on a rerun;
- ``runs/<trial id>/<run folder>/``: each trial's usual run folder
  (:mod:`policies.sb3.training`), what ``rs-gym-evaluate --policies sb3:RUN`` takes;
- ``evaluation/``: ``episodes.csv``, ``summary.*``, ``false_filters.csv`` of the final
  evaluation (:mod:`policies.evaluation`), every trial's final model on the same episodes;
- ``results.csv`` and ``results.md``: one row per trial and scenario, the grid values, the
  run folder, the last periodic evaluation of training and the final evaluation's metrics.

Interruption and resuming, Ray Tune's ``Tuner.can_restore`` / ``Tuner.restore`` convention:
SIGINT (Ctrl-C) or SIGTERM stops the sweep (Tune saves its state; exit 130 / 143); running
the same command again restores it: finished trials are kept, unfinished and failed ones
are started again, and a trial whose run folder exists continues it from its newest model
or checkpoint (:func:`policies.sb3.training.resume`; ``checkpoint_freq`` sets how much a
kill can lose), then the evaluation runs. A changed sweep file is refused for an existing
sweep folder (another ``name`` starts a new sweep).

Restoring is trusted: Tune's ``tuner.pkl`` and experiment state are pickles (code when
loaded), so a rerun in an existing sweep folder needs ``--trust-run``
(``run_sweep(..., trust_run=True)``), as for a folder from someone else. A sweep whose state
cannot be restored (a damaged or missing ``experiment_state-*.json``, results but no state)
stops with an error instead of starting again, and the results are written only when every
trial of the grid is there (``results.csv``/``results.md`` through temporary files).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import itertools
import json
import math
import shutil
import signal
import sys
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import IO, Any

import yaml

from policies.sb3.config import (
    TrainArgs,
    env_class,
    is_stock_env,
    load_hyperparams,
    read_yaml,
    resolve_env_id,
    resolve_scenarios,
)
from policies.sb3.stopping import StopRequest
from policies.sb3.training import latest_model, resume, train
from policies.sb3.trust import TRUST_FLAG, UntrustedContent

__all__ = [
    "EVALUATE_KEYS",
    "SWEEP_KEYS",
    "Sweep",
    "SweepEvaluation",
    "SweepResult",
    "expand_grid",
    "load_sweep",
    "run_sweep",
    "train_trial",
    "trial",
]

#: The top-level keys of a sweep file.
SWEEP_KEYS = (
    "name",
    "storage_path",
    "param_space",
    "resources_per_trial",
    "max_concurrent_trials",
    "max_failures",
    "evaluate",
)
#: The keys of its ``evaluate`` section.
EVALUATE_KEYS = ("episodes", "seed", "randomize", "others_yield", "scenarios", "policies")
# TrainArgs fields that the sweep sets itself.
_SWEEP_SET = {"runs_dir"}
GRID = "grid_search"
#: The most trials one sweep file may expand to. A grid is a cartesian product, so a few long
#: axes can ask for a number of trials that no cluster would finish and that takes minutes
#: merely to check; above this the file is refused before anything is built (split the grid
#: over several sweep files, or shorten its axes).
MAX_TRIALS = 10_000


@dataclass
class SweepEvaluation:
    """The final evaluation of a sweep (the ``evaluate`` section).

    Attributes:
        episodes: Episodes per scenario (and trial / reference policy).
        seed: Seed of the first episode.
        randomize: Perturb starts and speeds (from the seed).
        others_yield: The scripted agents react to the ego too.
        scenarios: The scenarios (None: per env, those its trials trained on).
        policies: Hand-written reference policies run on the same episodes.
    """

    episodes: int = 10
    seed: int = 0
    randomize: bool = True
    others_yield: bool = False
    scenarios: list[str] | None = None
    policies: list[str] = field(default_factory=list)


@dataclass
class Sweep:
    """A checked sweep file (see the module docstring).

    Attributes:
        name: The sweep's name (Tune's experiment name).
        storage_path: The folder holding the sweep folder (absolute).
        param_space: Tune's param space: TrainArgs values, ``{"grid_search": [...]}`` axes.
        variants: Every trial's TrainArgs values, grid resolved (for checks and counting).
        grid_keys: The dotted names of the grid axes (``seed``, ``hp.learning_rate``).
        resources_per_trial: Ray resources of one trial.
        max_concurrent_trials: At most this many trials at once (0: no limit).
        max_failures: Restarts of a failed trial.
        evaluation: The final evaluation.
        source: The sweep as run (plain values: ``sweep.yml``).
    """

    name: str
    storage_path: Path
    param_space: dict[str, Any]
    variants: list[dict[str, Any]]
    grid_keys: list[str]
    resources_per_trial: dict[str, float]
    max_concurrent_trials: int
    max_failures: int
    evaluation: SweepEvaluation
    source: dict[str, Any]

    @property
    def folder(self) -> Path:
        """The sweep folder, ``<storage_path>/<name>``."""
        return self.storage_path / self.name


def _is_grid(value: Any) -> bool:
    return isinstance(value, Mapping) and GRID in value


def expand_grid(space: Mapping[str, Any]) -> tuple[list[dict[str, Any]], list[str]]:
    """Resolve every ``{"grid_search": [...]}`` of a param space into its combinations.

    Examples:
        >>> variants, keys = expand_grid({"seed": {"grid_search": [0, 1]}, "hp": {"gamma": 0.9}})
        >>> variants, keys
        ([{'seed': 0, 'hp': {'gamma': 0.9}}, {'seed': 1, 'hp': {'gamma': 0.9}}], ['seed'])

    Args:
        space: The param space (nested mappings).

    Returns:
        The combinations (cartesian product, the first axis slowest) and the dotted names
        of the axes.

    Raises:
        ValueError: On a ``grid_search`` that is not a non-empty list, or has other keys, or
            on a grid of more than :data:`MAX_TRIALS` combinations (counted before any is
            built).
    """
    axes: list[tuple[tuple[str, ...], list[Any]]] = []

    def walk(node: Mapping[str, Any], where: tuple[str, ...]) -> None:
        for key, value in node.items():
            path = (*where, str(key))
            if _is_grid(value):
                name = ".".join(path)
                if set(value) != {GRID}:
                    raise ValueError(f"param_space.{name}: a grid is {{grid_search: [...]}} alone")
                if not isinstance(value[GRID], list) or not value[GRID]:
                    raise ValueError(f"param_space.{name}: grid_search needs a non-empty list")
                axes.append((path, value[GRID]))
            elif isinstance(value, Mapping):
                walk(value, path)

    walk(space, ())
    count = math.prod(len(values) for _, values in axes)
    if count > MAX_TRIALS:
        sizes = " x ".join(f"{'.'.join(path)} ({len(values)})" for path, values in axes)
        raise ValueError(
            f"param_space: the grid has {count:,} trials ({sizes}), more than the"
            f" {MAX_TRIALS:,} a sweep takes; split it over several sweep files or shorten"
            " its axes"
        )
    variants = []
    for combination in itertools.product(*(values for _, values in axes)):
        variant = _plain_copy(space)
        for (path, _), value in zip(axes, combination, strict=True):
            node = variant
            for key in path[:-1]:
                node = node[key]
            node[path[-1]] = value
        variants.append(variant)
    return variants, [".".join(path) for path, _ in axes]


def _plain_copy(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _plain_copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain_copy(v) for v in value]
    return value


def _train_args(values: Mapping[str, Any], runs_dir: str | None = None) -> TrainArgs:
    """Build one trial's TrainArgs (``scenarios`` may be one name; no progress bar by default)."""
    values = {"progress_bar": False, **values}
    if isinstance(values.get("scenarios"), str):
        values["scenarios"] = [values["scenarios"]]
    if runs_dir is not None:
        values["runs_dir"] = runs_dir
    if int(values.get("seed", 0)) < 0:
        raise ValueError(f"seed must be >= 0 (a reset seed), got {values['seed']}")
    return TrainArgs(**values)


def _check_keys(where: str, given: Mapping[str, Any], valid: Sequence[str]) -> None:
    for key in given:
        if key not in valid:
            raise ValueError(f"{where}: unknown key {key!r}; valid: {', '.join(valid)}")


def _integer(where: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{where}: must be an integer >= {minimum}, got {value!r}")
    return value


def load_sweep(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Sweep:
    """Read and check a sweep file (see the module docstring); nothing runs yet.

    Every trial's arguments are checked as ``train.py`` checks a run's (env, scenarios,
    hyperparameters against the algorithm, ...), and the evaluation's scenarios against
    every trial's env, before any trial starts.

    Args:
        path: The sweep file (YAML).
        overrides: TrainArgs values given on the command line, for every trial.

    Returns:
        The sweep.

    Raises:
        FileNotFoundError: If the file (or a hyperparameters file it names) does not exist.
        ValueError: On anything else wrong, one line naming the file and the key.
    """
    path = Path(path)
    data = read_yaml(path, "sweep file")
    if not isinstance(data, Mapping):
        raise ValueError(f"{path}: a sweep file is a mapping with a param_space: section")
    _check_keys(str(path), data, SWEEP_KEYS)
    fields = [f.name for f in dataclasses.fields(TrainArgs) if f.name not in _SWEEP_SET]
    space = data.get("param_space")
    if not isinstance(space, Mapping) or not space:
        raise ValueError(f"{path}: param_space: must be a mapping of train.py's settings")
    for key in space:
        if key in _SWEEP_SET:
            raise ValueError(
                f"{path}: param_space.{key}: set by the sweep (runs go under the sweep folder)"
            )
    _check_keys(f"{path}: param_space", space, fields)
    space = _plain_copy(space)
    for key, value in (overrides or {}).items():
        if isinstance(value, Mapping) and isinstance(space.get(key), Mapping):
            targets = [(f"{key}.{k}", space[key], k, v) for k, v in value.items()]
        else:
            targets = [(key, space, key, value)]
        for name, node, item, given in targets:
            if _is_grid(node.get(item)):
                raise ValueError(
                    f"{path}: param_space.{name} is a grid; drop the command-line value for it"
                )
            node[item] = given
    if isinstance(space.get("hyperparams_file"), str):  # trials run in other folders
        space["hyperparams_file"] = str(Path(space["hyperparams_file"]).resolve())
    try:
        variants, grid_keys = expand_grid(space)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    for k, variant in enumerate(variants):
        label = ", ".join(f"{key}={_get(variant, key)!r}" for key in grid_keys) or "the only one"
        try:
            args = _train_args(variant)
            env_id = resolve_env_id(args.env)
            if is_stock_env(env_id):
                raise ValueError(
                    f"env {env_id}: a sweep evaluates on the rs-gym envs' scenarios; train a"
                    " stock highway-env env with train.py (without --sweep)"
                )
            resolve_scenarios(env_id, args.scenarios)
            load_hyperparams(args.algo, env_id, args.hyperparams_file, args.hp)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{path}: trial {k} ({label}): {_one_line(exc)}") from None
    resources = data.get("resources_per_trial", {"cpu": 1})
    if not isinstance(resources, Mapping) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0
        for v in resources.values()
    ):
        raise ValueError(
            f"{path}: resources_per_trial: a mapping like {{cpu: 1}}, got {resources!r}"
        )
    evaluation = _load_evaluation(path, data.get("evaluate") or {}, variants)
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise ValueError(f"{path}: name: a folder name, got {name!r}")
    storage = data.get("storage_path", "runs/sweeps")
    if not isinstance(storage, str) or not storage or "://" in storage:
        raise ValueError(
            f"{path}: storage_path: a folder (on a cluster, a shared filesystem mounted at the"
            f" same path on every node; not a URI), got {storage!r}"
        )
    source = {
        "name": name,
        "storage_path": storage,
        "param_space": space,
        "resources_per_trial": dict(resources),
        "max_concurrent_trials": data.get("max_concurrent_trials", 0),
        "max_failures": data.get("max_failures", 0),
        "evaluate": dataclasses.asdict(evaluation),
    }
    return Sweep(
        name=name,
        storage_path=Path(storage).resolve(),
        param_space=space,
        variants=variants,
        grid_keys=grid_keys,
        resources_per_trial={str(k): float(v) for k, v in resources.items()},
        max_concurrent_trials=_integer(
            f"{path}: max_concurrent_trials", source["max_concurrent_trials"], 0
        ),
        max_failures=_integer(f"{path}: max_failures", source["max_failures"], 0),
        evaluation=evaluation,
        source=source,
    )


def _load_evaluation(
    path: Path, section: Any, variants: Sequence[Mapping[str, Any]]
) -> SweepEvaluation:
    from policies.evaluation.rollout import POLICIES

    if not isinstance(section, Mapping):
        raise ValueError(f"{path}: evaluate: must be a mapping, got {section!r}")
    _check_keys(f"{path}: evaluate", section, EVALUATE_KEYS)
    values = dict(section)
    if isinstance(values.get("scenarios"), str):
        values["scenarios"] = [values["scenarios"]]
    evaluation = SweepEvaluation(**values)
    _integer(f"{path}: evaluate.episodes", evaluation.episodes, 1)
    _integer(f"{path}: evaluate.seed", evaluation.seed, 0)
    for key in ("randomize", "others_yield"):
        if not isinstance(getattr(evaluation, key), bool):
            raise ValueError(f"{path}: evaluate.{key}: true or false")
    if not isinstance(evaluation.policies, list) or any(
        p not in POLICIES for p in evaluation.policies
    ):
        raise ValueError(
            f"{path}: evaluate.policies: a list of {', '.join(POLICIES)};"
            f" got {evaluation.policies!r}"
        )
    if evaluation.scenarios is not None and not (
        isinstance(evaluation.scenarios, list) and evaluation.scenarios
    ):
        raise ValueError(f"{path}: evaluate.scenarios: a list of scenario names (or null)")
    for k, variant in enumerate(variants):
        args = _train_args(variant)
        env_id = resolve_env_id(args.env)
        trained = resolve_scenarios(env_id, args.scenarios)
        names = _evaluation_scenarios(evaluation, env_id, variants)
        cls = env_class(env_id)
        agents = {len(cls.SCENARIOS[s].agent_ids) for s in trained}
        for name in names:
            if name not in cls.SCENARIOS:
                raise ValueError(
                    f"{path}: evaluate.scenarios: {name!r} is not a scenario of trial {k}'s"
                    f" env {env_id}; valid: {', '.join(cls.SCENARIOS)}"
                )
            if {len(cls.SCENARIOS[name].agent_ids)} != agents:
                raise ValueError(
                    f"{path}: evaluate.scenarios: {name!r} has another number of agents than"
                    f" trial {k} trained with ({', '.join(trained)}): its model cannot run it"
                )
    return evaluation


def _evaluation_scenarios(
    evaluation: SweepEvaluation, env_id: str, variants: Sequence[Mapping[str, Any]]
) -> list[str]:
    """The evaluation's scenarios of ``env_id``: given, or those its trials trained on."""
    if evaluation.scenarios is not None:
        return list(evaluation.scenarios)
    names: dict[str, None] = {}
    for variant in variants:
        args = _train_args(variant)
        if resolve_env_id(args.env) == env_id:
            names.update(dict.fromkeys(resolve_scenarios(env_id, args.scenarios)))
    return list(names)


def _get(values: Mapping[str, Any], dotted: str) -> Any:
    node: Any = values
    for key in dotted.split("."):
        node = node.get(key) if isinstance(node, Mapping) else None
    return node


def _one_line(exc: BaseException) -> str:
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


# ---------------------------------------------------------------- the trial (a Ray worker)


# The columns of evaluations.csv reported to Tune (its ``eval/<column>`` metrics), in order.
_REPORTED = ("mean_reward", "goal_rate", "collision_rate", "rms_jerk", "time_to_goal")


def _last_evaluation(run_dir: Path) -> dict[str, float]:
    """The last periodic evaluation of a run (``evaluations.csv``), as ``eval/<column>``."""
    path = run_dir / "evaluations.csv"
    if not path.is_file():
        return {}
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        return {}
    result = {}
    for key in ("timesteps", *_REPORTED):
        with contextlib.suppress(KeyError, TypeError, ValueError):
            result[f"eval/{key}"] = float(rows[-1][key])
    return result


def train_trial(config: Mapping[str, Any], runs_dir: Path, trust_run: bool = False) -> Path:
    """Train a trial's run in ``runs_dir``, or continue the run already there.

    A run folder under ``runs_dir`` (a restored trial's) that holds a model or checkpoint
    is continued (:func:`~policies.sb3.training.resume`; a finished one is left as it is);
    one that saved nothing is removed and the run starts again.

    Args:
        config: The trial's TrainArgs values.
        runs_dir: The trial's folder of runs (one run folder in it).
        trust_run: The sweep folder is trusted (a restored sweep): a continued run loads its
            replay buffer (see :func:`policies.sb3.training.resume`).

    Returns:
        The run folder.
    """
    stop = StopRequest()
    existing = sorted(runs_dir.glob("*/args.yml"))
    if existing:
        run_dir = existing[-1].parent
        try:
            latest_model(run_dir)
        except FileNotFoundError:
            shutil.rmtree(run_dir)
        else:
            return resume(run_dir, stop=stop, trust_run=trust_run)
    return train(_train_args(config, str(runs_dir)), stop=stop)


def trial(config: dict[str, Any], runs_root: str, trust_run: bool = False) -> None:
    """One Ray Tune trial: :func:`train_trial`, then report the run folder and metrics.

    The run folder is ``<runs_root>/<trial id>/<run name>``; the report holds ``run_dir``
    and the run's last periodic evaluation (``eval/mean_reward``, ``eval/goal_rate``, ...).

    Args:
        config: The trial's TrainArgs values (Tune's resolved param space).
        runs_root: The sweep's ``runs`` folder (absolute).
        trust_run: The sweep folder is trusted (see :func:`train_trial`).
    """
    from ray import tune

    folder = Path(runs_root) / tune.get_context().get_trial_id()
    run_dir = train_trial(config, folder, trust_run)
    tune.report({"run_dir": str(run_dir), **_last_evaluation(run_dir)})


# ------------------------------------------------------------------ the driver


@contextlib.contextmanager
def _sigterm_as_sigint() -> Iterator[list[int]]:
    """Turn SIGTERM into Tune's SIGINT handling (a graceful stop); yield the signals seen."""
    seen: list[int] = []

    def handler(signum: int, frame: FrameType | None) -> None:
        seen.append(signum)
        sigint = signal.getsignal(signal.SIGINT)
        if callable(sigint):
            sigint(signal.SIGINT, frame)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGTERM, previous)


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes:
        folder: The sweep folder.
        trials: Per finished trial: ``trial_id``, ``config``, ``run_dir``, ``metrics``.
        errors: Per failed trial: its id and the error's first line.
        interrupted: The signal that stopped the sweep (or its evaluation), or None.
        table: The results table (text), empty when the evaluation did not run.
    """

    folder: Path
    trials: list[dict[str, Any]] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    interrupted: int | None = None
    table: str = ""


def _check_folder(sweep: Sweep) -> None:
    """Refuse an existing sweep folder that holds another sweep; write ``sweep.yml``."""
    saved = sweep.folder / "sweep.yml"
    text = yaml.safe_dump(sweep.source, sort_keys=False)
    if saved.is_file() and saved.read_text() != text:
        raise ValueError(
            f"{sweep.folder} holds another sweep (its sweep.yml differs from this one);"
            " give this one another name, or remove that folder"
        )
    try:
        sweep.folder.mkdir(parents=True, exist_ok=True)
        saved.write_text(text)
    except OSError as exc:
        raise ValueError(
            f"storage_path {sweep.storage_path}: cannot create the sweep folder there"
            f" ({exc.strerror or exc})"
        ) from None


_TUNER_STATE = "tuner.pkl"
_EXPERIMENT_STATE = "experiment_state-*.json"


def _check_restore(sweep: Sweep, trust_run: bool) -> bool:
    """Whether the sweep folder holds a Tune experiment to restore; refuse what is unsafe.

    Nothing is unpickled here: the state files are checked as plain JSON.

    Returns:
        True for a sweep to restore, False for a new one.

    Raises:
        UntrustedContent: If there is a state to restore and ``trust_run`` is False.
        ValueError: If the state cannot be restored (``tuner.pkl`` without a readable
            newest ``experiment_state-*.json``, or results without any state): starting
            again would drop the finished trials.
    """
    folder = sweep.folder
    tuner = folder / _TUNER_STATE
    states = sorted(folder.glob(_EXPERIMENT_STATE))
    keep = (
        f"the finished trials' run folders are kept in {folder / 'runs'}; move the sweep"
        " folder away (or give the sweep another name) to start it anew"
    )
    if not tuner.is_file() and not states:
        done = [p.name for p in (folder / "results.csv", folder / "runs") if p.exists()]
        if done:
            raise ValueError(
                f"{folder}: holds an earlier sweep's {' and '.join(done)} but no Ray Tune state"
                f" ({_TUNER_STATE}, {_EXPERIMENT_STATE}) to restore it from; not starting it"
                f" again over them: {keep}"
            )
        return False
    if not trust_run:
        raise UntrustedContent(
            f"{folder}: restoring this sweep loads Ray Tune's {_TUNER_STATE} and experiment"
            f" state, which are pickles (they run code when loaded); rerun with {TRUST_FLAG}"
            " if this sweep folder is yours or comes from someone you trust"
        )
    if not tuner.is_file():
        raise ValueError(f"{folder}: Ray Tune's {_TUNER_STATE} is missing; cannot restore: {keep}")
    if not states:
        raise ValueError(
            f"{folder}: no Ray Tune experiment state ({_EXPERIMENT_STATE}); cannot restore: {keep}"
        )
    newest = states[-1]  # Tune restores the newest (its name holds the time)
    try:
        state = json.loads(newest.read_text())
        if not isinstance(state, dict) or not isinstance(state.get("trial_data"), list):
            raise ValueError("no trial_data list")
        if "runner_data" not in state:
            raise ValueError("no runner_data")
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(
            f"{newest}: Ray Tune's experiment state is damaged ({_one_line(exc)}); the sweep"
            f" cannot be restored, and starting it again would drop its finished trials: {keep}"
        ) from None
    return True


def run_sweep(
    sweep: Sweep, ray_address: str | None = None, *, trust_run: bool = False
) -> SweepResult:
    """Run (or resume) the sweep's trials on Ray Tune, then evaluate every trial.

    Args:
        sweep: :func:`load_sweep` output.
        ray_address: The Ray cluster (None: a local instance, or ``RAY_ADDRESS``).
        trust_run: The sweep folder is trusted (``--trust-run``): an existing sweep may be
            restored from Tune's pickled state.

    Returns:
        The trials, errors, the interrupting signal and the results table.

    Raises:
        UntrustedContent: If there is a sweep to restore and ``trust_run`` is False.
        ValueError: If the sweep folder holds another sweep, its state cannot be restored
            (:func:`_check_restore`), or Tune restored fewer trials than the grid has.
        ConnectionError: If Ray cannot be reached at ``ray_address``.
        ModuleNotFoundError: If Ray is not installed.
    """
    from policies.evaluation.ray_backend import connect, require_ray

    require_ray()
    _check_folder(sweep)
    restore = _check_restore(sweep, trust_run)
    from ray import tune

    result = SweepResult(sweep.folder)
    trainable = tune.with_resources(
        # the trials' run folders are this sweep's own: a new sweep's folder held none, a
        # restored one was trusted above (_check_restore)
        tune.with_parameters(trial, runs_root=str(sweep.folder / "runs"), trust_run=True),
        sweep.resources_per_trial,
    )
    with connect(ray_address), _sigterm_as_sigint() as seen:
        if restore:
            print(f"resuming the sweep in {sweep.folder}", file=sys.stderr)
            tuner = tune.Tuner.restore(
                str(sweep.folder), trainable, resume_unfinished=True, resume_errored=True
            )
        else:
            tuner = tune.Tuner(
                trainable,
                param_space=sweep.param_space,
                tune_config=tune.TuneConfig(
                    num_samples=1, max_concurrent_trials=sweep.max_concurrent_trials or None
                ),
                run_config=tune.RunConfig(
                    name=sweep.name,
                    storage_path=str(sweep.storage_path),
                    failure_config=tune.FailureConfig(max_failures=sweep.max_failures),
                    verbose=1,
                ),
            )
        grid = tuner.fit()
        if len(grid) != len(sweep.variants):
            raise ValueError(
                f"{sweep.folder}: Ray Tune ran {len(grid)} trial(s), the sweep has"
                f" {len(sweep.variants)}; its state was not restored in full, so the results"
                " are not written (the old results.csv/results.md are kept)"
            )
        unfinished = 0
        entries = [grid[k] for k in range(len(grid))]
        for entry in sorted(entries, key=lambda r: str((r.metrics or {}).get("trial_id", r.path))):
            metrics = entry.metrics or {}
            trial_id = str(metrics.get("trial_id", Path(str(entry.path)).name))
            if entry.error is not None:
                lines = str(entry.error).strip().splitlines()
                result.errors.append(f"trial {trial_id}: {lines[-1] if lines else entry.error}")
            elif "run_dir" in metrics:
                result.trials.append(
                    {
                        "trial_id": trial_id,
                        "config": entry.config or {},
                        "run_dir": metrics["run_dir"],
                        "metrics": metrics,
                    }
                )
            else:
                unfinished += 1
        if unfinished or seen:
            result.interrupted = seen[0] if seen else signal.SIGINT
            return result
        if result.errors:
            return result
        _evaluate(sweep, result, ray_address)
    return result


def _evaluate(sweep: Sweep, result: SweepResult, ray_address: str | None) -> None:
    """Evaluate every finished trial (and the references) on the same episodes, as Ray tasks."""
    from policies.evaluation.cli import run
    from policies.evaluation.report import (
        TABLE_COLUMNS,
        atomic_write,
        format_table,
        lock_out,
        summary_rows,
        write_outputs,
    )
    from policies.evaluation.rollout import SB3_PREFIX, EpisodeSpec
    from rs_gym.registration import SHORT_NAMES

    evaluation = sweep.evaluation
    short = {env_id: name for name, env_id in SHORT_NAMES.items()}
    specs: list[EpisodeSpec] = []
    labels: dict[str, dict[str, Any]] = {}
    envs: dict[str, None] = {}

    def episodes(env_id: str, policy: str) -> list[EpisodeSpec]:
        return [
            EpisodeSpec(
                short.get(env_id, env_id),
                scenario,
                policy,
                evaluation.seed + k,
                evaluation.randomize,
                evaluation.others_yield,
            )
            for scenario in _evaluation_scenarios(evaluation, env_id, sweep.variants)
            for k in range(evaluation.episodes)
        ]

    for entry in result.trials:
        env_id = resolve_env_id(_train_args(entry["config"]).env)
        envs[env_id] = None
        policy = f"{SB3_PREFIX}{entry['run_dir']}"
        specs += episodes(env_id, policy)
        grid = {key: _get(entry["config"], key) for key in sweep.grid_keys}
        labels[policy] = {"trial_id": entry["trial_id"], **grid, "run_dir": entry["run_dir"]}
        labels[policy].update(
            {
                f"train/{k[len('eval/') :]}": v
                for k, v in entry["metrics"].items()
                if k.startswith("eval/")
            }
        )
    for env_id in envs:
        for name in evaluation.policies:
            specs += episodes(env_id, name)
            labels[name] = {"trial_id": "-", **dict.fromkeys(sweep.grid_keys, "-"), "run_dir": "-"}
    out = sweep.folder / "evaluation"
    out.mkdir(exist_ok=True)
    args = argparse.Namespace(
        out=out,
        video=False,
        seed=evaluation.seed,
        workers=1,
        backend="ray",
        ray_address=ray_address,
    )
    print(f"evaluating {len(result.trials)} trial(s): {len(specs)} episodes", file=sys.stderr)
    with lock_out(out):
        done = run(args, specs)
        if done.interrupted is None:
            write_outputs(out, done.rows, summary_rows(done.rows), {}, done.audit)
    if done.lost is not None:
        raise ConnectionError(
            f"the evaluation stopped: {done.lost}; its {len(done.rows)} finished episodes are"
            f" in {out}; run the same command again (with {TRUST_FLAG}) to redo it"
        )
    if done.interrupted is not None:
        result.interrupted = done.interrupted
        return
    entries = summary_rows(done.rows)
    table_rows = []
    shown = []
    for entry in entries:
        label = labels[entry["policy"]]
        values = " ".join(f"{key}={label[key]}" for key in sweep.grid_keys)
        name = entry["policy"] if label["trial_id"] == "-" else f"{label['trial_id']} {values}"
        shown.append({**entry, "policy": name.strip()})
        row = {key: label[key] for key in ("trial_id", *sweep.grid_keys)}
        row.update({key: entry[key] for key in ("env", "scenario", "policy", "episodes")})
        if label["trial_id"] != "-":
            row["policy"] = "sb3"
        row.update({f"{metric}_mean": entry[f"{metric}_mean"] for metric, _ in TABLE_COLUMNS})
        row.update({k: v for k, v in label.items() if k.startswith("train/")})
        row["run_dir"] = label["run_dir"]
        table_rows.append(row)
    columns = list(dict.fromkeys(key for row in table_rows for key in row))

    def write_csv(handle: IO[Any]) -> None:
        writer = csv.DictWriter(handle, fieldnames=columns, restval="")
        writer.writeheader()
        writer.writerows(table_rows)

    atomic_write(sweep.folder / "results.csv", write_csv)
    result.table = format_table(shown)
    markdown = format_table(shown, markdown=True) + "\n"
    atomic_write(sweep.folder / "results.md", lambda handle: handle.write(markdown))
