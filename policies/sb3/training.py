"""Training stable-baselines3 agents on the rs-gym environments, with or without shadowing.

A run folder ``runs/<env>__<algo>__<plain|shadowing|reach>__<seed>__<time>/`` holds
(``reach``: ``--shadowing --blank out_of_reach``, see :func:`run_kind`)::

    args.yml            the resolved arguments (env id, scenarios, full ShadowingConfig, ...)
    hyperparams.yml     the resolved hyperparameters (YAML defaults + overrides)
    versions.yml        git commit and dirty flag (when run from a checkout), rs-gym,
                        python, SB3, torch, gymnasium, numpy
    model.zip           the final model, written when the run reaches its timesteps
    replay_buffer.pkl   SAC/TD3: the replay buffer of model.zip
    best_model.zip      the model of the best periodic evaluation (mean reward; SB3's
                        EvalCallback)
    checkpoints/        model_<steps>_steps.zip every ``checkpoint_freq`` steps and when the
                        run is stopped (SIGINT, SIGTERM); SAC/TD3 also
                        model_replay_buffer_<steps>_steps.pkl
    monitor/            <rank>.monitor.csv (SB3's make_vec_env): reward, length, crashed,
                        goal_reached (and scenario for a mixture); env k of the first
                        segment is rank k, a resume numbers its envs on after the last
    logs/<segment>/     progress.csv and TensorBoard events (``eval/*``, ``rollout/*``, ...)
    evaluations.csv     one row per periodic evaluation (the eval/* scalars)

A segment is one ``learn`` call: 0 for the first, 1, 2, ... for each resume, so nothing
written before is overwritten. A finished ``model.zip`` is kept until a resume with a larger
total has its new one complete; then the old one is kept as
``checkpoints/model_<steps>_steps.zip`` (and its replay buffer), never lost.

Trust: ``--resume`` loads the model without unpickling anything from the folder
(:func:`policies.sb3.trust.load_model`) and does not load a replay buffer (a pickle) unless
the folder is trusted (``trust_run``, ``--trust-run``): a run folder from someone else is
code otherwise.

The folder is created only once the arguments, hyperparameters and model validate (a bad
value leaves nothing behind). ``model.zip`` exists only for a run that reached its
timesteps (what ``evaluate.py`` loads, see :func:`policies.sb3.check_run`); a stopped run
holds checkpoints, and :func:`resume` continues from the newest model of either kind.

Stopping: pass a :class:`~policies.sb3.stopping.StopRequest` (set by
:func:`~policies.sb3.stopping.stop_on_signals` on SIGINT or SIGTERM); training stops at the
next environment step, saves a checkpoint (model, replay buffer, step count in the name and
the model) and raises :class:`~policies.sb3.stopping.TrainingInterrupted`.
"""

from __future__ import annotations

import dataclasses
import gzip
import importlib.metadata
import importlib.util
import json
import os
import platform
import shutil
import subprocess
import sys
import warnings
import zipfile
from collections.abc import Callable, Mapping
from datetime import datetime, timezone
from functools import partial
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from policies.sb3.callbacks import (
    EVAL_SEED,
    LatestBufferCheckpoint,
    ProgressBarCallback,
    RunEvalCallback,
    StopCallback,
    prune_replay_buffers,
)
from policies.sb3.config import (
    ALGOS,
    TrainArgs,
    algorithm_kwargs,
    check_device,
    check_stock_options,
    filter_config,
    is_stock_env,
    load_hyperparams,
    read_yaml,
    resolve_env_id,
    resolve_scenarios,
    stock_shadowing_config,
)
from policies.sb3.env import OBSERVATION_CONFIG, make_run_vec_env, observation_config_of
from policies.sb3.stopping import StopRequest, TrainingInterrupted
from policies.sb3.trust import TRUST_FLAG, check_model_file, load_model
from rs_gym.wrappers import BlankMode

