"""Training stable-baselines3 agents on the rs-gym environments, with or without shadowing.

A run folder ``runs/<env>__<algo>__<shadowing|plain>__<seed>__<time>/`` holds::

    args.yml            the resolved arguments (env id, scenarios, full ShadowingConfig, ...)
    hyperparams.yml     the resolved hyperparameters (YAML defaults + overrides)
    versions.yml        git commit (and dirty flag), python, SB3, torch, gymnasium, numpy
    model.zip           the final model, written when the run reaches its timesteps
    replay_buffer.pkl   SAC/TD3: the replay buffer of model.zip
    checkpoints/        model_<steps>_steps.zip every ``checkpoint_freq`` steps and when the
                        run is stopped (SIGINT, SIGTERM); SAC/TD3 also
                        model_replay_buffer_<steps>_steps.pkl
    monitor/            s<segment>-env<k>.monitor.csv: reward, length, crashed, goal_reached
    logs/<segment>/     progress.csv and TensorBoard events (``eval/*``, ``rollout/*``, ...)
    evaluations.csv     one row per periodic evaluation (the eval/* scalars)

A segment is one ``learn`` call: 0 for the first, 1, 2, ... for each resume, so nothing
written before is overwritten.

The folder is created only once the arguments, hyperparameters and model validate (a bad
value leaves nothing behind). ``model.zip`` exists only for a run that reached its
timesteps (what ``evaluate.py`` loads, see :func:`policies.sb3.check_run`); a stopped run
holds checkpoints, and :func:`resume` continues from the newest model of either kind.

Stopping: pass a :class:`StopRequest` (set by :func:`stop_on_signals` on SIGINT or
SIGTERM); training stops at the next environment step, saves a checkpoint (model, replay
buffer, step count in the name and the model) and raises :class:`TrainingInterrupted`.
"""

from __future__ import annotations

import contextlib
import csv
import importlib.util
import json
import math
import os
import platform
import shutil
import signal
import subprocess
import sys
import threading
import time
import warnings
import zipfile
from collections.abc import Callable, Iterator, Sequence
from datetime import datetime, timezone
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv
from tqdm import tqdm

from policies.sb3_config import (
    ALGOS,
    TrainArgs,
    algorithm_kwargs,
    check_device,
    load_hyperparams,
    read_yaml,
    resolve_env_id,
    resolve_scenarios,
)
from policies.sb3_env import OBSERVATION_CONFIG, make_run_env, make_vec_env
from rs_gym.config import ShadowingConfig
from rs_gym.metrics import episode_metrics

__all__ = [
    "EVAL_SEED",
    "EvalCallback",
    "ProgressBarCallback",
    "StopCallback",
    "StopRequest",
    "TrainingInterrupted",
    "evaluate_model",
    "latest_model",
    "read_args",
    "resume",
    "run_name",
    "saved_timesteps",
    "stop_on_signals",
    "train",
]

EVAL_SEED = 1_000_000  # first reset seed of the periodic evaluations (the same every time)
EVAL_COLUMNS = (
    "timesteps",
    "time",
    "episodes",
    "mean_reward",
    "goal_rate",
    "collision_rate",
    "rms_jerk",
    "time_to_goal",
)


def _env_fn(args: TrainArgs, env_config: dict[str, Any]) -> Callable[[], gym.Env]:
    return partial(
        make_run_env,
        args.env,
        args.scenarios,
        randomize=args.randomize,
        shadowing=args.shadowing,
        shadowing_config=args.shadowing_config,
        env_config=env_config,
    )


