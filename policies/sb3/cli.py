"""Train a stable-baselines3 agent on an rs-gym env, with or without risk shadowing.

Hyperparameters come from the shipped ``policies/sb3/hyperparams/<algo>.yml`` (keyed by env
id, with a ``default:`` entry; ``--hyperparams-file`` for another) and ``--hp key=value``
overrides; each run writes a folder under ``runs/`` (model, resolved arguments and
hyperparameters, Monitor CSVs, TensorBoard logs, checkpoints, evaluations, the best model),
see :mod:`policies.sb3.training`. The options are the fields of
:class:`policies.sb3.config.TrainArgs` (generated from them), plus ``--resume``.

Examples:
    rs-gym-train --scenario truck_obstruction --randomize --timesteps 100000
    rs-gym-train --scenario truck_obstruction --randomize --shadowing --seed 1
    rs-gym-train --algo sac --scenario all --randomize --hp learning_rate=1e-4
    rs-gym-train --resume runs/intersection-v0__ppo__plain__0__20261213-101500
    rs-gym-evaluate --scenarios truck_obstruction --policies sb3:runs/<run> --randomize
    rs-gym-train --sweep docs/ray/sweep.yml                    # a grid on Ray Tune
    rs-gym-train --sweep docs/ray/sweep.yml --ray-address auto  # on a running cluster

(``python train.py ...`` in a checkout is the same.) The run folder is created only once
everything validates. SIGINT (Ctrl-C) and SIGTERM stop training at the next step and save a
checkpoint (model, replay buffer, step count) that ``--resume`` continues; a second signal
stops at once (still saving a checkpoint).

Exit status:
    0    the run reached its timesteps (model.zip written); its folder is printed
    2    bad input: one line ``error: ...`` on stderr naming the option, key or file
    130  stopped by SIGINT, 143 stopped by SIGTERM (128 + signal number): the folder is
         printed and ``python train.py --resume RUN`` continues it (a sweep: the same
         ``--sweep`` command again)
    1    --sweep: a trial failed (its error on stderr); the same command retries it

``--sweep SWEEP.yml`` runs a grid of such runs as Ray Tune trials and then evaluates every
trial's model on the same episodes (:mod:`policies.sb3.sweep`); the options given with it
apply to every trial; it prints the results table and, last, the sweep folder.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import re
import signal
import sys
import typing
from collections.abc import Sequence
from typing import Any

from policies.sb3.config import TrainArgs, parse_assignments
from policies.sb3.stopping import TrainingInterrupted, stop_on_signals
from policies.sb3.training import resume, train

__all__ = [
    "RESUME_OPTIONS",
    "CommandLine",
    "build_parser",
    "main",
    "parse_args",
    "parse_command_line",
]

# The TrainArgs fields that --resume takes (the run's saved settings give all others).
RESUME_OPTIONS = ("timesteps", "n_envs", "device", "progress_bar")


def _plain(text: str) -> str:
    """Turn reST markup into plain text: ``:class:`a.B``` -> ``B``, ````x```` -> ``x``."""
    text = re.sub(r":\w+:`~?([^`]+)`", lambda m: m.group(1).split(".")[-1], text)
    return text.replace("``", "")


def _field_docs() -> dict[str, str]:
    """Return each field's line of the ``Attributes:`` section of ``TrainArgs``' docstring."""
    doc = inspect.cleandoc(TrainArgs.__doc__ or "")
    section = doc.split("Attributes:", 1)[1] if "Attributes:" in doc else ""
    docs: dict[str, str] = {}
    name = None
    for line in section.splitlines():
        match = re.match(r"^    (\w+): (.*)$", line)
        if match:
            name, text = match.groups()
            docs[name] = text
        elif name is not None and line.startswith("        "):
            docs[name] += " " + line.strip()
        elif line.strip():
            break
    return {key: _plain(text) for key, text in docs.items()}


def _flag(field: dataclasses.Field[Any], default: Any) -> str:
    if "flag" in field.metadata:
        return str(field.metadata["flag"])
    name = field.name.replace("_", "-")
    return f"--no-{name}" if default is True else f"--{name}"


def _scalar_type(hint: Any) -> Any:
    """``int``, ``float`` or ``str`` of a hint (``X | None`` gives ``X``)."""
    args = [arg for arg in typing.get_args(hint) if arg is not type(None)]
    return args[0] if args else hint


def build_parser() -> argparse.ArgumentParser:
    """Return the parser: one option per :class:`TrainArgs` field, plus ``--resume``.

    A field ``x_y`` is ``--x-y`` (``metadata["flag"]`` where it differs); a ``bool``
    defaulting to False is a switch ``--x``, one defaulting to True a switch ``--no-x``; a
    ``list`` takes one or more values; a ``dict`` one or more ``KEY=VALUE`` (plain YAML
    values); ``metadata["choices"]`` restricts the values. The help is the field's line of
    the docstring, with the default. Options not given are absent from the namespace (the
    dataclass default applies), so ``--resume`` can tell what was given.
    """
    doc = __doc__ or ""
    parser = argparse.ArgumentParser(
        description=doc.splitlines()[0],
        epilog=doc[doc.index("Examples:") :],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    hints = typing.get_type_hints(TrainArgs)
    defaults = TrainArgs()
    docs = _field_docs()
    for field in dataclasses.fields(TrainArgs):
        hint, default = hints[field.name], getattr(defaults, field.name)
        flag = _flag(field, default)
        text = docs.get(field.name, "").replace("%", "%%")
        kwargs: dict[str, Any] = {"dest": field.name, "default": argparse.SUPPRESS}
        origin = typing.get_origin(hint)
        if hint is bool:
            kwargs["action"] = "store_false" if default else "store_true"
            if default:
                text = f"Turn off (default on): {text[:1].lower()}{text[1:]}"
        elif origin is list:
            kwargs.update(nargs="+", metavar=flag.lstrip("-").upper().replace("-", "_"))
        elif origin is dict:
            kwargs.update(nargs="+", metavar="KEY=VALUE")
        else:
            kwargs["type"] = _scalar_type(hint)
            if kwargs["type"] not in (int, float, str):
                raise TypeError(f"TrainArgs.{field.name}: no command-line form for {hint}")
            if default is not None:
                text += f" (default: {default})"
        if "choices" in field.metadata:
            kwargs["choices"] = list(field.metadata["choices"])
        parser.add_argument(flag, help=text, **kwargs)
    parser.add_argument(
        "--resume",
        metavar="RUN",
        default=None,
        help=f"continue the run folder RUN with its saved settings; only {_resume_flags()}"
        " apply (--timesteps: the new total)",
    )
    parser.add_argument(
        "--sweep",
        metavar="SWEEP.yml",
        default=None,
        help="run a grid of trainings on Ray Tune, then evaluate them all (see"
        ' policies.sb3.sweep; pip install -e ".[ray]"); rerun to resume it; other options'
        " apply to every trial",
    )
    parser.add_argument(
        "--trust-run",
        action="store_true",
        help="with --resume or --sweep: trust the run or sweep folder, i.e. load its pickles"
        " (a replay buffer, pickled model fields, Ray Tune's tuner.pkl), which run code when"
        " loaded; default: a replay buffer is left out (with a warning), and a pickled model"
        " field or a sweep to restore is refused",
    )
    parser.add_argument(
        "--ray-address",
        metavar="ADDR",
        default=None,
        help="with --sweep: the Ray cluster (auto, HOST:6379, ray://HOST:10001; default: a"
        " new local Ray instance, or RAY_ADDRESS if set)",
    )
    return parser


def _resume_flags() -> str:
    defaults = TrainArgs()
    fields = [f for f in dataclasses.fields(TrainArgs) if f.name in RESUME_OPTIONS]
    return ", ".join(_flag(f, getattr(defaults, f.name)) for f in fields)


def parse_args(argv: Sequence[str] | None = None) -> tuple[str | None, dict[str, Any]]:
    """Parse the command line.

    Returns:
        ``(resume, values)``: the run folder of ``--resume`` (None for a new run) and the
        :class:`TrainArgs` fields given on the command line (``KEY=VALUE`` lists parsed).

    Raises:
        ValueError: On a bad ``KEY=VALUE`` (the message names the option).
        SystemExit: On a usage error (argparse's message and exit status 2), e.g. a
            ``--resume`` with options other than :data:`RESUME_OPTIONS`.
    """
    command = parse_command_line(argv)
    return command.resume, command.values


@dataclasses.dataclass
class CommandLine:
    """The parsed command line of ``train.py``.

    Attributes:
        resume: The run folder of ``--resume`` (None for a new run).
        values: The :class:`TrainArgs` fields given (``KEY=VALUE`` lists parsed).
        sweep: The sweep file of ``--sweep`` (None: one run).
        ray_address: ``--ray-address`` (None: a local Ray instance).
        trust_run: ``--trust-run``: the run or sweep folder's pickles may be loaded.
    """

    resume: str | None
    values: dict[str, Any]
    sweep: str | None = None
    ray_address: str | None = None
    trust_run: bool = False


def parse_command_line(argv: Sequence[str] | None = None) -> CommandLine:
    """Parse the command line, ``--sweep`` and ``--ray-address`` included.

    Raises:
        ValueError: On a bad ``KEY=VALUE`` (the message names the option).
        SystemExit: On a usage error (argparse's message and exit status 2), e.g. a
            ``--resume`` with options other than :data:`RESUME_OPTIONS`, ``--ray-address``
            without ``--sweep``, or ``--sweep`` with ``--resume`` or ``--runs-dir``.
    """
    parser = build_parser()
    namespace = vars(parser.parse_args(argv))
    run = namespace.pop("resume")
    sweep = namespace.pop("sweep")
    ray_address = namespace.pop("ray_address")
    trust_run = bool(namespace.pop("trust_run"))
    if trust_run and run is None and sweep is None:
        parser.error("--trust-run applies to --resume RUN and --sweep (a new run loads nothing)")
    if ray_address is not None and sweep is None:
        parser.error("--ray-address needs --sweep (one run trains on this machine)")
    if namespace.get("shadowing_config") and not namespace.get("shadowing") and run is None:
        raise ValueError(
            "--shadowing-config needs --shadowing (it sets the wrapper's filter); add"
            " --shadowing or leave it out"
        )
    if sweep is not None:
        if run is not None:
            parser.error(
                "--sweep and --resume exclude each other; to resume a sweep, run the same"
                " --sweep command again"
            )
        if "runs_dir" in namespace:
            parser.error("--runs-dir does not apply to --sweep (storage_path: in the sweep file)")
    hints = typing.get_type_hints(TrainArgs)
    defaults = TrainArgs()
    values: dict[str, Any] = {}
    for field in dataclasses.fields(TrainArgs):
        if field.name not in namespace:
            continue
        value = namespace[field.name]
        if typing.get_origin(hints[field.name]) is dict:
            value = parse_assignments(value, _flag(field, getattr(defaults, field.name)))
        values[field.name] = value
    if run is not None:
        extra = [
            _flag(f, getattr(defaults, f.name))
            for f in dataclasses.fields(TrainArgs)
            if f.name in values and f.name not in RESUME_OPTIONS
        ]
        if extra:
            parser.error(
                f"--resume continues with the run's saved settings, not {', '.join(extra)};"
                f" only {_resume_flags()} apply (--timesteps: the new total)"
            )
    if values.get("seed", 0) < 0:
        parser.error(f"--seed must be >= 0 (a reset seed), got {values['seed']}")
    return CommandLine(run, values, sweep, ray_address, trust_run)


def _one_line(exc: BaseException) -> str:
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def _main_sweep(command: CommandLine) -> int:
    """Run (or resume) a sweep; print its results table and folder; return the exit status."""
    from policies.sb3.sweep import load_sweep, run_sweep

    assert command.sweep is not None  # only called for --sweep
    try:
        sweep = load_sweep(command.sweep, command.values)
        if command.ray_address is not None:
            from policies.evaluation.ray_backend import check_address

            check_address(command.ray_address)
        result = run_sweep(sweep, command.ray_address, trust_run=command.trust_run)
    except (ValueError, FileNotFoundError, ConnectionError, ModuleNotFoundError) as exc:
        print(f"error: --sweep {command.sweep}: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C before Ray Tune took over the signal
        print("SIGINT: the sweep stopped; run the same command again to resume it", file=sys.stderr)
        return 128 + signal.SIGINT
    if result.table:
        print(result.table)
    for line in result.errors:
        print(f"error: {line}", file=sys.stderr)
    if result.interrupted is not None:
        print(
            f"{signal.Signals(result.interrupted).name}: the sweep stopped"
            f" ({len(result.trials)} trial(s) finished); run the same command again to resume"
            " it",
            file=sys.stderr,
        )
    elif result.errors:
        print(
            f"{len(result.errors)} trial(s) failed; run the same command again to retry them",
            file=sys.stderr,
        )
    print(result.folder)
    if result.interrupted is not None:
        return 128 + result.interrupted
    return 1 if result.errors else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Train a new run (or resume one, or run a sweep) and print its folder; return the status."""
    try:
        command = parse_command_line(argv)
        run, values = command.resume, command.values
        if command.sweep is not None:
            return _main_sweep(command)
        args = TrainArgs(**values) if run is None else None
    except ValueError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    with stop_on_signals() as stop:
        try:
            if run is not None:
                run_dir = resume(
                    run,
                    timesteps=values.get("timesteps"),
                    n_envs=values.get("n_envs"),
                    device=values.get("device"),
                    progress_bar=values.get("progress_bar"),
                    stop=stop,
                    trust_run=command.trust_run,
                )
            else:
                assert args is not None  # built above for a new run
                run_dir = train(args, stop=stop)
        except TrainingInterrupted as exc:
            print(exc, file=sys.stderr)
            if exc.run_dir is not None:
                print(exc.run_dir)
            return exc.exit_code
        except KeyboardInterrupt:
            return stop.exit_code
        except (ValueError, FileNotFoundError) as exc:
            print(f"error: {_one_line(exc)}", file=sys.stderr)
            return 2
    print(run_dir)
    return 0
