"""Training stable-baselines3 agents on the rs-gym envs, and loading the trained runs.

What lives where:

- :mod:`~policies.sb3.config`: the run's arguments (:class:`TrainArgs`) and hyperparameters
  (:func:`load_hyperparams`; the shipped YAML files are package data,
  ``policies/sb3/hyperparams/<algo>.yml``).
- :mod:`~policies.sb3.env`: the training envs (:func:`make_run_env`, :class:`ScenarioMixture`,
  :class:`~policies.sb3.env.SuccessInfo`, vectorised with SB3's ``make_vec_env``).
- :mod:`~policies.sb3.callbacks`: stopping, the periodic evaluation (SB3's
  ``EvalCallback`` plus the rs-gym metrics), the progress bar; :func:`evaluate_model`.
- :mod:`~policies.sb3.stopping`: SIGINT/SIGTERM as a stop request
  (:class:`~policies.sb3.stopping.StopRequest`,
  :class:`~policies.sb3.stopping.TrainingInterrupted`).
- :mod:`~policies.sb3.training`: the run folder, :func:`train` and :func:`resume`.
- :mod:`~policies.sb3.run`: a trained run for the evaluation (:func:`check_run`,
  :func:`load_policy`, :func:`observation_config`, :func:`wrap_for_run`).
- :mod:`~policies.sb3.cli`: the ``train.py`` / ``rs-gym-train`` command line (``main``),
  generated from :class:`TrainArgs`; not imported here.
"""

from policies.sb3.callbacks import evaluate_model
from policies.sb3.config import TrainArgs, load_hyperparams, parse_assignments
from policies.sb3.env import ScenarioMixture, make_run_env
from policies.sb3.run import check_run, load_policy, observation_config, wrap_for_run
from policies.sb3.training import read_args, resume, train

__all__ = [
    "ScenarioMixture",
    "TrainArgs",
    "check_run",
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
