"""The evaluation's report: summary rows, tables, the false-filter audit and the output files.

What ``evaluate.py`` (:mod:`policies.evaluation.cli`) writes to its ``--out`` folder:
``episodes.csv`` (one row per episode), ``summary.csv``/``summary.json``/``summary.md`` (one row
per env, scenario and policy: mean, std and 95 % interval of every metric),
``false_filters.csv`` (the filter's safety audit, :mod:`policies.evaluation.audit`) and a
comparison figure per scenario (:mod:`policies.evaluation.plotting`).

The filtering columns ``shadowed`` and ``out of reach`` are fractions of (decision, other agent)
entries, over every other agent seen in the episode, in which the planner did not see the agent
and the filter's result of that decision gave it that reason
(:attr:`rs_gym.ShadowingResult.reason`); an agent the filter dropped but the policy's plan check
kept counts in neither. Their sum is the fraction of entries the planner did not see; a system
without the filter has 0 in both (see :mod:`policies.evaluation.records`).

The per-decision columns ``present``, ``n shadowed``, ``n out reach`` and ``relevant``
(``<name>_per_decision`` in the files) are numbers of agents, the episode's mean over its
decisions of the agents present at the decision (the others the filter received), shadowed,
out of reach and relevant (present and seen by the planner); ``present = n shadowed + n out
reach + relevant``. They are not diluted by agents that are on the map at other times only, as
the fractions are in ``rs_gym/intersection-dense-v0``. Without the filter: relevant = present,
the other two 0.
"""

from __future__ import annotations

import csv
import json
import math
import tempfile
from collections.abc import Sequence
from pathlib import Path

from policies.evaluation.records import EpisodeRecord
from policies.evaluation.stats import summarize

__all__ = [
    "AUDIT_FIELDS",
    "AUDIT_LISTED",
    "TABLE_COLUMNS",
    "check_out",
    "format_audit",
    "format_table",
    "summary_rows",
    "write_outputs",
]

#: The summary table's columns: (metric name, column label).
TABLE_COLUMNS = (
    ("collided", "collision"),
    ("goal_reached", "goal"),
    ("rms_jerk", "RMS jerk"),
    ("max_abs_accel", "max|a|"),
    ("accel_sign_changes", "sign chg"),
    ("time_to_goal", "t goal"),
    ("min_gap", "min gap"),
    ("shadowed_fraction", "shadowed"),
    ("out_of_reach_fraction", "out of reach"),
    ("present_per_decision", "present"),
    ("shadowed_per_decision", "n shadowed"),
    ("out_of_reach_per_decision", "n out reach"),
    ("relevant_per_decision", "relevant"),
)
#: The columns of ``false_filters.csv``: the episode, then the fields of a
#: :class:`policies.evaluation.audit.FalseFilter`.
AUDIT_FIELDS = (
    "env",
    "scenario",
    "policy",
    "seed",
    "time",
    "agent",
    "reason",
    "blocker",
    "when",
    "gap",
)
AUDIT_LISTED = 3  # false filters listed per suite in the printed audit


def format_audit(rows: list[dict], audit: list[dict]) -> str:
    """Return the false-filter audit: per suite with a filter, the count and the first few.

    A *false filter* is an agent the planner did not see at a decision that came within
    ``d_thr`` of the ego within the filter's horizon (:mod:`policies.evaluation.audit`).
    Suites whose policy never filtered anything (the baselines) are left out.

    Args:
        rows: The episodes' metrics rows (``env``, ``scenario``, ``policy``, the filtering
            fractions).
        audit: Every false filter, rows of :data:`AUDIT_FIELDS`.

    Returns:
        The printable section, one suite per line, the first :data:`AUDIT_LISTED` false
        filters of each below it.
    """
    lines = ["false filters (agent filtered at a decision, within d_thr of the ego later):"]
    suites: dict[tuple[str, str, str], list[dict]] = {}
    for row in rows:
        if row["shadowed_fraction"] > 0 or row["out_of_reach_fraction"] > 0:
            suites.setdefault((row["env"], row["scenario"], row["policy"]), [])
    for entry in audit:
        suites.setdefault((entry["env"], entry["scenario"], entry["policy"]), []).append(entry)
    for (env, scenario, policy), found in suites.items():
        episodes = len({entry["seed"] for entry in found})
        lines.append(f"  {env} {scenario} {policy}: {len(found)} in {episodes} episode(s)")
        for entry in found[:AUDIT_LISTED]:
            lines.append(
                f"    seed {entry['seed']} t={entry['time']:.1f} s: {entry['agent']}"
                f" ({entry['reason']}, blocked by {entry['blocker']}) came within"
                f" {entry['gap']:.2f} m at t={entry['when']:.1f} s"
            )
    if len(lines) == 1:
        lines.append("  (no policy filtered any agent)")
    return "\n".join(lines)