def evaluate_model(
    model: Any, env: gym.Env, seeds: list[int], stop: Callable[[], bool] | None = None
) -> dict[str, float]:
    """Run one deterministic episode per seed and return the mean metrics.

    Args:
        model: Anything with SB3's ``predict``.
        env: A single (non-vectorised) env, wrapped as in training.
        seeds: Reset seeds, one episode each.
        stop: Checked before every episode: when it returns True the evaluation ends early
            (the means are over the episodes run; ``episodes`` says how many).

    Returns:
        ``episodes``, ``mean_reward``, ``goal_rate``, ``collision_rate``, ``rms_jerk`` (mean
        over episodes, [m/s^3]) and ``time_to_goal`` (mean over the episodes that reached
        the goal, NaN if none did, [s]).
    """
    rewards, goals, crashes, jerks, times = [], [], [], [], []
    for seed in seeds:
        if stop is not None and stop():
            break
        obs, info = env.reset(seed=seed)
        series = [info]
        total, done = 0.0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            series.append(info)
            done = terminated or truncated
        metrics = episode_metrics(
            [i["time"] for i in series],
            [i["speed"] for i in series],
            [i["acceleration"] for i in series],
            jerk=[i["jerk"] for i in series],
            collided=bool(info["crashed"]),
            goal_reached=bool(info["goal_reached"]),
        )
        rewards.append(total)
        goals.append(metrics.goal_reached)
        crashes.append(metrics.collided)
        jerks.append(metrics.rms_jerk)
        if metrics.goal_reached:
            times.append(metrics.time_to_goal)
    if not rewards:
        keys = ("mean_reward", "goal_rate", "collision_rate", "rms_jerk", "time_to_goal")
        return {"episodes": 0.0, **dict.fromkeys(keys, math.nan)}
    return {
        "episodes": float(len(rewards)),
        "mean_reward": float(np.mean(rewards)),
        "goal_rate": float(np.mean(goals)),
        "collision_rate": float(np.mean(crashes)),
        "rms_jerk": float(np.nanmean(jerks)),
        "time_to_goal": float(np.mean(times)) if times else math.nan,
    }


class StopRequest:
    """A request to stop training at the next environment step (thread- and signal-safe).

    :func:`stop_on_signals` sets it from SIGINT/SIGTERM handlers; anything else may call
    :meth:`set`. :class:`StopCallback` ends ``learn`` when it is set.

    Example:
        >>> stop = StopRequest()
        >>> stop.requested
        False
        >>> stop.set(signal.SIGTERM)
        >>> stop.requested, stop.name, stop.exit_code
        (True, 'SIGTERM', 143)
    """

    def __init__(self) -> None:
        # a plain flag, no lock: a handler interrupting a handler must not wait for it
        self._requested = False
        self.signum: int | None = None

    @property
    def requested(self) -> bool:
        """Whether a stop was requested."""
        return self._requested

    @property
    def name(self) -> str:
        """The signal's name (``SIGINT``, ``SIGTERM``), ``stop`` without a signal."""
        return signal.Signals(self.signum).name if self.signum is not None else "stop"

    @property
    def exit_code(self) -> int:
        """The conventional exit status: ``128 + signal number`` (130, 143); 130 without one."""
        return 128 + (self.signum if self.signum is not None else signal.SIGINT)

    def set(self, signum: int | None = None) -> None:
        """Request the stop (``signum``: the signal that asked for it, if any)."""
        if signum is not None:
            self.signum = int(signum)
        self._requested = True


@contextlib.contextmanager
def stop_on_signals(
    signals: Sequence[int] = (signal.SIGINT, signal.SIGTERM),
) -> Iterator[StopRequest]:
    """Turn the signals into a :class:`StopRequest` for the duration of the block.

    The first signal sets the request (training saves and stops at its next step); a second
    one raises ``KeyboardInterrupt`` at once (``_learn`` still saves a checkpoint). The
    previous handlers come back on exit. Outside the main thread (where Python cannot set
    handlers) the request is only set by hand.

    Yields:
        The request, to pass to :func:`train` or :func:`resume`.
    """
    stop = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum: int, frame: Any) -> None:
        if stop.requested:
            stop.signum = signum
            raise KeyboardInterrupt
        stop.set(signum)

    previous = {signum: signal.signal(signum, handler) for signum in signals}
    try:
        yield stop
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


