"""Trained stable-baselines3 agents: train them, and load them as the run trained them.

:mod:`policies.rollout` (and so ``evaluate.py --policies sb3:RUN_DIR``) calls the three
loading functions: :func:`observation_config` (env config the observations depend on),
:func:`wrap_for_run` (the run's wrappers, e.g. risk shadowing with the run's
:class:`rs_gym.ShadowingConfig`) and :func:`load_policy` (the model, with SB3's
``predict``). Training lives in :mod:`policies.sb3_train`, arguments and hyperparameters in
:mod:`policies.sb3_config`, the training envs in :mod:`policies.sb3_env`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym

from policies.sb3_config import ALGOS, TrainArgs, load_hyperparams, parse_assignments
from policies.sb3_env import OBSERVATION_CONFIG, ScenarioMixture, make_run_env
from policies.sb3_train import evaluate_model, read_args, resume, train
from rs_gym.config import ShadowingConfig
from rs_gym.wrappers import RiskShadowingObservation

__all__ = [
    "ScenarioMixture",
    "TrainArgs",
    "evaluate_model",
    "load_hyperparams",
    "load_policy",
    "make_run_env",
    "observation_config",
    "parse_assignments",
    "read_args",
    "resume",
    "train",
    "wrap_for_run",
]

_CACHE: dict[tuple[str, float], Any] = {}


def observation_config(run_dir: str) -> dict[str, Any]:
    """Return the env config keys the run's observations depend on (e.g. flattening).

    Raises:
        FileNotFoundError: If ``run_dir`` is not a run folder.
    """
    return dict(read_args(run_dir).get("env_config", OBSERVATION_CONFIG))


def wrap_for_run(env: gym.Env, run_dir: str) -> gym.Env:
    """Wrap ``env`` as the run's training envs were (observation wrappers only).

    A run trained with ``--shadowing`` gets :class:`rs_gym.wrappers.RiskShadowingObservation`
    with the run's saved :class:`rs_gym.ShadowingConfig`; the scenario mixture is not applied
    (the evaluation chooses the scenario).
    """
    args = read_args(run_dir)
    if args.get("shadowing"):
        env = RiskShadowingObservation(env, ShadowingConfig(**args.get("shadowing_config", {})))
    return env


def _model_path(run_dir: Path) -> Path:
    path = run_dir / "model.zip"
    if not path.is_file():
        checkpoints = sorted((run_dir / "checkpoints").glob("*.zip"))
        hint = f" (checkpoints: {', '.join(p.name for p in checkpoints)})" if checkpoints else ""
        raise FileNotFoundError(
            f"{run_dir}: no model.zip, the run did not finish; continue it with"
            f" `python train.py --resume {run_dir}`{hint}"
        )
    return path


def load_policy(run_dir: str, env: gym.Env) -> Any:
    """Load the run's final model for ``env`` (a predictor with SB3's ``predict``).

    Args:
        run_dir: The run folder.
        env: The evaluation env, built with :func:`observation_config` and wrapped with
            :func:`wrap_for_run`.

    Returns:
        The PPO/SAC/TD3 model (on CPU); loaded once per process and reused.

    Raises:
        FileNotFoundError: If the run has no ``model.zip``.
        ValueError: If the env's observation or action space differs from the model's.
    """
    folder = Path(run_dir)
    algo = read_args(folder)["algo"]
    path = _model_path(folder)
    key = (str(path.resolve()), path.stat().st_mtime)
    if key not in _CACHE:
        _CACHE[key] = ALGOS[algo].load(path, device="cpu")
    model = _CACHE[key]
    for name in ("observation_space", "action_space"):
        if getattr(model, name) != getattr(env, name):
            raise ValueError(
                f"{run_dir}: the env's {name} {getattr(env, name)} differs from the model's"
                f" {getattr(model, name)}; build the env with policies.sb3.observation_config"
            )
    return model