def summary_rows(rows: list[dict]) -> list[dict]:
    """Return one summary row per (env, scenario, policy): mean, std and 95 % interval.

    Args:
        rows: The episodes' metrics rows, in run order.

    Returns:
        One entry per suite, in order of first appearance: ``env``, ``scenario``,
        ``policy``, ``episodes`` and ``<metric>_mean``/``_std``/``_ci_low``/``_ci_high`` for
        every metric (:func:`policies.evaluation.stats.summarize`).
    """
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for row in rows:
        groups.setdefault((row["env"], row["scenario"], row["policy"]), []).append(row)
    result = []
    for (env, scenario, policy), members in groups.items():
        metrics = {
            k: v for k, v in members[0].items() if k not in ("seed", "randomize", "others_yield")
        }
        entry: dict = {"env": env, "scenario": scenario, "policy": policy, "episodes": len(members)}
        for name, summary in summarize([{k: m[k] for k in metrics} for m in members]).items():
            entry[f"{name}_mean"] = summary.mean
            entry[f"{name}_std"] = summary.std
            entry[f"{name}_ci_low"] = summary.ci_low
            entry[f"{name}_ci_high"] = summary.ci_high
        result.append(entry)
    return result


def _cell(entry: dict, name: str) -> str:
    mean = entry.get(f"{name}_mean", math.nan)
    if name in ("collided", "goal_reached"):
        low, high = entry[f"{name}_ci_low"], entry[f"{name}_ci_high"]
        return f"{mean:.2f} [{low:.2f},{high:.2f}]" if entry["episodes"] > 1 else f"{mean:.0f}"
    std = entry.get(f"{name}_std", math.nan)
    return f"{mean:.2f}" if math.isnan(std) else f"{mean:.2f}±{std:.2f}"


def format_table(entries: list[dict], *, markdown: bool = False) -> str:
    """Return the summary table (rates with 95 % Wilson intervals, else mean±std).

    Args:
        entries: :func:`summary_rows` output.
        markdown: A Markdown table instead of aligned plain text.

    Returns:
        The table, one line per entry below the header.
    """
    header = ["env", "scenario", "policy", "n"] + [label for _, label in TABLE_COLUMNS]
    lines = [header]
    for e in entries:
        cells = [e["env"], e["scenario"], e["policy"], str(e["episodes"])]
        lines.append(cells + [_cell(e, name) for name, _ in TABLE_COLUMNS])
    if markdown:
        rows = ["| " + " | ".join(c.replace("|", "\\|") for c in line) + " |" for line in lines]
        rows.insert(1, "|" + "---|" * len(header))
        return "\n".join(rows)
    widths = [max(len(line[k]) for line in lines) for k in range(len(header))]
    text = [
        "  ".join(cell.ljust(w) for cell, w in zip(line, widths, strict=True)) for line in lines
    ]
    text.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(text)


def write_outputs(
    out: Path,
    rows: list[dict],
    entries: list[dict],
    figures: dict[tuple[str, str], dict[str, EpisodeRecord]],
    audit: Sequence[dict] = (),
) -> None:
    """Write episodes.csv, summary.csv/json/md, false_filters.csv and a figure per scenario.

    Args:
        out: The output folder (created if missing).
        rows: The episodes' metrics rows (``episodes.csv``).
        entries: :func:`summary_rows` output (``summary.*``).
        figures: Per (env, scenario), the records to compare, by policy
            (``<env>__<scenario>.png``).
        audit: Every false filter, rows of :data:`AUDIT_FIELDS` (``false_filters.csv``).
    """
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "false_filters.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(AUDIT_FIELDS))
        writer.writeheader()
        writer.writerows(audit)
    for name, table in (("episodes.csv", rows), ("summary.csv", entries)):
        with open(out / name, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(table[0]))
            writer.writeheader()
            writer.writerows(table)
    with open(out / "summary.json", "w") as handle:
        json.dump(entries, handle, indent=2, allow_nan=True)
    (out / "summary.md").write_text(format_table(entries, markdown=True) + "\n")
    if figures:  # matplotlib is loaded only where figures are drawn
        from policies.evaluation.plotting import comparison_figure
    for (env, scenario), records in figures.items():
        # highway-env's y axis points down (screen coordinates): draw it as the env renders.
        fig = comparison_figure(records, title=f"{env}: {scenario}", y_down=True)
        fig.savefig(out / f"{env}__{scenario}.png", dpi=90)


def check_out(out: Path) -> None:
    """Make sure ``out`` is a writable folder before any episode runs.

    Args:
        out: The output folder (created if missing).

    Raises:
        ValueError: If it cannot be created or written, naming it and the reason.
    """
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise ValueError(f"--out {out}: not a writable folder ({exc.strerror or exc})") from None
