"""Aggregate an ``evaluate.py`` run over training seeds into the markdown table of docs/rl.

``evaluate.py`` reports one row per policy; a trained system (PPO plain, PPO + shadowing,
PPO + reach-only) is several policies ``sb3:RUN``, one per training seed. This script groups
the runs by what they observed (plain, ``--shadowing``, or ``--shadowing --blank
out_of_reach``, the reach-only filter; read from each run's ``args.yml``) and reports, per
system, the mean over seeds of each seed's episode mean, with the min to max over seeds; the
hand-written Risk Maps agents have no training seed and get the episode mean (rates with
their 95 % Wilson interval over the episodes).

Example:
    python scripts/rl_v0_results_table.py results/rl_truck_obstruction/episodes.csv
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from policies.evaluation.stats import wilson_interval

METRICS = (
    ("goal_reached", "goal rate"),
    ("collided", "collision rate"),
    ("rms_jerk", "RMS jerk [m/s³]"),
    ("time_to_goal", "time to goal [s]"),
    ("accel_sign_changes", "accel. sign changes"),
)
#: Further columns of ``--more`` (comfort and safety margin).
MORE_METRICS = (
    ("max_abs_accel", "max abs. accel. [m/s²]"),
    ("min_gap", "min gap [m]"),
)
SYSTEM_NAMES = {
    "risk-maps": "Risk Maps",
    "risk-maps-shadowing": "Risk Maps + shadowing",
    "plain": "PPO",
    "shadowing": "PPO + shadowing",
    "reach": "PPO + reach-only",
}


def _value(text: str) -> float:
    if text in ("True", "False"):
        return float(text == "True")
    return float(text) if text else math.nan


def per_policy(
    rows: list[dict[str, str]], metrics: Sequence[tuple[str, str]] = METRICS
) -> dict[str, dict[str, float]]:
    """Return, per policy, the episode mean of every metric (NaN-ignoring) and the count."""
    groups: dict[str, list[dict[str, str]]] = {}
    for row in rows:
        groups.setdefault(row["policy"], []).append(row)
    result = {}
    for policy, members in groups.items():
        entry = {"episodes": float(len(members))}
        for key, _ in metrics:
            values = np.array([_value(m[key]) for m in members])
            finite = values[np.isfinite(values)]
            entry[key] = float(finite.mean()) if finite.size else math.nan
        result[policy] = entry
    return result


def system_of(policy: str) -> str:
    """Return the system of a policy: its name, or plain/shadowing/reach for ``sb3:RUN``.

    A run from before the ``blank`` option (no ``blank`` in ``args.yml``) blanked every
    filtered agent: ``shadowing``.
    """
    if not policy.startswith("sb3:"):
        return policy
    args = yaml.safe_load((Path(policy[4:]) / "args.yml").read_text())
    if not args.get("shadowing"):
        return "plain"
    return "reach" if args.get("blank", "filtered") == "out_of_reach" else "shadowing"


def _fmt(values: list[float], digits: int) -> str:
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return "n/a"
    mean = float(np.mean(finite))
    if len(values) == 1:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ({min(finite):.{digits}f} to {max(finite):.{digits}f})"


def table(rows: list[dict[str, str]], metrics: Sequence[tuple[str, str]] = METRICS) -> str:
    """Return the markdown summary table and the per-run table (run folders by name only)."""
    policies = per_policy(rows, metrics)
    systems: dict[str, list[str]] = {}
    for policy in policies:
        systems.setdefault(system_of(policy), []).append(policy)
    header = "| system | runs | episodes | " + " | ".join(label for _, label in metrics) + " |"
    lines = [header, "|" + "---|" * (3 + len(metrics))]
    for system in sorted(systems, key=lambda s: list(SYSTEM_NAMES).index(s)):
        members = systems[system]
        episodes = int(sum(policies[p]["episodes"] for p in members))
        cells = [SYSTEM_NAMES.get(system, system), str(len(members)), str(episodes)]
        for key, _ in metrics:
            values = [policies[p][key] for p in members]
            digits = 3 if key in ("goal_reached", "collided") else 2
            cell = _fmt(values, digits)
            if len(members) == 1 and key in ("goal_reached", "collided"):
                n = int(policies[members[0]]["episodes"])
                low, high = wilson_interval(round(values[0] * n), n)
                cell += f" [{low:.3f}, {high:.3f}]"
            cells.append(cell)
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "Per run (episode means):",
        "",
        header.replace("system | runs", "policy | system"),
    ]
    lines.append("|" + "---|" * (3 + len(metrics)))
    for policy, entry in policies.items():
        cells = [
            f"`{policy.rstrip('/').rsplit('/', 1)[-1]}`",
            SYSTEM_NAMES.get(system_of(policy), ""),
            str(int(entry["episodes"])),
        ]
        cells += [
            _fmt([entry[key]], 3 if key in ("goal_reached", "collided") else 2)
            for key, _ in metrics
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the tables of one or more ``episodes.csv`` (their rows concatenated)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "episodes", nargs="+", type=Path, help="episodes.csv file(s) written by evaluate.py"
    )
    parser.add_argument(
        "--exclude", nargs="+", default=[], metavar="POLICY", help="policies to leave out"
    )
    parser.add_argument("--scenario", default=None, help="only this scenario's episodes")
    parser.add_argument(
        "--seeds",
        nargs=2,
        type=int,
        default=None,
        metavar=("FIRST", "LAST"),
        help="only the episodes with these reset seeds (inclusive)",
    )
    parser.add_argument(
        "--more", action="store_true", help="also max |acceleration| and the minimum gap"
    )
    args = parser.parse_args(argv)
    rows: list[dict[str, str]] = []
    for path in args.episodes:
        with open(path, newline="") as handle:
            rows += [
                row
                for row in csv.DictReader(handle)
                if row["policy"] not in args.exclude
                and (args.scenario is None or row["scenario"] == args.scenario)
                and (args.seeds is None or args.seeds[0] <= int(row["seed"]) <= args.seeds[1])
            ]
    print(table(rows, METRICS + (MORE_METRICS if args.more else ())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
