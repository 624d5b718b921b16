"""Trained runs, loaded as they were trained (for ``evaluate.py --policies sb3:RUN_DIR``).

:mod:`policies.evaluation.rollout` calls the three loading functions:
:func:`observation_config` (env config the observations depend on), :func:`wrap_for_run`
(the run's wrappers, e.g. risk shadowing with the run's :class:`rs_gym.ShadowingConfig`)
and :func:`load_policy` (the model, with SB3's ``predict``); :func:`check_run` checks a run
folder before the first episode (a finished model, readable settings), with a message that
says what is missing, and :func:`check_model_file` that the model loads without running
pickled code from the folder (:mod:`policies.sb3.trust`; ``--trust-run`` to accept it).
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from pathlib import Path
from typing import Any, Literal, cast

import gymnasium as gym

from envs.stock import wrap
from policies.sb3.config import (
    filter_config,
    is_stock_env,
    stock_ego_options,
    stock_shadowing_config,
)
from policies.sb3.env import OBSERVATION_CONFIG
from policies.sb3.training import latest_model, read_args, saved_timesteps
from policies.sb3.trust import check_algorithm, check_model_file, load_model
from rs_gym.config import ShadowingConfig
from rs_gym.wrappers import BLANK_MODES, BlankMode, RiskShadowingObservation

__all__ = ["check_model_file", "check_run", "load_policy", "observation_config", "wrap_for_run"]

# Models kept loaded per process (an evaluation worker runs many episodes of a few runs).
MODEL_CACHE_SIZE = 4


def observation_config(run_dir: str) -> dict[str, Any]:
    """Return the env config keys the run's observations depend on (e.g. flattening).

    Raises:
        FileNotFoundError: If ``run_dir`` is not a run folder.
        ValueError: If ``env_config`` in ``args.yml`` is not a mapping.
    """
    config = read_args(run_dir).get("env_config", OBSERVATION_CONFIG)
    if not isinstance(config, dict):
        raise ValueError(
            f"{Path(run_dir) / 'args.yml'}: env_config must be a mapping of env settings"
            f" (e.g. {OBSERVATION_CONFIG}), got {type(config).__name__}; restore the"
            " settings the run trained with, or train the run again"
        )
    return dict(config)


def wrap_for_run(env: gym.Env, run_dir: str) -> gym.Env:
    """Wrap ``env`` as the run's training envs were (observation wrappers only).

    A run trained with ``--shadowing`` gets :class:`rs_gym.wrappers.RiskShadowingObservation`
    with the run's saved :class:`rs_gym.ShadowingConfig` and ``blank`` mode (``filtered``
    where ``args.yml`` has none: runs from before the option) and its ego: the sound default
    (``ego_hypotheses``), or the constant-speed ego it trained with where the saved config
    has no behaviour model (runs saved before the sound default); the scenario mixture is not
    applied (the evaluation chooses the scenario). A stock highway-env run
    (:func:`policies.sb3.config.is_stock_env`) gets :func:`envs.stock.wrap` with the run's
    filter fields (:func:`policies.sb3.config.stock_shadowing_config`) and ego hypotheses
    (``ego_hypotheses``; off where ``args.yml`` has none: runs from before the option).

    Raises:
        FileNotFoundError: If ``run_dir`` is not a run folder.
        ValueError: If the run's ``blank`` mode or ``shadowing_config`` is bad (see
            :func:`check_run`, which evaluate.py calls before the first episode).
    """
    args = read_args(run_dir)
    settings = _filter_settings(args, Path(run_dir))
    if settings is None:
        return env
    config, blank, ego = settings
    if is_stock_env(str(args.get("env"))):
        # runs saved before the option trained with the ego at constant speed on its path
        return wrap(env, config, **stock_ego_options(bool(args.get("ego_hypotheses", False))))
    return RiskShadowingObservation(env, config, blank=blank, ego_behaviour=ego)


EgoMode = Literal["auto", "constant_speed"]


def _filter_settings(
    args: dict[str, Any], folder: Path
) -> tuple[ShadowingConfig, BlankMode, EgoMode] | None:
    """Return the run's filter config, blank mode and ego (None for a run without the filter).

    Raises:
        ValueError: If ``shadowing_config`` is not a mapping, names an unknown field or
            holds a bad value, or ``blank`` is unknown; naming ``args.yml``, the field and
            the fix.
    """
    if not args.get("shadowing"):
        return None
    path = folder / "args.yml"
    fields = args.get("shadowing_config", {})
    if fields is None:
        fields = {}
    if not isinstance(fields, dict):
        raise ValueError(
            f"{path}: shadowing_config must be a mapping of rs_gym.ShadowingConfig fields"
            f" (e.g. {{horizon: 8.0, dt: 0.1}}), got {type(fields).__name__}; restore the"
            " settings the run trained with, or train the run again"
        )
    fix = (
        "; args.yml must hold the filter settings the run trained with: restore them"
        f" (the defaults: {_DEFAULTS}), or train the run again"
    )
    stock = is_stock_env(str(args.get("env")))
    ego: EgoMode = "auto" if args.get("ego_hypotheses", True) else "constant_speed"
    try:
        if stock:
            config = stock_shadowing_config(fields)
        elif fields.get("behaviour") is None:  # saved before the sound default: the paper's ego
            config = ShadowingConfig(**fields)
            ego = "constant_speed"
        else:
            config = filter_config(fields)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: shadowing_config: {exc}{fix}") from None
    blank = args.get("blank", "filtered")
    if blank not in BLANK_MODES:
        raise ValueError(
            f"{path}: unknown blank mode {blank!r}; valid: {', '.join(BLANK_MODES)} (the"
            " run's --blank; filtered is the default)"
        )
    return config, cast("BlankMode", blank), ego


# The fields a user may find edited in args.yml, with their defaults (for the messages).
_DEFAULTS = ", ".join(
    f"{f.name}: {f.default}"
    for f in dataclasses.fields(ShadowingConfig)
    if f.name in ("horizon", "dt", "d_thr", "margin")
)


def check_run(run_dir: str | Path) -> Path:
    """Check that ``run_dir`` holds a finished run that evaluate.py can load.

    A finished run has a readable ``args.yml`` and a ``model.zip`` with at least the run's
    timesteps (``model.zip`` is written when a run reaches them; a stopped run only holds
    checkpoints), of the algorithm ``args.yml`` names, and filter settings that build (what
    :func:`wrap_for_run` will use). Cheap (the model is not loaded): call it before the
    first episode.

    Args:
        run_dir: The run folder (``sb3:RUN_DIR`` without the prefix).

    Returns:
        The path of the model (``RUN_DIR/model.zip``).

    Raises:
        FileNotFoundError: If the folder, its ``args.yml`` or its ``model.zip`` is missing;
            the message names the folder, what is missing and how to finish the run
            (``python train.py --resume RUN_DIR``, or train again if nothing was saved).
        ValueError: If ``args.yml`` or ``model.zip`` is damaged, ``model.zip`` is another
            algorithm's than ``args.yml``'s ``algo`` (an SAC model in a PPO run), the
            filter settings of ``args.yml`` (``shadowing_config``, ``blank``) are bad or
            ``model.zip`` holds fewer steps than the run's timesteps (a resume with a larger
            total was stopped); the message names the field and the fix.
    """
    folder = Path(run_dir)
    args = read_args(folder)
    path = folder / "model.zip"
    target = int(args.get("timesteps", 0))
    fix = f"`python train.py --resume {folder}`"
    if not path.is_file():
        try:
            newest, _ = latest_model(folder)
        except FileNotFoundError:
            raise FileNotFoundError(
                f"{folder}: no model.zip and no checkpoint: the run stopped before saving a"
                " model; train it again"
            ) from None
        steps = saved_timesteps(newest)
        raise FileNotFoundError(
            f"{folder}: no model.zip: the run stopped at {steps} of {target} timesteps"
            f" (newest checkpoint {newest.name}); finish it with {fix}, or accept it"
            f" as final with {fix[:-1]} --timesteps {steps}`"
        )
    check_algorithm(str(args["algo"]), path)
    observation_config(str(folder))
    _filter_settings(args, folder)
    steps = saved_timesteps(path)
    if steps < target:
        raise ValueError(
            f"{folder}: model.zip holds {steps} of the run's {target} timesteps (a resume"
            f" was stopped); finish it with {fix}, or accept model.zip with"
            f" {fix[:-1]} --timesteps {steps}`"
        )
    return path


def load_policy(run_dir: str, env: gym.Env, *, trust: bool = False) -> Any:
    """Load the run's final model for ``env`` (a predictor with SB3's ``predict``).

    Nothing is unpickled from the run folder unless ``trust``: the serialized fields of
    ``model.zip`` are rebuilt from the run's settings and the env
    (:func:`policies.sb3.trust.load_model`), and a file with other pickled content is
    refused.

    Args:
        run_dir: The run folder.
        env: The evaluation env, built with :func:`observation_config` and wrapped with
            :func:`wrap_for_run`.
        trust: The run folder is trusted (``--trust-run``): SB3's plain ``load``.

    Returns:
        The PPO/SAC/TD3 model (on CPU); the :data:`MODEL_CACHE_SIZE` models used last are
        kept loaded and reused (a changed ``model.zip`` is loaded anew).

    Raises:
        FileNotFoundError: If the run has no ``model.zip`` (see :func:`check_run`).
        ValueError: If the run folder is damaged or unfinished (see :func:`check_run`), the
            env's observation or action space differs from the model's, or (not ``trust``)
            ``model.zip`` holds pickled content that cannot be rebuilt
            (:class:`policies.sb3.trust.UntrustedContent`, naming ``--trust-run``).
    """
    folder = Path(run_dir)
    path = check_run(folder)
    algo = read_args(folder)["algo"]
    key = (algo, str(path.resolve()), path.stat().st_mtime_ns, trust)
    model = _MODELS.get(key)
    if model is None:
        model = load_model(
            algo,
            path,
            run_dir=folder,
            observation_space=env.observation_space,
            action_space=env.action_space,
            trust=trust,
            device="cpu",
        )
        _MODELS[key] = model
        while len(_MODELS) > MODEL_CACHE_SIZE:
            _MODELS.popitem(last=False)
    _MODELS.move_to_end(key)
    for name in ("observation_space", "action_space"):
        if getattr(model, name) != getattr(env, name):
            raise ValueError(
                f"{run_dir}: the env's {name} {getattr(env, name)} differs from the model's"
                f" {getattr(model, name)}; build the env with policies.sb3.observation_config"
            )
    return model


# The models loaded last, by (algo, path, mtime_ns, trust): a rewritten file loads anew.
_MODELS: OrderedDict[tuple[str, str, int, bool], Any] = OrderedDict()
