"""Loading models from run folders without running code from them (the trust boundary).

A stable-baselines3 ``model.zip`` is a zip of tensors (loaded by ``torch.load`` with
``weights_only=True``: data only) and a ``data`` JSON whose non-JSON fields are
``{":serialized:": <base64 cloudpickle>}``: SB3's ``load`` unpickles them, and an unpickled
field can run any code. A run folder from someone else (a colleague's, a shared cluster
storage, a download) is such code.

:func:`load_model` therefore hands SB3 ``custom_objects`` for every serialized field that the
algorithms of :mod:`policies.sb3` write (the policy class and its keyword arguments, the
spaces, the schedules, the buffers' classes, the train frequency, the action noise, the
last observation and episode buffers), rebuilt from the run's ``args.yml`` and
``hyperparams.yml`` and the env's spaces: SB3 then unpickles nothing. A file with any other
serialized field is refused (:class:`UntrustedContent`) unless the caller trusts the run
(``--trust-run``), which loads it with SB3's plain ``load``, as before. The same holds for
the other pickles of a run folder (``replay_buffer.pkl``, checkpoints' replay buffers: see
:func:`policies.sb3.training.resume`) and of a sweep folder (Ray Tune's ``tuner.pkl``: see
:func:`policies.sb3.sweep.run_sweep`).
"""

from __future__ import annotations

import inspect
import io
import json
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm

from policies.sb3.config import ALGOS, algorithm_kwargs, read_yaml

__all__ = [
    "REBUILT_FIELDS",
    "TRUST_FLAG",
    "UntrustedContent",
    "check_algorithm",
    "check_model_file",
    "load_model",
    "serialized_fields",
]

#: The option that marks a run or sweep folder as trusted.
TRUST_FLAG = "--trust-run"
# Fields reset to None: SB3 sets them anew (a reset before learning, empty episode buffers).
_RESET = (
    "_last_obs",
    "_last_episode_starts",
    "_last_original_obs",
    "ep_info_buffer",
    "ep_success_buffer",
    "lr_schedule",  # _setup_model rebuilds it from learning_rate
    "exploration_schedule",  # DQN's _setup_model rebuilds it from its fractions
)
# Constructor arguments: the run's hyperparameters (algorithm_kwargs), else the default.
_ARGUMENTS = (
    "policy_kwargs",
    "learning_rate",
    "clip_range",
    "clip_range_vf",
    "train_freq",
    "action_noise",
    "rollout_buffer_class",
    "replay_buffer_class",
)
#: Every serialized field :func:`load_model` rebuilds instead of unpickling it.
REBUILT_FIELDS = frozenset(
    {"policy_class", "observation_space", "action_space", *_RESET, *_ARGUMENTS}
)


class UntrustedContent(ValueError):
    """A model file holds pickled content that only a trusted run may load."""


