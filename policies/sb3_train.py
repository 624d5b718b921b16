"""Training stable-baselines3 agents on the rs-gym environments, with or without shadowing.

A run folder ``runs/<env>__<algo>__<shadowing|plain>__<seed>__<time>/`` holds::

    args.yml            the resolved arguments (env id, scenarios, full ShadowingConfig, ...)
    hyperparams.yml     the resolved hyperparameters (YAML defaults + overrides)
    versions.yml        git commit (and dirty flag), python, SB3, torch, gymnasium, numpy
    model.zip           the final model (also the one ``--resume`` continues)
    checkpoints/        model_<steps>_steps.zip every ``checkpoint_freq`` steps
    monitor/            s<segment>-env<k>.monitor.csv: reward, length, crashed, goal_reached
    logs/<segment>/     progress.csv and TensorBoard events (``eval/*``, ``rollout/*``, ...)
    evaluations.csv     one row per periodic evaluation (the eval/* scalars)

A segment is one ``learn`` call: 0 for the first, 1, 2, ... for each resume, so nothing
written before is overwritten.
"""

from __future__ import annotations

import csv
import importlib.util
import math
import platform
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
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
from tqdm import tqdm

from policies.sb3_config import (
    ALGOS,
    TrainArgs,
    algorithm_kwargs,
    load_hyperparams,
    resolve_env_id,
    resolve_scenarios,
    yaml_load,
)
from policies.sb3_env import OBSERVATION_CONFIG, make_run_env, make_vec_env
from rs_gym.config import ShadowingConfig
from rs_gym.metrics import episode_metrics

__all__ = [
    "EVAL_SEED",
    "EvalCallback",
    "ProgressBarCallback",
    "evaluate_model",
    "read_args",
    "resume",
    "run_name",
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


def evaluate_model(model: Any, env: gym.Env, seeds: list[int]) -> dict[str, float]:
    """Run one deterministic episode per seed and return the mean metrics.

    Args:
        model: Anything with SB3's ``predict``.
        env: A single (non-vectorised) env, wrapped as in training.
        seeds: Reset seeds, one episode each.

    Returns:
        ``episodes``, ``mean_reward``, ``goal_rate``, ``collision_rate``, ``rms_jerk`` (mean
        over episodes, [m/s^3]) and ``time_to_goal`` (mean over the episodes that reached
        the goal, NaN if none did, [s]).
    """
    rewards, goals, crashes, jerks, times = [], [], [], [], []
    for seed in seeds:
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
    return {
        "episodes": float(len(seeds)),
        "mean_reward": float(np.mean(rewards)),
        "goal_rate": float(np.mean(goals)),
        "collision_rate": float(np.mean(crashes)),
        "rms_jerk": float(np.nanmean(jerks)),
        "time_to_goal": float(np.mean(times)) if times else math.nan,
    }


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
    """

    def __init__(
        self,
        env_fn: Callable[[], gym.Env],
        eval_freq: int,
        n_episodes: int,
        csv_path: Path,
        seed: int = EVAL_SEED,
    ) -> None:
        super().__init__()
        self.env = env_fn()
        self.eval_freq = eval_freq
        self.seeds = [seed + k for k in range(n_episodes)]
        self.csv_path = Path(csv_path)
        self.last: dict[str, float] = {}
        self._last_eval = -1

    def _evaluate(self) -> None:
        self._last_eval = self.num_timesteps
        result = evaluate_model(self.model, self.env, self.seeds)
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
    """
    path = Path(run_dir) / "args.yml"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir}: not a run folder of train.py (no args.yml)")
    return yaml_load(path.read_text())


def _logger_formats() -> list[str]:
    if importlib.util.find_spec("tensorboard") is None:
        warnings.warn(
            "tensorboard is not installed: logging to progress.csv only (pip install tensorboard)",
            stacklevel=3,
        )
        return ["csv"]
    return ["csv", "tensorboard"]


