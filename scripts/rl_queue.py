"""Run the RL comparison's training queue, one run per core, resuming across sessions.

The queue is every (arm, seed) of ``--arms`` x ``--seeds`` with one recipe (``RECIPE``: the
ego-attention extractor on ``rs_gym/intersection-dense-v1``, left route, randomized, the flow
of ``--flow``, the learner ``--algo`` with ``--hp`` overrides and the env options
``--env-options``; the same budget and hyperparameters for every arm). For each entry, in
queue order, a run folder under ``ROOT/runs`` (``--root``) with that arm, seed, algorithm, env
options and ``--hp`` is looked up: finished, it is skipped; unfinished (a machine that
stopped), it is continued with ``train.py --resume FOLDER --trust-run`` (our own folders);
missing, it is started. At most ``--jobs`` run at once, under ``nice``; each writes its log to
``ROOT/logs``. Stop it at any time (SIGINT/SIGTERM reach the runs, which save a checkpoint);
start it again to go on.

Run: ``python scripts/rl_queue.py --root experiments/comparison --algo qrdqn --hp n_steps=3
buffer_size=100000 gamma=0.99 --env-options observation_turns=true --timesteps 100000 --arms
plain shadowing reach mask --seeds 1 2 3 4 5`` (the comparison of ``docs/rl/dense_v1.md``).
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from policies.sb3.config import parse_assignments
from policies.sb3.training import pack_replay_buffer, run_kind

ARM_FLAGS = {
    "plain": [],
    "shadowing": ["--shadowing"],
    "reach": ["--shadowing", "--blank", "out_of_reach"],
    "mask": ["--shadowing", "--blank", "random"],
}
RECIPE = [
    "--env", "dense-v1", "--scenario", "left", "--randomize",
    "--extractor", "attention", "--eval-freq", "5000", "--eval-episodes", "20",
    "--checkpoint-freq", "10000", "--torch-threads", "1", "--no-progress-bar",
]  # fmt: skip


def find(
    runs: Path, arm: str, seed: int, algo: str, options: dict[str, Any], hp: dict[str, Any]
) -> tuple[Path | None, bool]:
    """The run folder of (arm, seed, algo, env options, hp) under ``runs``; is it finished."""
    for folder in sorted(runs.glob("*")):
        path = folder / "args.yml"
        if not path.exists():
            continue
        args = yaml.safe_load(path.read_text())
        key = (run_kind(args), int(args["seed"]), args["algo"], args.get("env_options", {}))
        if key == (arm, seed, algo, options) and args.get("hp", {}) == hp:
            return folder, (folder / "model.zip").exists()
    return None, False


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", nargs="+", default=list(ARM_FLAGS), choices=list(ARM_FLAGS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--flow", default="light")
    parser.add_argument("--timesteps", type=int, default=150_000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--root", type=Path, default=Path("experiments/dense_v1"))
    parser.add_argument("--algo", default="dqn")
    parser.add_argument("--hp", nargs="*", default=[], metavar="KEY=VALUE")
    parser.add_argument("--env-options", nargs="*", default=[], metavar="KEY=VALUE")
    parser.add_argument("--pack", action="store_true", help="pack the unfinished runs, run none")
    args = parser.parse_args()
    if args.pack:
        for folder in sorted((args.root / "runs").glob("*")):
            if (folder / "args.yml").exists() and not (folder / "model.zip").exists():
                print("\n".join(str(path) for path in pack_replay_buffer(folder)), flush=True)
        return
    options = {"flow_rate": args.flow, **parse_assignments(args.env_options, "--env-options")}
    hp = parse_assignments(args.hp)
    runs = args.root / "runs"
    queue = [(arm, seed) for seed in args.seeds for arm in args.arms]
    running: list[subprocess.Popen[bytes]] = []

    def stop(signum: int, _frame: Any) -> None:
        for proc in running:
            proc.send_signal(signum)
        for proc in running:
            proc.wait()
        sys.exit(128 + signum)

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    runs.mkdir(parents=True, exist_ok=True)
    for arm, seed in queue:
        folder, finished = find(runs, arm, seed, args.algo, options, hp)
        if finished:
            print(f"{arm} seed {seed}: finished ({folder})", flush=True)
            continue
        while len(running) >= args.jobs:
            running = [p for p in running if p.poll() is None]
            time.sleep(5)
        if folder is not None:
            cmd = ["--resume", str(folder), "--trust-run", "--timesteps", str(args.timesteps)]
            cmd += ["--no-progress-bar"]
        else:
            cmd = [*RECIPE, "--algo", args.algo, *ARM_FLAGS[arm], "--seed", str(seed)]
            cmd += ["--timesteps", str(args.timesteps), "--runs-dir", str(runs)]
            cmd += ["--env-options", f"flow_rate={args.flow}", *args.env_options]
            if args.hp:
                cmd += ["--hp", *args.hp]
        log = args.root / "logs" / f"{arm}_{seed}_{args.flow}.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        print(f"{arm} seed {seed}: {'resume' if folder else 'start'} -> {log}", flush=True)
        with log.open("ab") as out:
            running.append(
                subprocess.Popen(["nice", sys.executable, "train.py", *cmd], stdout=out, stderr=out)
            )
        time.sleep(2)  # distinct run-folder timestamps
    for proc in running:
        proc.wait()


if __name__ == "__main__":
    main()
