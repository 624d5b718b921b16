"""Train a stable-baselines3 agent on an rs-gym env, with or without risk shadowing.

Hyperparameters come from ``hyperparams/<algo>.yml`` (keyed by env id, with a ``default:``
entry) and ``--hp key=value`` overrides; each run writes a folder under ``runs/`` (model,
resolved arguments and hyperparameters, Monitor CSVs, TensorBoard logs, checkpoints,
evaluations), see :mod:`policies.sb3_train`.

Examples:
    python train.py --scenario truck_obstruction --randomize --timesteps 100000
    python train.py --scenario truck_obstruction --randomize --shadowing --seed 1
    python train.py --algo sac --scenario all --randomize --hp learning_rate=1e-4
    python train.py --resume runs/intersection-v0__ppo__plain__0__20261213-101500
    python evaluate.py --scenarios truck_obstruction --policies sb3:runs/<run> --randomize

The run folder is created only once everything validates. SIGINT (Ctrl-C) and SIGTERM stop
training at the next step and save a checkpoint (model, replay buffer, step count) that
``--resume`` continues; a second signal stops at once (still saving a checkpoint).

Exit status:
    0    the run reached its timesteps (model.zip written); its folder is printed
    2    bad input: one line ``error: ...`` on stderr naming the option, key or file
    130  stopped by SIGINT, 143 stopped by SIGTERM (128 + signal number): the folder is
         printed and ``python train.py --resume RUN`` continues it
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from policies.sb3 import TrainArgs, parse_assignments, resume, train
from policies.sb3_config import ALGOS
from policies.sb3_train import TrainingInterrupted, stop_on_signals
from rs_gym.registration import SHORT_NAMES


def parse_args(argv: Sequence[str] | None = None) -> tuple[argparse.Namespace, TrainArgs]:
    """Parse the command line; return it and the new run's arguments (its defaults filled).

    Raises:
        ValueError: On a bad value (``--hp``, ``--shadowing-config``, ``--device``, ...);
            the message names the option or key.
        SystemExit: On a usage error (argparse's message and exit status 2).
    """
    defaults = TrainArgs()
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog=__doc__[__doc__.index("Exit status:") :],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add = parser.add_argument
    add("--algo", choices=sorted(ALGOS), default=defaults.algo, help="algorithm (%(default)s)")
    add(
        "--env",
        default=defaults.env,
        help=f"env: {', '.join(SHORT_NAMES)} or a gymnasium id (%(default)s)",
    )
    add(
        "--scenario",
        nargs="+",
        default=[],
        help="scenario(s); several, or 'all', are a mixture drawn per episode"
        " (default: the env's default scenario)",
    )
    add("--randomize", action="store_true", help="perturb starts and speeds every episode")
    add("--shadowing", action="store_true", help="wrap with RiskShadowingObservation")
    add(
        "--shadowing-config",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="ShadowingConfig fields, e.g. margin=0.5 horizon=6",
    )
    add("--timesteps", type=int, default=None, help=f"total timesteps ({defaults.timesteps})")
    add("--seed", type=int, default=defaults.seed, help="seed (%(default)s)")
    add("--n-envs", type=int, default=None, help="parallel envs, SubprocVecEnv when > 1 (1)")
    add("--device", default=None, help="torch device: cpu, cuda, auto (cpu)")
    add(
        "--hp",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="hyperparameter overrides as plain YAML values, e.g. learning_rate=1e-4 n_steps=256",
    )
    add("--hyperparams-file", default=None, help="YAML file (default hyperparams/<algo>.yml)")
    add("--runs-dir", default=defaults.runs_dir, help="parent of the run folder (%(default)s)")
    add(
        "--eval-freq",
        type=int,
        default=defaults.eval_freq,
        help="steps between evaluations, 0: none (%(default)s)",
    )
    add(
        "--eval-episodes",
        type=int,
        default=defaults.eval_episodes,
        help="episodes per evaluation (%(default)s)",
    )
    add(
        "--checkpoint-freq",
        type=int,
        default=defaults.checkpoint_freq,
        help="steps between checkpoints, 0: none (%(default)s)",
    )
    add("--torch-threads", type=int, default=defaults.torch_threads, help="(%(default)s)")
    add("--no-progress-bar", action="store_true", help="hide the progress bar")
    add("--verbose", type=int, default=defaults.verbose, help="SB3 verbosity (%(default)s)")
    add(
        "--resume",
        default=None,
        metavar="RUN",
        help="continue the run folder RUN with its saved settings (--timesteps: new total)",
    )
    ns = parser.parse_args(argv)
    try:
        args = TrainArgs(
            algo=ns.algo,
            env=ns.env,
            scenarios=list(ns.scenario),
            randomize=ns.randomize,
            shadowing=ns.shadowing,
            shadowing_config=parse_assignments(ns.shadowing_config, "--shadowing-config"),
            timesteps=ns.timesteps if ns.timesteps is not None else defaults.timesteps,
            seed=ns.seed,
            n_envs=ns.n_envs if ns.n_envs is not None else defaults.n_envs,
            device=ns.device if ns.device is not None else defaults.device,
            hp=parse_assignments(ns.hp),
            hyperparams_file=ns.hyperparams_file,
            runs_dir=ns.runs_dir,
            eval_freq=ns.eval_freq,
            eval_episodes=ns.eval_episodes,
            checkpoint_freq=ns.checkpoint_freq,
            torch_threads=ns.torch_threads,
            progress_bar=not ns.no_progress_bar,
            verbose=ns.verbose,
        )
    except TypeError as exc:
        raise ValueError(str(exc)) from None
    if ns.resume is not None and (
        ns.hp or ns.shadowing or ns.randomize or ns.scenario or ns.shadowing_config
    ):
        parser.error(
            "--resume continues with the run's saved settings; only --timesteps (new total),"
            " --n-envs, --device and --no-progress-bar apply"
        )
    return ns, args


def _one_line(exc: BaseException) -> str:
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def main(argv: Sequence[str] | None = None) -> int:
    """Train a new run (or resume one) and print its folder; return the exit status."""
    try:
        ns, args = parse_args(argv)
    except ValueError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    with stop_on_signals() as stop:
        try:
            if ns.resume is not None:
                run_dir = resume(
                    ns.resume,
                    timesteps=ns.timesteps,
                    n_envs=ns.n_envs,
                    device=ns.device,
                    progress_bar=False if ns.no_progress_bar else None,
                    stop=stop,
                )
            else:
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


if __name__ == "__main__":
    sys.exit(main())