def _callbacks(
    args: TrainArgs, run_dir: Path, env_config: dict[str, Any], total: int
) -> list[BaseCallback]:
    callbacks: list[BaseCallback] = []
    if args.eval_freq > 0:
        callbacks.append(
            EvalCallback(
                _env_fn(args, env_config),
                args.eval_freq,
                args.eval_episodes,
                run_dir / "evaluations.csv",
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
) -> None:
    model.set_logger(configure(str(run_dir / "logs" / str(segment)), _logger_formats()))
    remaining = args.timesteps - model.num_timesteps
    callbacks = _callbacks(args, run_dir, env_config, args.timesteps)
    try:
        model.learn(
            total_timesteps=remaining,
            callback=CallbackList(callbacks),
            reset_num_timesteps=segment == 0,
            tb_log_name=str(segment),
        )
    except KeyboardInterrupt:
        # keep what was learned as a checkpoint: `--resume` continues from it
        path = run_dir / "checkpoints" / f"model_{model.num_timesteps}_steps.zip"
        model.save(path)
        print(f"interrupted: saved {path}; continue with --resume {run_dir}", file=sys.stderr)
        raise
    model.save(run_dir / "model.zip")
    if isinstance(model, OffPolicyAlgorithm):
        model.save_replay_buffer(run_dir / "replay_buffer.pkl")


def train(args: TrainArgs) -> Path:
    """Train a new run and return its folder.

    Args:
        args: The run's arguments (``env`` and ``scenarios`` are resolved here).

    Returns:
        The run folder (see the module docstring).

    Raises:
        ValueError: On an unknown env, scenario, algorithm or hyperparameter.
    """
    torch.set_num_threads(args.torch_threads)
    args.env = resolve_env_id(args.env)
    args.scenarios = resolve_scenarios(args.env, args.scenarios)
    args.shadowing_config = vars(ShadowingConfig(**args.shadowing_config))
    hyperparams = load_hyperparams(args.algo, args.env, args.hyperparams_file, args.hp)
    env_config = dict(OBSERVATION_CONFIG)
    root = Path(args.runs_dir)
    run_dir = root / run_name(args)
    suffix = 1
    while run_dir.exists():
        run_dir = root / f"{run_name(args)}-{suffix}"
        suffix += 1
    (run_dir / "monitor").mkdir(parents=True)
    _dump(run_dir / "args.yml", {**args.as_dict(), "env_config": env_config})
    _dump(run_dir / "hyperparams.yml", hyperparams)
    _dump(run_dir / "versions.yml", _versions())
    vec_env = make_vec_env(_env_fn(args, env_config), args.n_envs, run_dir / "monitor" / "s0")
    kwargs = algorithm_kwargs(args.algo, hyperparams, int(np.prod(vec_env.action_space.shape)))
    model = ALGOS[args.algo](
        env=vec_env, seed=args.seed, device=args.device, verbose=args.verbose, **kwargs
    )
    try:
        _learn(model, args, run_dir, env_config, segment=0)
    finally:
        vec_env.close()
    return run_dir


def _latest_model(run_dir: Path) -> Path:
    final = run_dir / "model.zip"
    checkpoints = sorted(
        (run_dir / "checkpoints").glob("model_*_steps.zip"),
        key=lambda p: int(p.stem.split("_")[1]),
    )
    # a run stopped before its end has checkpoints newer than model.zip
    candidates = [p for p in (final, *checkpoints[-1:]) if p.is_file()]
    if not candidates:
        raise FileNotFoundError(f"{run_dir}: no model.zip and no checkpoint to resume from")
    return max(candidates, key=lambda p: p.stat().st_mtime)


def resume(
    run_dir: str | Path,
    *,
    timesteps: int | None = None,
    n_envs: int | None = None,
    device: str | None = None,
    progress_bar: bool | None = None,
) -> Path:
    """Continue a run in its folder, from its newest model (``model.zip`` or checkpoint).

    The run's saved arguments and hyperparameters are used; new log, Monitor and segment
    files are added next to the old ones (see the module docstring).

    Args:
        run_dir: The run folder.
        timesteps: New total timesteps (default: the run's, i.e. finish a stopped run).
        n_envs: Parallel envs (default: the run's).
        device: Torch device (default: the run's).
        progress_bar: Show a progress bar (default: the run's setting).

    Returns:
        The run folder.
    """
    run_dir = Path(run_dir)
    saved = read_args(run_dir)
    env_config = dict(saved.get("env_config", OBSERVATION_CONFIG))
    args = TrainArgs.from_dict(saved)
    if timesteps is not None:
        args.timesteps = timesteps
    if n_envs is not None:
        args.n_envs = n_envs
    if device is not None:
        args.device = device
    if progress_bar is not None:
        args.progress_bar = progress_bar
    torch.set_num_threads(args.torch_threads)
    segment = len([p for p in (run_dir / "logs").glob("*") if p.is_dir()])
    vec_env = make_vec_env(
        _env_fn(args, env_config), args.n_envs, run_dir / "monitor" / f"s{segment}"
    )
    vec_env.seed(args.seed + 1000 * segment)  # fresh episodes, not those of segment 0
    try:
        model = ALGOS[args.algo].load(_latest_model(run_dir), env=vec_env, device=args.device)
        replay = run_dir / "replay_buffer.pkl"
        if isinstance(model, OffPolicyAlgorithm) and replay.is_file():
            model.load_replay_buffer(replay)
        if model.num_timesteps >= args.timesteps:
            print(f"{run_dir}: already at {model.num_timesteps} >= {args.timesteps} timesteps")
            return run_dir
        _dump(run_dir / "args.yml", {**args.as_dict(), "env_config": env_config})
        _learn(model, args, run_dir, env_config, segment)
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