__all__ = [
    "latest_model",
    "pack_replay_buffer",
    "read_args",
    "resume",
    "run_kind",
    "run_name",
    "saved_timesteps",
    "train",
]


def _vec_env(
    args: TrainArgs,
    env_config: dict[str, Any],
    *,
    n_envs: int,
    seed: int,
    monitor_dir: Path | None = None,
    start_index: int = 0,
    subprocesses: bool | None = None,
) -> VecEnv:
    """Vectorise the run's envs (see :func:`policies.sb3.env.make_run_vec_env`)."""
    return make_run_vec_env(
        args.env,
        args.scenarios,
        randomize=args.randomize,
        shadowing=args.shadowing,
        shadowing_config=args.shadowing_config,
        env_config=env_config,
        n_envs=n_envs,
        seed=seed,
        monitor_dir=monitor_dir,
        start_index=start_index,
        subprocesses=subprocesses,
        blank=cast("BlankMode", args.blank),  # TrainArgs checked it against BLANK_MODES
        ego_hypotheses=args.ego_hypotheses,
    )


def run_kind(args: TrainArgs | Mapping[str, Any]) -> str:
    """Return what a run's policy observes: ``plain``, ``shadowing``, ``reach`` or ``mask``.

    ``reach`` is a run with ``--shadowing --blank out_of_reach`` (only the out-of-reach
    agents blanked), ``mask`` one with ``--blank random`` (the matched random mask). Takes
    the arguments or a run's ``args.yml`` content (:func:`read_args`; a run from before the
    ``blank`` option blanked every filtered agent).
    """
    values = args.as_dict() if isinstance(args, TrainArgs) else args
    if not values.get("shadowing"):
        return "plain"
    blank = values.get("blank", "filtered")
    return {"out_of_reach": "reach", "random": "mask"}.get(blank, "shadowing")


def run_name(args: TrainArgs, now: datetime | None = None) -> str:
    """Return ``<env>__<algo>__<plain|shadowing|reach>__<seed>__<UTC time>``.

    ``<env>`` is the id without its namespace (``rs_gym/intersection-v0``:
    ``intersection-v0``); a stock highway-env id gets a ``stock-`` prefix
    (``stock-intersection-v0``), so the two intersections' runs do not share names.
    """
    now = now or datetime.now(timezone.utc)
    env = args.env.split("/")[-1]
    if is_stock_env(args.env):
        env = f"stock-{env}"
    kind = run_kind(args)
    return f"{env}__{args.algo}__{kind}__{args.seed}__{now:%Y%m%d-%H%M%S}"


def _dump(path: Path, data: Any) -> None:
    path.write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None))


def read_args(run_dir: str | Path) -> dict[str, Any]:
    """Return the content of a run folder's ``args.yml``.

    Raises:
        FileNotFoundError: If ``run_dir`` is not a run folder (no ``args.yml``).
        ValueError: If ``args.yml`` is not readable YAML, or not a mapping with an ``algo``.
    """
    path = Path(run_dir) / "args.yml"
    if not Path(run_dir).is_dir():
        raise FileNotFoundError(f"{run_dir}: no such run folder")
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir}: not a run folder of train.py (no args.yml)")
    args = read_yaml(path, "run's arguments file")
    if not isinstance(args, dict) or args.get("algo") not in ALGOS:
        raise ValueError(
            f"{path}: not the arguments of a train.py run (a mapping with algo:"
            f" {', '.join(ALGOS)}); the folder is damaged"
        )
    return args