class TrainingInterrupted(Exception):
    """Training was stopped by a :class:`StopRequest` before the run reached its timesteps.

    Attributes:
        run_dir: The run folder (None if stopped before it was created: nothing to resume).
        saved: The checkpoint written (None if nothing was).
        timesteps: The step count saved.
        total: The run's total timesteps.
        signum: The signal that asked for the stop (None if none did).
        exit_code: 130 for SIGINT, 143 for SIGTERM (``128 + signum``).
    """

    def __init__(
        self,
        stop: StopRequest,
        run_dir: Path | None,
        saved: Path | None = None,
        timesteps: int = 0,
        total: int = 0,
    ) -> None:
        self.run_dir = run_dir
        self.saved = saved
        self.timesteps = timesteps
        self.total = total
        self.signum = stop.signum
        self.exit_code = stop.exit_code
        if run_dir is None or saved is None:
            message = f"{stop.name}: stopped before the run folder held a model; nothing to resume"
        else:
            message = (
                f"{stop.name}: saved {saved} at {timesteps} of {total} timesteps;"
                f" continue with `python train.py --resume {run_dir}`"
            )
        super().__init__(message)


class StopCallback(BaseCallback):
    """End ``learn`` at the first step after ``stop`` is set (SB3 then returns normally).

    With PPO the steps of the unfinished rollout are counted in ``num_timesteps`` but not
    learned from (at most ``n_steps * n_envs``).

    Args:
        stop: The request to watch.
    """

    def __init__(self, stop: StopRequest) -> None:
        super().__init__()
        self.stop = stop

    def _on_step(self) -> bool:
        if self.stop.requested:
            print(
                f"\n{self.stop.name}: stopping at {self.num_timesteps} timesteps and saving"
                " (send it again to stop at once)",
                file=sys.stderr,
                flush=True,
            )
            return False
        return True


class EvalCallback(BaseCallback):
    """Evaluate the model every ``eval_freq`` steps on a separate env; log ``eval/*``.

    The same seeds are used at every evaluation, so the curve moves with the policy only.
    Scalars: ``eval/mean_reward``, ``eval/goal_rate``, ``eval/collision_rate``,
    ``eval/rms_jerk``, ``eval/time_to_goal``; every evaluation is also a row of
    ``csv_path``.

    Args:
        env_fn: Builds the evaluation env (wrapped as in training).
        eval_freq: Environment steps between evaluations (also one at the start and end).
        n_episodes: Episodes per evaluation.
        csv_path: CSV file the rows are appended to.
        seed: First reset seed (``seed + k`` for episode ``k``).
        stop: Once set, no evaluation starts and a running one ends without a row (a
            stopped run saves at once).
    """

    def __init__(
        self,
        env_fn: Callable[[], gym.Env],
        eval_freq: int,
        n_episodes: int,
        csv_path: Path,
        seed: int = EVAL_SEED,
        stop: StopRequest | None = None,
    ) -> None:
        super().__init__()
        self.stop = stop or StopRequest()
        self.env = env_fn()
        self.eval_freq = eval_freq
        self.seeds = [seed + k for k in range(n_episodes)]
        self.csv_path = Path(csv_path)
        self.last: dict[str, float] = {}
        self._last_eval = -1

    def _evaluate(self) -> None:
        if self.stop.requested:
            return
        self._last_eval = self.num_timesteps
        result = evaluate_model(self.model, self.env, self.seeds, lambda: self.stop.requested)
        if self.stop.requested:
            return
        self.last = result
        for key in ("mean_reward", "goal_rate", "collision_rate", "rms_jerk", "time_to_goal"):
            self.logger.record(f"eval/{key}", result[key])
        self.logger.dump(self.num_timesteps)
        new = not self.csv_path.exists()
        with open(self.csv_path, "a", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=EVAL_COLUMNS)
            if new:
                writer.writeheader()
            writer.writerow({"timesteps": self.num_timesteps, "time": time.time(), **result})

    def _on_training_start(self) -> None:
        if self.num_timesteps == 0:
            self._evaluate()
        else:
            self._last_eval = self.num_timesteps

    def _on_step(self) -> bool:
        if self.num_timesteps - self._last_eval >= self.eval_freq:
            self._evaluate()
        return True

    def _on_training_end(self) -> None:
        if self.num_timesteps != self._last_eval:
            self._evaluate()
        self.env.close()