def serialized_fields(path: str | Path) -> dict[str, dict[str, Any]]:
    """Return the fields of a model file that SB3 would unpickle (``:serialized:``).

    Raises:
        ValueError: If the file is not a readable stable-baselines3 model.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (OSError, zipfile.BadZipFile, KeyError, ValueError) as exc:
        raise ValueError(
            f"{path}: not a readable stable-baselines3 model ({exc}); the file is damaged"
        ) from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a stable-baselines3 model (its data is no mapping)")
    return {
        key: value
        for key, value in data.items()
        if isinstance(value, dict) and ":serialized:" in value
    }


def check_model_file(path: str | Path, *, trust: bool = False) -> None:
    """Check that a model file loads without running code from it (or that it is trusted).

    Cheap (nothing is unpickled or built): call it before the first episode.

    Args:
        path: The model file (``model.zip`` or a checkpoint).
        trust: The run is trusted (``--trust-run``): any content is accepted.

    Raises:
        UntrustedContent: If it has serialized fields other than :data:`REBUILT_FIELDS` and
            ``trust`` is False, naming them and :data:`TRUST_FLAG`.
        ValueError: If the file is not a readable model.
    """
    _check_archive(path)
    other = sorted(set(serialized_fields(path)) - REBUILT_FIELDS)
    if other and not trust:
        raise UntrustedContent(
            f"{path}: its field(s) {', '.join(other)} are pickled Python objects, which run"
            f" code when loaded, and cannot be rebuilt from the run's settings; refused. Pass"
            f" {TRUST_FLAG} only if you trust where this run folder comes from"
        )


def check_algorithm(algo: str, path: str | Path) -> None:
    """Check that a model file is one of ``algo``'s (its saved policy class's module).

    SB3 writes the policy class's ``__module__`` as plain JSON next to its pickle, so this
    reads it without unpickling anything. Cheap: call it before the first episode.

    Args:
        algo: The run's algorithm (``args.yml``'s ``algo``, a key of
            :data:`policies.sb3.config.ALGOS`).
        path: The model file.

    Raises:
        ValueError: If the model's policy belongs to another algorithm (an SAC model in a
            PPO run, or ``args.yml`` naming another algorithm), naming both and the fix.
    """
    saved = serialized_fields(path).get("policy_class", {}).get("__module__")
    if saved is None:
        return
    modules = {
        name: {c.__module__ for c in cls.policy_aliases.values()} for name, cls in ALGOS.items()
    }
    if saved in modules[algo]:
        return
    owners = [name for name, found in modules.items() if saved in found]
    what = f"a {'/'.join(o.upper() for o in owners)} model" if owners else "another model"
    fix = f", or set algo: {owners[0]} in args.yml if the run trained that" if owners else ""
    raise ValueError(
        f"{path}: {what} (its policy is {saved}'s), but args.yml says algo: {algo}"
        f" ({ALGOS[algo].__name__}); the model file is not this run's: put the run's own"
        f" model.zip back{fix}"
    )


def _check_archive(path: str | Path) -> None:
    """Raise a ValueError if the model archive or one of its torch weight files is damaged.

    SB3 writes a zip whose ``*.pth`` members are torch archives (zips themselves): a
    truncated or corrupted one is caught here, before the first episode, instead of as
    torch's traceback at load time.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            bad = archive.testzip()
            weights = [n for n in archive.namelist() if n.endswith(".pth")]
            broken = [n for n in weights if not zipfile.is_zipfile(io.BytesIO(archive.read(n)))]
    except (zipfile.BadZipFile, OSError) as exc:
        raise ValueError(f"{path}: not a readable model archive ({exc})") from None
    if bad is not None or broken:
        raise ValueError(
            f"{path}: the model archive is damaged ({bad or ', '.join(broken)} cannot be read);"
            " train the run again, or resume it from a checkpoint"
        )


def _space_matches(saved: Mapping[str, Any], space: gym.Space[Any]) -> bool:
    """Whether the readable part of a serialized space describes ``space``."""
    if saved.get(":type:") != str(type(space)):
        return False
    if "_shape" in saved and list(saved["_shape"] or ()) != list(space.shape or ()):
        return False
    if "dtype" in saved and space.dtype is not None and saved["dtype"] != str(space.dtype):
        return False
    return not ("n" in saved and hasattr(space, "n") and str(saved["n"]) != str(space.n))


