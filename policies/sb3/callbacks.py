"""Callbacks of a training run: stopping, periodic evaluation, a progress bar.

The periodic evaluation is stable-baselines3's
:class:`~stable_baselines3.common.callbacks.EvalCallback` (``eval/mean_reward``,
``eval/success_rate`` from ``info["is_success"]``, ``best_model.zip``), extended by
:class:`RunEvalCallback` with the rs-gym metrics and ``evaluations.csv``. Checkpoints are
SB3's ``CheckpointCallback`` (see :mod:`policies.sb3.training`).
"""

from __future__ import annotations

import csv
import math
import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.vec_env import VecEnv
from tqdm import tqdm

from policies.evaluation.metrics import EpisodeMetrics, episode_metrics
from policies.sb3.stopping import StopRequest

__all__ = [
    "EVAL_COLUMNS",
    "EVAL_SEED",
    "LatestBufferCheckpoint",
    "ProgressBarCallback",
    "RunEvalCallback",
    "StopCallback",
    "evaluate_model",
]


def prune_replay_buffers(folder: Path, keep: Path) -> None:
    """Delete the replay buffers of ``folder`` other than ``keep`` (older checkpoints').

    A DQN buffer of 100,000 transitions is ~150 MB; one per checkpoint would fill a disk over
    a comparison of many runs. A resume only needs the newest checkpoint's buffer (the one
    of the model it continues), so the models of every checkpoint stay and only the newest
    buffer does.
    """
    for path in folder.glob("model_replay_buffer_*_steps.pkl"):
        if path != keep:
            path.unlink(missing_ok=True)


class LatestBufferCheckpoint(CheckpointCallback):
    """SB3's :class:`CheckpointCallback` keeping only the newest checkpoint's replay buffer.

    Every checkpoint's model (``model_<steps>_steps.zip``, a few MB) is kept; of the replay
    buffers (``model_replay_buffer_<steps>_steps.pkl``) only the newest, which is all that
    ``train.py --resume`` loads (:func:`prune_replay_buffers`).
    """

    def _on_step(self) -> bool:
        keep_going = super()._on_step()
        if self.save_replay_buffer and self.n_calls % self.save_freq == 0:
            newest = Path(self._checkpoint_path("replay_buffer_", extension="pkl"))
            if newest.is_file():
                prune_replay_buffers(newest.parent, newest)
        return keep_going


EVAL_SEED = 1_000_000  # reset seed of the periodic evaluations (the same every time)
# Columns of evaluations.csv, one row per evaluation.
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
# The rs-gym metrics logged as eval/<name> next to SB3's (goal rate: eval/success_rate).
_EXTRA_KEYS = ("collision_rate", "rms_jerk", "time_to_goal")


def _episode(series: Sequence[Mapping[str, Any]]) -> EpisodeMetrics:
    """Return the metrics of one episode from its ``info`` dicts (reset info first)."""
    last = series[-1]
    return episode_metrics(
        [i["time"] for i in series],
        [i["speed"] for i in series],
        [i["acceleration"] for i in series],
        jerk=[i["jerk"] for i in series],
        collided=bool(last["crashed"]),
        goal_reached=bool(last["goal_reached"]),
    )


def _means(episodes: Sequence[EpisodeMetrics]) -> dict[str, float]:
    """Return ``goal_rate``, ``collision_rate``, ``rms_jerk``, ``time_to_goal`` of episodes."""
    if not episodes:
        return dict.fromkeys(("goal_rate", "collision_rate", "rms_jerk", "time_to_goal"), math.nan)
    times = [m.time_to_goal for m in episodes if m.goal_reached]
    jerks = [m.rms_jerk for m in episodes]
    return {
        "goal_rate": float(np.mean([m.goal_reached for m in episodes])),
        "collision_rate": float(np.mean([m.collided for m in episodes])),
        "rms_jerk": float(np.nanmean(jerks)) if not np.all(np.isnan(jerks)) else math.nan,
        "time_to_goal": float(np.mean(times)) if times else math.nan,
    }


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
    rewards, episodes = [], []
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
        rewards.append(total)
        episodes.append(_episode(series))
    mean_reward = float(np.mean(rewards)) if rewards else math.nan
    return {"episodes": float(len(rewards)), "mean_reward": mean_reward, **_means(episodes)}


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


class _EvaluationStopped(Exception):
    """Raised inside ``evaluate_policy`` to end an evaluation when a stop is requested."""


