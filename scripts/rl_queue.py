"""Run the RL comparison's training queue, one run per core, resuming across sessions.

The queue is every (arm, seed) of ``--arms`` x ``--seeds`` with one recipe (``RECIPE``: DQN with
the ego-attention extractor on ``rs_gym/intersection-dense-v1``, left route, randomized, the
flow of ``--flow``; the same budget and hyperparameters for every arm). For each entry, in
queue order, a run folder under ``experiments/dense_v1/runs`` with that arm, seed and flow is
looked up: finished, it is skipped; unfinished (a machine that stopped), it is continued with
``train.py --resume FOLDER --trust-run`` (our own folders); missing, it is started. At most
``--jobs`` run at once, under ``nice``; each writes its log next to its folder. Stop it at any
time (SIGINT/SIGTERM reach the runs, which save a checkpoint); start it again to go on.

Run: ``python scripts/rl_queue.py --arms plain shadowing reach mask --seeds 0 1 2 3 4``.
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

from policies.sb3.training import run_kind

ROOT = Path("experiments/dense_v1/runs")
ARM_FLAGS = {
    "plain": [],
    "shadowing": ["--shadowing"],
    "reach": ["--shadowing", "--blank", "out_of_reach"],
    "mask": ["--shadowing", "--blank", "random"],
}
RECIPE = [
    "--env", "dense-v1", "--scenario", "left", "--randomize", "--algo", "dqn",
    "--extractor", "attention", "--eval-freq", "5000", "--eval-episodes", "20",
    "--checkpoint-freq", "10000", "--torch-threads", "1", "--no-progress-bar",
]  # fmt: skip


def find(arm: str, seed: int, flow: str) -> tuple[Path | None, bool]:
    """The run folder of (arm, seed, flow) and whether it is finished."""
    for folder in sorted(ROOT.glob("*")):
        path = folder / "args.yml"
        if not path.exists():
            continue
        args = yaml.safe_load(path.read_text())
        options = args.get("env_options", {})
        if (run_kind(args), int(args["seed"]), options.get("flow_rate")) == (arm, seed, flow):
            return folder, (folder / "model.zip").exists()
    return None, False


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", nargs="+", default=list(ARM_FLAGS), choices=list(ARM_FLAGS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--flow", default="light")
    parser.add_argument("--timesteps", type=int, default=150_000)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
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
    ROOT.mkdir(parents=True, exist_ok=True)
    for arm, seed in queue:
        folder, finished = find(arm, seed, args.flow)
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
            cmd = [*RECIPE, *ARM_FLAGS[arm], "--seed", str(seed), "--timesteps"]
            cmd += [str(args.timesteps), "--env-options", f"flow_rate={args.flow}"]
            cmd += ["--runs-dir", str(ROOT)]
        log = ROOT.parent / "logs" / f"{arm}_{seed}_{args.flow}.log"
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
