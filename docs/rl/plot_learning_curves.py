"""Plot the learning curves of train.py runs: plain PPO vs PPO with risk shadowing.

Each run folder holds ``evaluations.csv`` (the periodic evaluation: fixed seeds,
deterministic actions) and Monitor CSVs (every training episode). The figure shows, per
system, the mean over the runs (seeds) and every run as a thin line: the evaluation reward,
goal and collision rates and RMS jerk, and the training episode reward (binned by
timesteps).

Example:
    python docs/rl/plot_learning_curves.py runs/* --out docs/rl/learning_curves.png
"""

from __future__ import annotations

import argparse
import csv
import glob
import sys
from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import yaml
from matplotlib.ticker import FuncFormatter

COLORS = {"plain": "tab:blue", "shadowing": "tab:red"}
LABELS = {"plain": "PPO (plain)", "shadowing": "PPO + risk shadowing"}


def read_evaluations(run: Path) -> dict[str, np.ndarray]:
    """Return the columns of a run's ``evaluations.csv`` as float arrays."""
    with open(run / "evaluations.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    return {key: np.array([float(r[key]) for r in rows]) for key in rows[0]}


def read_monitor(run: Path) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(cumulative timesteps, reward)`` per training episode, in wall-clock order."""
    lengths, rewards, times = [], [], []
    for path in sorted(glob.glob(str(run / "monitor" / "*.monitor.csv"))):
        with open(path, newline="") as handle:
            header = yaml.safe_load(handle.readline().lstrip("#"))
            for row in csv.DictReader(handle):
                lengths.append(int(row["l"]))
                rewards.append(float(row["r"]))
                times.append(header["t_start"] + float(row["t"]))
    order = np.argsort(times, kind="stable")
    return np.cumsum(np.array(lengths)[order]), np.array(rewards)[order]


def binned(x: np.ndarray, y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Return the mean of ``y`` in each bin of ``x`` (NaN for empty bins)."""
    index = np.digitize(x, edges[1:-1])
    return np.array(
        [y[index == k].mean() if np.any(index == k) else np.nan for k in range(len(edges) - 1)]
    )


def plot(runs: Sequence[Path], out: Path, bins: int = 50, title: str = "PPO") -> None:
    """Write the learning-curve figure of ``runs`` to ``out``."""
    groups: dict[str, list[Path]] = {"plain": [], "shadowing": []}
    for run in runs:
        args = yaml.safe_load((run / "args.yml").read_text())
        groups["shadowing" if args["shadowing"] else "plain"].append(run)
    fig, axes = plt.subplots(1, 4, figsize=(19, 4.4))
    panels = (
        (axes[0], "mean_reward", "-", "eval episode reward"),
        (axes[1], "goal_rate", "-", "eval goal rate (solid), collision rate (dashed)"),
        (axes[1], "collision_rate", "--", None),
        (axes[2], "rms_jerk", "-", "eval RMS jerk [m/s³]"),
    )
    for kind, members in groups.items():
        if not members:
            continue
        color, label = COLORS[kind], f"{LABELS[kind]} (n={len(members)})"
        evaluations = [read_evaluations(run) for run in members]
        common = min(len(e["timesteps"]) for e in evaluations)  # runs still training: cut
        steps = evaluations[0]["timesteps"][:common]
        for ax, key, style, panel_title in panels:
            curves = [e[key][:common] for e in evaluations]
            for curve in curves:
                ax.plot(steps, curve, style, color=color, alpha=0.25, lw=0.8)
            mean = np.mean(curves, axis=0)
            ax.plot(steps, mean, style, color=color, lw=2, label=label if style == "-" else None)
            if panel_title is not None:
                ax.set_title(panel_title)
        total = max(int(e["timesteps"][-1]) for e in evaluations)
        edges = np.linspace(0, total, bins + 1)
        centers = 0.5 * (edges[1:] + edges[:-1])
        curves = [binned(*read_monitor(run), edges) for run in members]
        for curve in curves:
            axes[3].plot(centers, curve, color=color, alpha=0.25, lw=0.8)
        axes[3].plot(centers, np.nanmean(curves, axis=0), color=color, lw=2, label=label)
        axes[3].set_title("training episode reward (binned, stochastic actions)")
    axes[1].set_ylim(-0.03, 1.03)
    for ax in axes:
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:.0f}k"))
        ax.set_xlabel("timesteps")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower right")
    fig.suptitle(
        f"{title}: mean over seeds (thin lines: each seed); evaluation every"
        f" {int(steps[1] - steps[0]) if len(steps) > 1 else 0} steps, deterministic actions"
    )
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the command line and write the figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders of train.py")
    parser.add_argument("--out", type=Path, default=Path("docs/rl/learning_curves.png"))
    parser.add_argument("--bins", type=int, default=50, help="timestep bins of the reward")
    parser.add_argument("--title", default="PPO on randomized truck_obstruction")
    args = parser.parse_args(argv)
    runs = [run for run in args.runs if (run / "evaluations.csv").is_file()]
    plot(runs, args.out, args.bins, args.title)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