class ProgressBarCallback(BaseCallback):
    """A tqdm progress bar over the run's timesteps (SB3's needs ``rich``; this one not).

    Args:
        total: The run's total timesteps (the bar starts at the model's current count).
    """

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = total
        self.bar: tqdm | None = None

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.total, initial=self.num_timesteps, unit="step", file=sys.stderr)

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(self.num_timesteps - self.bar.n)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_name(args: TrainArgs, now: datetime | None = None) -> str:
    """Return ``<env>__<algo>__<shadowing|plain>__<seed>__<UTC time>``."""
    now = now or datetime.now(timezone.utc)
    env = args.env.split("/")[-1]
    kind = "shadowing" if args.shadowing else "plain"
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

    The newest of ``model.zip`` and the last checkpoint: a run stopped before its end has
    a checkpoint newer than ``model.zip``. A checkpoint's replay buffer is
    ``checkpoints/model_replay_buffer_<steps>_steps.pkl``, that of ``model.zip``
    ``replay_buffer.pkl``.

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
    model = max(candidates, key=lambda p: p.stat().st_mtime)
    if model == final:
        replay = run_dir / "replay_buffer.pkl"
    else:
        replay = model.with_name(f"model_replay_buffer_{_checkpoint_steps(model)}_steps.pkl")
    return model, replay if replay.is_file() else None