def saved_timesteps(path: str | Path) -> int:
    """Return the step count saved in an SB3 model file (without loading the model).

    Raises:
        ValueError: If the file is not a readable stable-baselines3 model.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
        return int(data["num_timesteps"])
    except (OSError, zipfile.BadZipFile, KeyError, ValueError, TypeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise ValueError(f"{path}: not a readable stable-baselines3 model ({reason})") from None


def _checkpoint_steps(path: Path) -> int:
    return int(path.stem.split("_")[1])


def latest_model(run_dir: str | Path) -> tuple[Path, Path | None]:
    """Return the newest model of a run and its replay buffer (SAC/TD3; None if not saved).

    The one with the most steps of ``model.zip`` and the last checkpoint (by the step count
    saved in the file, not its mtime, which a copy or a checkout resets): a run stopped
    before its end has a checkpoint beyond ``model.zip``. A checkpoint's replay buffer is
    ``checkpoints/model_replay_buffer_<steps>_steps.pkl``, that of ``model.zip``
    ``replay_buffer.pkl``; where only its gzip (``<name>.pkl.gz``, what
    :func:`pack_replay_buffer` writes to carry an unfinished run in git) is there, it is
    unpacked beside it first.

    Raises:
        FileNotFoundError: If the run saved no model at all.
    """
    run_dir = Path(run_dir)
    final = run_dir / "model.zip"
    checkpoints = sorted((run_dir / "checkpoints").glob("model_*_steps.zip"), key=_checkpoint_steps)
    candidates = [p for p in (final, *checkpoints[-1:]) if p.is_file()]
    if not candidates:
        raise FileNotFoundError(
            f"{run_dir}: no model.zip and no checkpoint: the run saved nothing to resume;"
            " train it again"
        )
    # by the steps saved in the file, not by mtime: a copy or a git checkout resets mtimes
    # (issue 32, D4); on a tie the final model wins
    model = max(candidates, key=lambda p: (saved_timesteps(p), p == final))
    if model == final:
        replay = run_dir / "replay_buffer.pkl"
    else:
        replay = model.with_name(f"model_replay_buffer_{_checkpoint_steps(model)}_steps.pkl")
    packed = replay.with_name(replay.name + ".gz")
    if not replay.is_file() and packed.is_file():
        _replace(partial(_gunzip, packed), replay)
    return model, replay if replay.is_file() else None


def _gzip(source: Path, target: Path) -> None:
    with open(source, "rb") as raw, gzip.open(target, "wb", compresslevel=1) as out:
        shutil.copyfileobj(raw, out, length=1 << 20)


def _gunzip(source: Path, target: Path) -> None:
    with gzip.open(source, "rb") as packed, open(target, "wb") as out:
        shutil.copyfileobj(packed, out, length=1 << 20)


def pack_replay_buffer(run_dir: str | Path) -> list[Path]:
    """Gzip the replay buffer of a run's newest model, to carry an unfinished run in git.

    A replay buffer is large (~150 MB for 100,000 DQN transitions of the dense task) but
    compresses well (its unused slots and absent rows are zeros: ~20-40 MB); git should
    hold the packed one. :func:`latest_model` unpacks it again where the ``.pkl`` is missing
    (a fresh checkout), so ``train.py --resume`` continues exactly where the run stopped.

    Returns:
        The files that carry the run's newest state: the model and the packed buffer (only
        the model for an algorithm without a buffer).

    Raises:
        FileNotFoundError: If the run saved no model at all.
    """
    model, replay = latest_model(run_dir)
    if replay is None:
        return [model]
    packed = replay.with_name(replay.name + ".gz")
    _replace(partial(_gzip, replay), packed)
    return [model, packed]


def _replace(save: Callable[[Path], None], path: Path) -> None:
    """Write ``path`` through a temporary file, so a kill while saving leaves the old one."""
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    save(tmp)
    os.replace(tmp, path)


def _keep_finished(run_dir: Path) -> None:
    """Copy a ``model.zip`` about to be replaced into ``checkpoints/`` (with its steps).

    So that a finished model is never lost when a resume writes a newer one; its replay
    buffer goes along. A checkpoint of the same steps already there is left as it is.
    """
    final = run_dir / "model.zip"
    if not final.is_file():
        return
    steps = saved_timesteps(final)
    folder = run_dir / "checkpoints"
    folder.mkdir(exist_ok=True)
    target = folder / f"model_{steps}_steps.zip"
    if not target.exists():
        _replace(partial(shutil.copyfile, final), target)
    replay = run_dir / "replay_buffer.pkl"
    replay_target = folder / f"model_replay_buffer_{steps}_steps.pkl"
    if replay.is_file() and not replay_target.exists():
        _replace(partial(shutil.copyfile, replay), replay_target)


def _save(model: BaseAlgorithm, model_path: Path, replay_path: Path) -> None:
    _replace(model.save, model_path)
    if isinstance(model, OffPolicyAlgorithm):
        _replace(model.save_replay_buffer, replay_path)


def _save_checkpoint(model: BaseAlgorithm, run_dir: Path) -> Path:
    """Save the model (and replay buffer) as CheckpointCallback names them; return the path."""
    steps = model.num_timesteps
    folder = run_dir / "checkpoints"
    folder.mkdir(exist_ok=True)
    path = folder / f"model_{steps}_steps.zip"
    replay = folder / f"model_replay_buffer_{steps}_steps.pkl"
    _save(model, path, replay)
    if replay.is_file():
        prune_replay_buffers(folder, replay)
    return path


def _logger_formats() -> list[str]:
    if importlib.util.find_spec("tensorboard") is None:
        warnings.warn(
            "tensorboard is not installed: logging to progress.csv only (pip install tensorboard)",
            stacklevel=3,
        )
        return ["csv"]
    return ["csv", "tensorboard"]


def _callbacks(
    args: TrainArgs, run_dir: Path, env_config: dict[str, Any], total: int, stop: StopRequest
) -> list[BaseCallback]:
    callbacks: list[BaseCallback] = [StopCallback(stop)]
    if args.eval_freq > 0:
        callbacks.append(
            RunEvalCallback(
                _vec_env(args, env_config, n_envs=1, seed=EVAL_SEED),
                run_dir,
                eval_freq=args.eval_freq,
                n_eval_episodes=args.eval_episodes,
                n_envs=args.n_envs,
                stop=stop,
            )
        )
    if args.checkpoint_freq > 0:
        callbacks.append(
            LatestBufferCheckpoint(
                save_freq=max(args.checkpoint_freq // args.n_envs, 1),
                save_path=str(run_dir / "checkpoints"),
                name_prefix="model",
                save_replay_buffer=args.algo != "ppo",
            )
        )
    if args.progress_bar:
        callbacks.append(ProgressBarCallback(total))
    return callbacks


def _learn(
    model: BaseAlgorithm,
    args: TrainArgs,
    run_dir: Path,
    env_config: dict[str, Any],
    segment: int,
    stop: StopRequest,
) -> None:
    """Learn up to ``args.timesteps``; save ``model.zip``, or a checkpoint when stopped.

    Raises:
        TrainingInterrupted: If ``stop`` was set (after saving the checkpoint).
        KeyboardInterrupt: On a second signal or a plain Ctrl-C (after saving a checkpoint).
    """
    model.set_logger(configure(str(run_dir / "logs" / str(segment)), _logger_formats()))
    remaining = args.timesteps - model.num_timesteps
    callbacks = _callbacks(args, run_dir, env_config, args.timesteps, stop)
    try:
        model.learn(
            total_timesteps=remaining,
            callback=CallbackList(callbacks),
            reset_num_timesteps=model.num_timesteps == 0,  # a resumed model keeps counting
            tb_log_name=str(segment),
        )
    except KeyboardInterrupt:
        # keep what was learned as a checkpoint: `--resume` continues from it
        path = _save_checkpoint(model, run_dir)
        print(f"interrupted: saved {path}; continue with --resume {run_dir}", file=sys.stderr)
        raise
    finally:
        model.logger.close()  # progress.csv, TensorBoard events
    if stop.requested and model.num_timesteps < args.timesteps:
        path = _save_checkpoint(model, run_dir)
        raise TrainingInterrupted(stop, run_dir, path, model.num_timesteps, args.timesteps)
    _keep_finished(run_dir)  # a resumed finished run: its old model.zip stays a checkpoint
    _save(model, run_dir / "model.zip", run_dir / "replay_buffer.pkl")


def _one_line(exc: BaseException) -> str:
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def _build_model(args: TrainArgs, hyperparams: dict[str, Any], vec_env: VecEnv) -> BaseAlgorithm:
    """Build the model on ``vec_env``: the last validation.

    Raises:
        ValueError: If the algorithm rejects the hyperparameters (SB3's own checks, e.g.
            PPO's ``batch_size > 1``), with SB3's message on one line.
    """
    try:
        # () for a Discrete action (DQN): action_dim 1, unused without action noise
        shape = cast("tuple[int, ...]", vec_env.action_space.shape)
        kwargs = algorithm_kwargs(args.algo, hyperparams, int(np.prod(shape)), args.extractor)
        return ALGOS[args.algo](
            env=vec_env, seed=args.seed, device=args.device, verbose=args.verbose, **kwargs
        )
    except (AssertionError, TypeError, ValueError, KeyError, RuntimeError) as exc:
        vec_env.close()
        source = args.hyperparams_file or f"policies/sb3/hyperparams/{args.algo}.yml"
        raise ValueError(
            f"{ALGOS[args.algo].__name__} rejects the hyperparameters ({source}, --hp):"
            f" {_one_line(exc)}"
        ) from None


def _make_run_dir(args: TrainArgs) -> Path:
    root = Path(args.runs_dir)
    try:
        root.mkdir(parents=True, exist_ok=True)
        run_dir = root / run_name(args)
        suffix = 1
        while run_dir.exists():
            run_dir = root / f"{run_name(args)}-{suffix}"
            suffix += 1
        (run_dir / "monitor").mkdir(parents=True)
    except OSError as exc:
        raise ValueError(
            f"--runs-dir {root}: cannot create the run folder there ({exc.strerror or exc})"
        ) from None
    return run_dir


def train(args: TrainArgs, stop: StopRequest | None = None) -> Path:
    """Train a new run and return its folder.

    Everything is validated (env, scenarios, hyperparameters, device, the model itself)
    before the run folder is created. A stock highway-env id (``intersection-v0``, ...)
    trains on the env's own config; its ``args.yml`` holds the filter's fields without
    ``behaviour`` (always :data:`envs.stock.STOCK_BEHAVIOUR`, see
    :func:`policies.sb3.config.stock_shadowing_config`).

    Args:
        args: The run's arguments (``env`` and ``scenarios`` are resolved here).
        stop: Stop early when set (see :func:`policies.sb3.stopping.stop_on_signals`).

    Returns:
        The run folder (see the module docstring).

    Raises:
        ValueError: On an unknown env, scenario, algorithm, device or a bad hyperparameter
            (the message names it), an option a stock env does not have
            (:func:`policies.sb3.config.check_stock_options`), or a ``runs_dir`` where no
            folder can be created.
        FileNotFoundError: If the hyperparameters file does not exist.
        TrainingInterrupted: If ``stop`` was set (a checkpoint holds the model).
    """
    stop = stop or StopRequest()
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0 (a reset seed), got {args.seed}")
    torch.set_num_threads(args.torch_threads)
    args.env = resolve_env_id(args.env)
    check_stock_options(args)
    args.scenarios = resolve_scenarios(args.env, args.scenarios)
    if is_stock_env(args.env):  # envs.stock.STOCK_CONFIG: its behaviour model is no plain value
        config = vars(stock_shadowing_config(args.shadowing_config))
        args.shadowing_config = {k: v for k, v in config.items() if k != "behaviour"}
    else:  # the complete config, its behaviour model as plain values
        args.shadowing_config = dataclasses.asdict(filter_config(args.shadowing_config))
    check_device(args.device)
    hyperparams = load_hyperparams(args.algo, args.env, args.hyperparams_file, args.hp)
    env_config = {**observation_config_of(args.env, args.extractor), **args.env_options}
    # in-process envs without Monitor files: nothing is written before the model validates
    check_env = _vec_env(args, env_config, n_envs=args.n_envs, seed=args.seed, subprocesses=False)
    model = _build_model(args, hyperparams, check_env)
    cast(VecEnv, model.get_env()).close()  # the model keeps the env it was built on
    if stop.requested:
        raise TrainingInterrupted(stop, None)
    run_dir = _make_run_dir(args)
    try:
        _dump(run_dir / "args.yml", {**args.as_dict(), "env_config": env_config})
        _dump(run_dir / "hyperparams.yml", hyperparams)
        _dump(run_dir / "versions.yml", _versions())
        # seeded as the constructor seeded the validation envs
        vec_env = _vec_env(
            args, env_config, n_envs=args.n_envs, seed=args.seed, monitor_dir=run_dir / "monitor"
        )
    except BaseException:
        shutil.rmtree(run_dir, ignore_errors=True)  # nothing learned yet: leave no folder
        raise
    try:
        model.set_env(vec_env)
        _learn(model, args, run_dir, env_config, 0, stop)
    finally:
        vec_env.close()
    return run_dir


def resume(
    run_dir: str | Path,
    *,
    timesteps: int | None = None,
    n_envs: int | None = None,
    device: str | None = None,
    progress_bar: bool | None = None,
    stop: StopRequest | None = None,
    trust_run: bool = False,
) -> Path:
    """Continue a run in its folder, from its newest model (``model.zip`` or checkpoint).

    The run's saved arguments and hyperparameters are used; new log, Monitor and segment
    files are added next to the old ones (see the module docstring). A run already at its
    (new) total only gets its ``model.zip`` written from the newest checkpoint, if that is
    newer (so a run stopped at its last step can be evaluated; an old ``model.zip`` is kept
    as a checkpoint). ``args.yml`` is rewritten only when a value changes, and a new total
    below the steps already saved is refused (nothing is written).

    Without ``trust_run`` nothing is unpickled from the folder: the model's serialized
    fields are rebuilt (:func:`policies.sb3.trust.load_model`; a model file with other
    pickled content is refused) and a replay buffer is not loaded (a warning says so; an
    off-policy run then continues with an empty buffer).

    Args:
        run_dir: The run folder.
        timesteps: New total timesteps (default: the run's, i.e. finish a stopped run).
        n_envs: Parallel envs (default: the run's).
        device: Torch device (default: the run's).
        progress_bar: Show a progress bar (default: the run's setting).
        stop: Stop early when set (see :func:`policies.sb3.stopping.stop_on_signals`).
        trust_run: The folder is trusted (``--trust-run``): load pickled content of the
            model file and the replay buffer.

    Returns:
        The run folder.

    Raises:
        FileNotFoundError: If ``run_dir`` is not a run folder or holds no model.
        ValueError: On a bad argument, a ``timesteps`` below the steps saved, a damaged
            ``args.yml`` or model file, or (without ``trust_run``) a model file with pickled
            content that cannot be rebuilt
            (:class:`policies.sb3.trust.UntrustedContent`).
        TrainingInterrupted: If ``stop`` was set (a checkpoint holds the model).
    """
    stop = stop or StopRequest()
    run_dir = Path(run_dir)
    saved = read_args(run_dir)
    env_config = dict(saved.get("env_config", OBSERVATION_CONFIG))
    try:
        # runs saved before the option trained with the ego at constant speed on its path
        args = TrainArgs.from_dict({"ego_hypotheses": False, **saved})
        if timesteps is not None:
            args.timesteps = timesteps
        if n_envs is not None:
            args.n_envs = n_envs
        if device is not None:
            args.device = device
        if progress_bar is not None:
            args.progress_bar = progress_bar
        TrainArgs.from_dict(args.as_dict())  # check the new values as a new run's
    except TypeError as exc:
        raise ValueError(f"{run_dir / 'args.yml'}: {_one_line(exc)}") from None
    model_path, replay_path = latest_model(run_dir)
    steps = saved_timesteps(model_path)
    final = run_dir / "model.zip"
    if timesteps is not None and timesteps < steps:
        raise ValueError(
            f"{run_dir}: --timesteps {timesteps} is below the {steps} timesteps already saved"
            f" ({model_path.relative_to(run_dir)}): the new total must be at least {steps}"
            f" (more than {steps} to train on); nothing was changed"
        )
    new_args = {**args.as_dict(), "env_config": env_config}
    if steps >= args.timesteps:
        if model_path != final:
            _keep_finished(run_dir)
            _replace(partial(shutil.copyfile, model_path), final)
            if replay_path is not None:
                _replace(partial(shutil.copyfile, replay_path), run_dir / "replay_buffer.pkl")
        if new_args != saved:
            _dump(run_dir / "args.yml", new_args)
        source = "" if model_path == final else f"; wrote model.zip from {model_path.name}"
        print(
            f"{run_dir}: already at {steps} >= {args.timesteps} timesteps{source}", file=sys.stderr
        )
        return run_dir
    if stop.requested:
        raise TrainingInterrupted(stop, run_dir, model_path, steps, args.timesteps)
    check_model_file(model_path, trust=trust_run)  # before any env or file is made
    torch.set_num_threads(args.torch_threads)
    # a resume is a later segment even where the logs did not travel with the folder (a
    # checkout of a run whose TensorBoard logs are not committed)
    segment = max(len([p for p in (run_dir / "logs").glob("*") if p.is_dir()]), 1)
    vec_env = _vec_env(
        args,
        env_config,
        n_envs=args.n_envs,
        seed=args.seed + 1000 * segment,  # fresh episodes, not those of segment 0
        monitor_dir=run_dir / "monitor",
        start_index=len(list((run_dir / "monitor").glob("*.monitor.csv"))),
    )
    try:
        model = load_model(
            args.algo,
            model_path,
            run_dir=run_dir,
            observation_space=vec_env.observation_space,
            action_space=vec_env.action_space,
            trust=trust_run,
            env=vec_env,
            device=args.device,
        )
        replay = ""
        if isinstance(model, OffPolicyAlgorithm) and replay_path is not None:
            if trust_run:
                model.load_replay_buffer(replay_path)
                replay = f" with {replay_path.relative_to(run_dir)}"
            else:
                warnings.warn(
                    f"{run_dir}: not loading {replay_path.relative_to(run_dir)}: a replay"
                    " buffer is a pickle, which runs code when loaded; resuming with an empty"
                    f" replay buffer. Pass {TRUST_FLAG} to load it if you trust where this run"
                    " folder comes from",
                    stacklevel=2,
                )
                replay = " with an empty replay buffer (not trusted)"
        print(
            f"resuming {run_dir} from {model_path.relative_to(run_dir)}{replay} at"
            f" {model.num_timesteps} of {args.timesteps} timesteps",
            file=sys.stderr,
        )
        if new_args != saved:
            _dump(run_dir / "args.yml", new_args)
        _learn(model, args, run_dir, env_config, segment, stop)
    finally:
        vec_env.close()
    return run_dir


def _git_state() -> dict[str, str | bool]:
    """Return the commit of the checkout this package runs from (nothing for an install)."""
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():  # a wheel install: site-packages is no checkout
        return {}
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain"], cwd=root, capture_output=True, text=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return {}
    return {"git_commit": commit, "git_dirty": bool(status.strip())}


def _distribution_version() -> str:
    try:
        return importlib.metadata.version("rs-gym")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def _versions() -> dict[str, str | bool]:
    return {
        **_git_state(),
        "rs_gym": _distribution_version(),
        "python": platform.python_version(),
        "stable_baselines3": str(stable_baselines3.__version__),
        "torch": str(torch.__version__),
        "gymnasium": gym.__version__,
        "numpy": np.__version__,
    }