def _custom_objects(
    algo: str,
    run_dir: Path,
    fields: Mapping[str, Mapping[str, Any]],
    observation_space: gym.Space[Any],
    action_space: gym.Space[Any],
) -> dict[str, Any]:
    """Rebuild every serialized field of :data:`REBUILT_FIELDS` from the run's settings."""
    args = read_yaml(run_dir / "args.yml", "run's arguments file")
    hyperparams = dict(read_yaml(run_dir / "hyperparams.yml", "run's hyperparameters") or {})
    cls = ALGOS[algo]
    shape = action_space.shape or ()
    kwargs = algorithm_kwargs(
        algo, hyperparams, int(np.prod(shape)), str(args.get("extractor", "mlp"))
    )
    defaults = inspect.signature(cls.__init__).parameters
    policy = kwargs.get("policy", "MlpPolicy")
    if not isinstance(policy, str) or policy not in cls.policy_aliases:
        raise UntrustedContent(
            f"{run_dir}: hyperparams.yml names the policy {policy!r}, not one of"
            f" {cls.__name__}'s ({', '.join(cls.policy_aliases)}); pass {TRUST_FLAG} to load"
            " the pickled class if you trust this run folder"
        )
    policy_class = cls.policy_aliases[policy]
    saved_module = fields.get("policy_class", {}).get("__module__")
    if saved_module is not None and saved_module != policy_class.__module__:
        raise ValueError(
            f"{run_dir}: the model holds a {saved_module} policy, but args.yml says algo"
            f" {algo} ({policy_class.__module__}); the model file is not this run's"
        )
    for name, space in (("observation_space", observation_space), ("action_space", action_space)):
        if name in fields and not _space_matches(fields[name], space):
            described = {k: v for k, v in fields[name].items() if k in (":type:", "_shape", "n")}
            raise ValueError(
                f"{run_dir}: the env's {name} {space} differs from the model's {described};"
                " build the env with policies.sb3.observation_config"
            )
    objects: dict[str, Any] = {
        "policy_class": policy_class,
        "observation_space": observation_space,
        "action_space": action_space,
    }
    for name in _RESET:
        objects[name] = None
    for name in _ARGUMENTS:
        if name in kwargs:
            objects[name] = kwargs[name]
        elif name in defaults and defaults[name].default is not inspect.Parameter.empty:
            objects[name] = defaults[name].default
    if "policy_kwargs" in objects and objects["policy_kwargs"] is None:
        objects["policy_kwargs"] = {}
    return {key: value for key, value in objects.items() if key in fields}


def load_model(
    algo: str,
    path: str | Path,
    *,
    run_dir: str | Path,
    observation_space: gym.Space[Any],
    action_space: gym.Space[Any],
    trust: bool = False,
    **load_kwargs: Any,
) -> BaseAlgorithm:
    """Load a model file of a run without unpickling anything (unless the run is trusted).

    Args:
        algo: The run's algorithm (a key of :data:`policies.sb3.config.ALGOS`).
        path: The model file (``model.zip`` or a checkpoint).
        run_dir: The run folder (its ``args.yml`` and ``hyperparams.yml``).
        observation_space: The env's observation space (the model's must match).
        action_space: The env's action space (the model's must match).
        trust: ``--trust-run``: SB3's plain ``load``, which unpickles every serialized field.
        **load_kwargs: More arguments of SB3's ``load`` (``env``, ``device``).

    Returns:
        The model.

    Raises:
        UntrustedContent: If the file holds pickled content that cannot be rebuilt and
            ``trust`` is False (nothing of it was unpickled).
        ValueError: If the file is damaged, is another algorithm's or the spaces differ.
    """
    if trust:
        return _load(algo, path, load_kwargs)
    check_model_file(path)
    fields = serialized_fields(path)
    objects = _custom_objects(algo, Path(run_dir), fields, observation_space, action_space)
    return _load(algo, path, {"custom_objects": objects, **load_kwargs})


def _load(algo: str, path: str | Path, kwargs: dict[str, Any]) -> BaseAlgorithm:
    """SB3's ``load``; a damaged file (truncated weights, a broken archive) as a ValueError."""
    try:
        return ALGOS[algo].load(path, **kwargs)
    except (RuntimeError, EOFError, zipfile.BadZipFile, KeyError, OSError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(
            f"{path}: the model file cannot be loaded ({type(exc).__name__}: {first}); it is"
            " damaged or incomplete: train the run again, or resume it from a checkpoint"
        ) from None