class RunEvalCallback(EvalCallback):
    """SB3's ``EvalCallback`` on the run's env, plus the rs-gym metrics and a CSV of them.

    From SB3: every ``eval_freq`` environment steps, ``n_eval_episodes`` deterministic
    episodes on ``eval_env``; ``eval/mean_reward``, ``eval/mean_ep_length`` and
    ``eval/success_rate`` (the goal rate, from ``info["is_success"]``); the model is saved
    as ``<run_dir>/best_model.zip`` whenever its mean reward beats the best so far. Added:

    - the same episodes every time: ``eval_env`` is reseeded with ``seed`` before each
      evaluation (episode ``k`` then follows from the seed, as the curve should move with
      the policy only);
    - one evaluation at the start of a new run (timestep 0) and one at the end of each
      ``learn`` (unless the last one was at that step);
    - ``eval/collision_rate``, ``eval/rms_jerk`` [m/s^3] and ``eval/time_to_goal`` [s] (mean
      over the episodes that reached the goal), and one row per evaluation in
      ``<run_dir>/evaluations.csv`` (:data:`EVAL_COLUMNS`);
    - on resume the best mean reward so far comes from ``evaluations.csv``, so
      ``best_model.zip`` is only replaced by a better model;
    - once ``stop`` is set no evaluation starts, and a running one ends without a row (a
      stopped run saves at once).

    Args:
        eval_env: A vectorised env with one env, built as in training (under a Monitor).
        run_dir: The run folder.
        eval_freq: Environment steps between evaluations (all envs together).
        n_eval_episodes: Episodes per evaluation.
        n_envs: The number of training envs (SB3 counts ``eval_freq`` in calls).
        seed: Reset seed of every evaluation.
        stop: The run's stop request.
    """

    def __init__(
        self,
        eval_env: VecEnv,
        run_dir: Path,
        *,
        eval_freq: int,
        n_eval_episodes: int,
        n_envs: int = 1,
        seed: int = EVAL_SEED,
        stop: StopRequest | None = None,
    ) -> None:
        super().__init__(
            eval_env,
            n_eval_episodes=n_eval_episodes,
            eval_freq=max(eval_freq // n_envs, 1),
            best_model_save_path=str(run_dir),
            deterministic=True,
            verbose=0,
        )
        self.stop = stop or StopRequest()
        self.seed = seed
        self.csv_path = Path(run_dir) / "evaluations.csv"
        self.last: dict[str, float] = {}
        self._last_eval = -1
        self._series: dict[int, list[Mapping[str, Any]]] = {}
        self._episodes: list[EpisodeMetrics] = []
        if (Path(run_dir) / "best_model.zip").is_file() and self.csv_path.is_file():
            with open(self.csv_path, newline="") as handle:
                rewards = [float(row["mean_reward"]) for row in csv.DictReader(handle)]
            self.best_mean_reward = max(rewards, default=-np.inf)

    def _init_callback(self) -> None:
        with warnings.catch_warnings():  # SubprocVecEnv training, DummyVecEnv evaluation
            warnings.filterwarnings("ignore", "Training and eval env are not of the same type")
            super()._init_callback()

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        """Collect each episode's ``info`` dicts (called by SB3's ``evaluate_policy``)."""
        if self.stop.requested:
            raise _EvaluationStopped
        super()._log_success_callback(locals_, globals_)
        k, info = int(locals_["i"]), locals_["info"]
        series = self._series.setdefault(k, [self.eval_env.reset_infos[k]])
        series.append(info)
        if locals_["done"]:
            self._episodes.append(_episode(series))
            # the VecEnv has reset env k already: the next episode's reset info
            self._series[k] = [self.eval_env.reset_infos[k]]
            if len(self._episodes) == self.n_eval_episodes:
                means = _means(self._episodes)
                for key in _EXTRA_KEYS:  # before SB3 dumps the eval/* row
                    self.logger.record(f"eval/{key}", means[key])

    def _evaluate(self) -> bool:
        """Run one evaluation now (SB3's, with the additions); return ``continue_training``."""
        if self.stop.requested:
            return True
        self.eval_env.seed(self.seed)
        self._series, self._episodes = {}, []
        self._last_eval = self.model.num_timesteps
        frequency, self.eval_freq = self.eval_freq, 1  # SB3 evaluates when n_calls % freq == 0
        try:
            keep_going = super()._on_step()
        except _EvaluationStopped:
            return True
        finally:
            self.eval_freq = frequency
        self.last = {
            "episodes": float(len(self._episodes)),
            "mean_reward": self.last_mean_reward,
            **_means(self._episodes),
        }
        new = not self.csv_path.exists()
        with open(self.csv_path, "a", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=EVAL_COLUMNS)
            if new:
                writer.writeheader()
            writer.writerow({"timesteps": self._last_eval, "time": time.time(), **self.last})
        return keep_going

    def _on_training_start(self) -> None:
        if self.model.num_timesteps == 0:
            self._evaluate()
        else:
            self._last_eval = self.model.num_timesteps

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            return self._evaluate()
        return True

    def _on_training_end(self) -> None:
        if self.model.num_timesteps != self._last_eval:
            self._evaluate()
        self.eval_env.close()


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