def _replace(save: Callable[[Path], None], path: Path) -> None:
    """Write ``path`` through a temporary file, so a kill while saving leaves the old one."""
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    save(tmp)
    os.replace(tmp, path)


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
    _save(model, path, folder / f"model_replay_buffer_{steps}_steps.pkl")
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
            EvalCallback(
                _env_fn(args, env_config),
                args.eval_freq,
                args.eval_episodes,
                run_dir / "evaluations.csv",
                stop=stop,
            )
        )
    if args.checkpoint_freq > 0:
        callbacks.append(
            CheckpointCallback(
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
            reset_num_timesteps=segment == 0,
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
    _save(model, run_dir / "model.zip", run_dir / "replay_buffer.pkl")


def _one_line(exc: BaseException) -> str:
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def _build_model(
    args: TrainArgs, hyperparams: dict[str, Any], env_fn: Callable[[], gym.Env]
) -> BaseAlgorithm:
    """Build the model on plain in-process envs (no Monitor files): the last validation.

    Raises:
        ValueError: If the algorithm rejects the hyperparameters (SB3's own checks, e.g.
            PPO's ``batch_size > 1``), with SB3's message on one line.
    """
    vec_env = DummyVecEnv([env_fn] * args.n_envs)
    try:
        kwargs = algorithm_kwargs(args.algo, hyperparams, int(np.prod(vec_env.action_space.shape)))
        return ALGOS[args.algo](
            env=vec_env, seed=args.seed, device=args.device, verbose=args.verbose, **kwargs
        )
    except (AssertionError, TypeError, ValueError, KeyError, RuntimeError) as exc:
        vec_env.close()
        source = args.hyperparams_file or f"hyperparams/{args.algo}.yml"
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
    before the run folder is created.

    Args:
        args: The run's arguments (``env`` and ``scenarios`` are resolved here).
        stop: Stop early when set (see :func:`stop_on_signals`).

    Returns:
        The run folder (see the module docstring).

    Raises:
        ValueError: On an unknown env, scenario, algorithm, device or a bad hyperparameter
            (the message names it), or a ``runs_dir`` where no folder can be created.
        FileNotFoundError: If the hyperparameters file does not exist.
        TrainingInterrupted: If ``stop`` was set (a checkpoint holds the model).
    """
    stop = stop or StopRequest()
    torch.set_num_threads(args.torch_threads)
    args.env = resolve_env_id(args.env)
    args.scenarios = resolve_scenarios(args.env, args.scenarios)
    args.shadowing_config = vars(ShadowingConfig(**args.shadowing_config))
    check_device(args.device)
    hyperparams = load_hyperparams(args.algo, args.env, args.hyperparams_file, args.hp)
    env_config = dict(OBSERVATION_CONFIG)
    env_fn = _env_fn(args, env_config)
    model = _build_model(args, hyperparams, env_fn)
    model.get_env().close()
    if stop.requested:
        raise TrainingInterrupted(stop, None)
    run_dir = _make_run_dir(args)
    try:
        _dump(run_dir / "args.yml", {**args.as_dict(), "env_config": env_config})
        _dump(run_dir / "hyperparams.yml", hyperparams)
        _dump(run_dir / "versions.yml", _versions())
        vec_env = make_vec_env(env_fn, args.n_envs, run_dir / "monitor" / "s0")
    except BaseException:
        shutil.rmtree(run_dir, ignore_errors=True)  # nothing learned yet: leave no folder
        raise
    try:
        model.set_env(vec_env)
        vec_env.seed(args.seed)  # as the constructor seeded the validation envs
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
) -> Path:
    """Continue a run in its folder, from its newest model (``model.zip`` or checkpoint).

    The run's saved arguments and hyperparameters are used; new log, Monitor and segment
    files are added next to the old ones (see the module docstring). A run already at its
    (new) total only gets its ``model.zip`` written from the newest checkpoint, if that is
    newer (so a run stopped at its last step can be evaluated).

    Args:
        run_dir: The run folder.
        timesteps: New total timesteps (default: the run's, i.e. finish a stopped run).
        n_envs: Parallel envs (default: the run's).
        device: Torch device (default: the run's).
        progress_bar: Show a progress bar (default: the run's setting).
        stop: Stop early when set (see :func:`stop_on_signals`).

    Returns:
        The run folder.

    Raises:
        FileNotFoundError: If ``run_dir`` is not a run folder or holds no model.
        ValueError: On a bad argument, or a damaged ``args.yml`` or model file.
        TrainingInterrupted: If ``stop`` was set (a checkpoint holds the model).
    """
    stop = stop or StopRequest()
    run_dir = Path(run_dir)
    saved = read_args(run_dir)
    env_config = dict(saved.get("env_config", OBSERVATION_CONFIG))
    try:
        args = TrainArgs.from_dict(saved)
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
    if steps >= args.timesteps:
        if model_path != final:
            _replace(partial(shutil.copyfile, model_path), final)
            if replay_path is not None:
                _replace(partial(shutil.copyfile, replay_path), run_dir / "replay_buffer.pkl")
        _dump(run_dir / "args.yml", {**args.as_dict(), "env_config": env_config})
        source = "" if model_path == final else f"; wrote model.zip from {model_path.name}"
        print(
            f"{run_dir}: already at {steps} >= {args.timesteps} timesteps{source}", file=sys.stderr
        )
        return run_dir
    if stop.requested:
        raise TrainingInterrupted(stop, run_dir, model_path, steps, args.timesteps)
    torch.set_num_threads(args.torch_threads)
    segment = len([p for p in (run_dir / "logs").glob("*") if p.is_dir()])
    vec_env = make_vec_env(
        _env_fn(args, env_config), args.n_envs, run_dir / "monitor" / f"s{segment}"
    )
    vec_env.seed(args.seed + 1000 * segment)  # fresh episodes, not those of segment 0
    try:
        model = ALGOS[args.algo].load(model_path, env=vec_env, device=args.device)
        replay = ""
        if isinstance(model, OffPolicyAlgorithm) and replay_path is not None:
            model.load_replay_buffer(replay_path)
            replay = f" with {replay_path.relative_to(run_dir)}"
        print(
            f"resuming {run_dir} from {model_path.relative_to(run_dir)}{replay} at"
            f" {model.num_timesteps} of {args.timesteps} timesteps",
            file=sys.stderr,
        )
        _dump(run_dir / "args.yml", {**args.as_dict(), "env_config": env_config})
        _learn(model, args, run_dir, env_config, segment, stop)
    finally:
        vec_env.close()
    return run_dir


def _git_state() -> dict[str, str | bool]:
    root = Path(__file__).resolve().parents[1]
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


def _versions() -> dict[str, str | bool]:
    return {
        **_git_state(),
        "python": platform.python_version(),
        "stable_baselines3": str(stable_baselines3.__version__),
        "torch": str(torch.__version__),
        "gymnasium": gym.__version__,
        "numpy": np.__version__,
    }
