"""Plot the learning curves of train.py runs: plain PPO vs PPO with a filter's rows blanked.

Each run folder holds ``evaluations.csv`` (the periodic evaluation: fixed seeds,
deterministic actions) and Monitor CSVs (every training episode). The figure shows, per
system (plain, shadowing: every filtered row blanked, reach: ``--blank out_of_reach``, only
the out-of-reach rows blanked), the mean over the runs (seeds) and every run as a thin line:
the evaluation reward, goal and collision rates and RMS jerk, and the training episode reward
(binned by timesteps); with ``--monitor-rates`` also the training episodes' goal and
collision rates (binned; the Monitor's ``goal_reached`` and ``crashed`` columns).

Example:
    python scripts/rl_v0_learning_curves.py runs/* --out docs/rl/learning_curves.png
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

COLORS = {"plain": "tab:blue", "shadowing": "tab:red", "reach": "tab:green"}
LABELS = {
    "plain": "PPO (plain)",
    "shadowing": "PPO + risk shadowing",
    "reach": "PPO + reach-only filter",
}


def kind_of(run: Path) -> str:
    """Return ``plain``, ``shadowing`` or ``reach`` from a run's ``args.yml``.

    As :func:`policies.sb3.training.run_kind` (without importing the training stack): a run
    from before the ``blank`` option blanked every filtered agent.
    """
    args = yaml.safe_load((run / "args.yml").read_text())
    if not args.get("shadowing"):
        return "plain"
    return "reach" if args.get("blank", "filtered") == "out_of_reach" else "shadowing"


def read_evaluations(run: Path) -> dict[str, np.ndarray]:
    """Return the columns of a run's ``evaluations.csv`` as float arrays."""
    with open(run / "evaluations.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    return {key: np.array([float(r[key]) for r in rows]) for key in rows[0]}


def read_monitor(run: Path, column: str = "r") -> tuple[np.ndarray, np.ndarray]:
    """Return ``(cumulative timesteps, column)`` per training episode, in wall-clock order.

    ``column`` is a Monitor CSV column: ``r`` (reward), or an info keyword such as
    ``goal_reached`` or ``crashed`` (``True``/``False`` read as 1/0).
    """
    lengths, values, times = [], [], []
    for path in sorted(glob.glob(str(run / "monitor" / "*.monitor.csv"))):
        with open(path, newline="") as handle:
            header = yaml.safe_load(handle.readline().lstrip("#"))
            for row in csv.DictReader(handle):
                lengths.append(int(row["l"]))
                text = row[column]
                values.append(float(text == "True") if text in ("True", "False") else float(text))
                times.append(header["t_start"] + float(row["t"]))
    order = np.argsort(times, kind="stable")
    return np.cumsum(np.array(lengths)[order]), np.array(values)[order]


def binned(x: np.ndarray, y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Return the mean of ``y`` in each bin of ``x`` (NaN for empty bins)."""
    index = np.digitize(x, edges[1:-1])
    return np.array(
        [y[index == k].mean() if np.any(index == k) else np.nan for k in range(len(edges) - 1)]
    )


def plot(
    runs: Sequence[Path],
    out: Path,
    bins: int = 50,
    title: str = "PPO",
    monitor_rates: bool = False,
) -> None:
    """Write the learning-curve figure of ``runs`` to ``out``.

    Args:
        runs: Run folders of train.py (each with ``evaluations.csv``).
        out: The figure file.
        bins: Timestep bins of the training-episode panels.
        title: Start of the figure title.
        monitor_rates: Add a panel with the training episodes' goal and collision rates.
    """
    groups: dict[str, list[Path]] = {kind: [] for kind in COLORS}
    for run in runs:
        groups[kind_of(run)].append(run)
    # the interval of the title: the first gap of the first run with two evaluations
    gaps = [np.diff(read_evaluations(run)["timesteps"]) for run in runs]
    interval = next((int(g[0]) for g in gaps if g.size), 0)
    fig, axes = plt.subplots(
        1, 5 if monitor_rates else 4, figsize=(23.5 if monitor_rates else 19, 4.4)
    )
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
        # the mean at the timesteps every run evaluated at (a run stopped early, resumed or
        # still training may lack some); each run's thin line shows all of its own
        steps = np.array(sorted(set.intersection(*(set(e["timesteps"]) for e in evaluations))))
        for ax, key, style, panel_title in panels:
            for e in evaluations:
                ax.plot(e["timesteps"], e[key], style, color=color, alpha=0.25, lw=0.8)
            curves = [e[key][np.searchsorted(e["timesteps"], steps)] for e in evaluations]
            mean = np.mean(curves, axis=0)
            ax.plot(
                steps,
                mean,
                style,
                marker="o",
                ms=3,
                color=color,
                lw=2,
                label=label if style == "-" else None,
            )
            if panel_title is not None:
                ax.set_title(panel_title)
        monitors = [read_monitor(run) for run in members]
        total = max(
            max(int(e["timesteps"][-1]) for e in evaluations),
            max(int(steps_[-1]) if steps_.size else 0 for steps_, _ in monitors),
        )
        edges = np.linspace(0, total, bins + 1)
        centers = 0.5 * (edges[1:] + edges[:-1])
        curves = [binned(*monitor, edges) for monitor in monitors]
        for curve in curves:
            axes[3].plot(centers, curve, color=color, alpha=0.25, lw=0.8)
        axes[3].plot(centers, np.nanmean(curves, axis=0), color=color, lw=2, label=label)
        axes[3].set_title("training episode reward (binned, stochastic actions)")
        if monitor_rates:
            for column, style in (("goal_reached", "-"), ("crashed", "--")):
                curves = [binned(*read_monitor(run, column), edges) for run in members]
                for curve in curves:
                    axes[4].plot(centers, curve, style, color=color, alpha=0.25, lw=0.8)
                axes[4].plot(centers, np.nanmean(curves, axis=0), style, color=color, lw=2)
            axes[4].set_title("training goal rate (solid), collision rate (dashed)")
            axes[4].set_ylim(-0.03, 1.03)
    axes[1].set_ylim(-0.03, 1.03)
    for ax in axes:
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:.0f}k"))
        ax.set_xlabel("timesteps")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower right")
    fig.suptitle(
        f"{title}: mean over seeds (thin lines: each seed); evaluation every"
        f" {interval} steps, deterministic actions"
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
    parser.add_argument(
        "--monitor-rates",
        action="store_true",
        help="add a panel with the training episodes' goal and collision rates",
    )
    args = parser.parse_args(argv)
    runs = [run for run in args.runs if (run / "evaluations.csv").is_file()]
    plot(runs, args.out, args.bins, args.title, args.monitor_rates)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
