"""Learning curves of the manifest's runs: success against steps, per arm, over seeds.

Reads every run's ``evaluations.csv`` (the periodic deterministic evaluation during training:
``goal_rate`` is the success rate, an episode ends at the goal or a collision) and draws, per
arm, the mean over seeds with a 95 % interval (Student's t over seeds, ``scipy.stats``) of the
success and collision rates. Prints, per arm, the steps at which the mean success first
reaches ``--target`` (and per seed).

Run: ``python scripts/rl_curves.py [--manifest experiments/dense_v1/manifest.yml]
[--out docs/rl/dense_v1/learning_curves.png]``.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import yaml
from scipy import stats

COLORS = {"plain": "tab:blue", "shadowing": "tab:red", "reach": "tab:green", "mask": "tab:gray"}


def curve(folder: Path) -> dict[str, np.ndarray]:
    with (folder / "evaluations.csv").open() as f:
        rows = list(csv.DictReader(f))
    return {
        key: np.array([float(r[key]) for r in rows])
        for key in ("timesteps", "goal_rate", "collision_rate")
    }


def first_reach(steps: np.ndarray, values: np.ndarray, target: float) -> float:
    hit = np.nonzero(values >= target)[0]
    return float(steps[hit[0]]) if hit.size else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--manifest", type=Path, default=Path("experiments/dense_v1/manifest.yml"))
    parser.add_argument("--out", type=Path, default=Path("docs/rl/dense_v1/learning_curves.png"))
    parser.add_argument("--target", type=float, default=0.8)
    args = parser.parse_args()
    runs = yaml.safe_load(args.manifest.read_text())["runs"]
    arms: dict[str, list[dict[str, np.ndarray]]] = {}
    for entry in runs:
        arms.setdefault(entry["arm"], []).append(curve(args.manifest.parent / entry["folder"]))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
    for arm, curves in sorted(arms.items()):
        n = min(len(c["timesteps"]) for c in curves)
        steps = curves[0]["timesteps"][:n]
        for ax, key in zip(axes, ("goal_rate", "collision_rate"), strict=True):
            values = np.stack([c[key][:n] for c in curves])
            mean = values.mean(axis=0)
            ax.plot(steps, mean, color=COLORS.get(arm), label=f"{arm} ({len(curves)} seeds)")
            if len(curves) > 1:
                sem = stats.sem(values, axis=0)
                half = sem * stats.t.ppf(0.975, len(curves) - 1)
                ax.fill_between(steps, mean - half, mean + half, color=COLORS.get(arm), alpha=0.2)
        mean_success = np.stack([c["goal_rate"][:n] for c in curves]).mean(axis=0)
        per_seed = [first_reach(c["timesteps"], c["goal_rate"], args.target) for c in curves]
        reached = first_reach(steps, mean_success, args.target)
        print(
            f"{arm}: mean success first >= {args.target} at {reached:.0f} steps;"
            f" per seed {per_seed}"
        )
    for ax, title in zip(axes, ("success rate", "collision rate"), strict=True):
        ax.set_title(f"{title} (deterministic evaluation during training)")
        ax.set_xlabel("timesteps")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0].axhline(args.target, color="k", lw=0.8, ls=":")
    axes[0].legend(loc="lower right")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)


if __name__ == "__main__":
    main()
