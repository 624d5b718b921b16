"""Evaluate policies on the rs-gym scenarios: comfort, jerk and safety (the paper's section IV).

The default run (no arguments) is the paper's experiment: every scenario of both environments
from its nominal start, Risk Maps without ("risk-maps", the baseline) and with risk shadowing
("risk-maps-shadowing"), one episode each, written to ``results/``. The paper's system itself
(the filter and planner exactly as published, no additions) is the preset pair
``--policies risk-maps-paper risk-maps-shadowing-paper``.

The filtering columns ``shadowed`` and ``out of reach`` are fractions of (decision, other agent)
entries, over every other agent seen in the episode, in which the planner did not see the agent
and the filter's result of that decision gave it that reason
(:attr:`rs_gym.ShadowingResult.reason`); an agent the filter dropped but the policy's plan check
kept counts in neither. Their sum is the fraction of entries the planner did not see; a system
without the filter has 0 in both (see :mod:`rs_gym.records`).

Examples:
    python evaluate.py
    python evaluate.py --randomize --episodes 100 --workers 2 --out results/randomized
    python evaluate.py --randomize --episodes 100 --others-yield --out results/yielding
    python evaluate.py --scenarios truck_obstruction --policies risk-maps-shadowing --video
    python evaluate.py --policies risk-maps-paper risk-maps-shadowing-paper --out results/paper
    python evaluate.py --envs intersection --scenarios crowded_20 --randomize --others-yield
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import multiprocessing
import re
import signal
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from envs.following import FollowingEnv
from envs.intersection import IntersectionEnv
from policies.rollout import POLICIES, SB3_PREFIX, EpisodeSpec, run_episode
from rs_gym.audit import false_filters
from rs_gym.plotting import comparison_figure
from rs_gym.records import EpisodeRecord
from rs_gym.stats import summarize

#: Every built-in scenario per environment (what ``--scenarios`` accepts).
SCENARIOS: dict[str, tuple[str, ...]] = {
    "intersection": tuple(IntersectionEnv.SCENARIOS),
    "following": tuple(FollowingEnv.SCENARIOS),
}
#: The scenarios run when ``--scenarios`` is not given: the paper's experiment (the crowded
#: intersection scenarios of :mod:`envs.crowded` run only when named).
DEFAULT_SCENARIOS: dict[str, tuple[str, ...]] = {
    "intersection": tuple(IntersectionEnv.PAPER_SCENARIOS),
    "following": tuple(FollowingEnv.SCENARIOS),
}
DEFAULT_POLICIES = ("risk-maps", "risk-maps-shadowing")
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
)


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse the command line."""
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--envs", nargs="+", choices=sorted(SCENARIOS), default=list(SCENARIOS), help="environments"
    )
    parser.add_argument(
        "--scenarios",
        nargs="+",
        default=None,
        help="scenarios (default: the paper's scenarios of the chosen environments, all but"
        " the crowded ones); valid: "
        + ", ".join(f"{env}: {'/'.join(names)}" for env, names in SCENARIOS.items()),
    )
    parser.add_argument(
        "--policies",
        nargs="+",
        default=list(DEFAULT_POLICIES),
        help=f"policies: {', '.join(POLICIES)}, sb3:RUN_DIR (default: %(default)s)",
    )
    parser.add_argument("--episodes", type=int, default=1, help="episodes per scenario and policy")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    parser.add_argument(
        "--randomize", action="store_true", help="perturb starts and speeds (from the seed)"
    )
    parser.add_argument(
        "--others-yield",
        action="store_true",
        help="scripted agents react to the ego too (default: they ignore it)",
    )
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument("--video", action="store_true", help="write a GIF per episode")
    parser.add_argument("--workers", type=int, default=1, help="parallel episode processes")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    if args.workers < 1:
        parser.error("--workers must be >= 1")
    if args.seed < 0:
        parser.error(f"--seed must be >= 0 (a reset seed), got {args.seed}")
    try:
        check_out(args.out)
    except ValueError as exc:
        parser.error(str(exc))
    for name in args.policies:
        if name.startswith(SB3_PREFIX):
            from policies.sb3 import check_run

            try:
                check_run(Path(name[len(SB3_PREFIX) :]))
            except (FileNotFoundError, ValueError) as exc:
                parser.error(f"{name}: {exc}")
        elif name not in POLICIES:
            parser.error(
                f"unknown policy {name!r}; valid: {', '.join(POLICIES)}, or {SB3_PREFIX}RUN_DIR"
            )
    valid = {s for env in args.envs for s in SCENARIOS[env]}
    for name in args.scenarios or ():
        if name not in valid:
            parser.error(f"unknown scenario {name!r} for {args.envs}; valid: {sorted(valid)}")
    if args.scenarios is None:
        args.scenarios = [s for env in args.envs for s in DEFAULT_SCENARIOS[env]]
    return args


def episode_specs(args: argparse.Namespace) -> list[EpisodeSpec]:
    """Return every episode of the run, in a fixed order."""
    return [
        EpisodeSpec(env, scenario, policy, args.seed + k, args.randomize, args.others_yield)
        for env in args.envs
        for scenario in SCENARIOS[env]
        if args.scenarios is None or scenario in args.scenarios
        for policy in args.policies
        for k in range(args.episodes)
    ]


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
INTERRUPTS = (signal.SIGINT, signal.SIGTERM)  # stop the run, keep the finished episodes


def _run(
    job: tuple[EpisodeSpec, bool, Path | None],
) -> tuple[dict, EpisodeRecord | None, list[dict]]:
    spec, keep, video_dir = job
    frames: list | None = [] if video_dir is not None else None
    record = run_episode(spec, frames=frames)
    if frames:
        policy = re.sub(r"[^A-Za-z0-9_.-]+", "_", spec.policy)  # sb3:runs/x -> sb3_runs_x
        _write_gif(frames, video_dir / f"{spec.env}__{spec.scenario}__{policy}__{spec.seed}.gif")
    row = {
        "env": spec.env,
        "scenario": spec.scenario,
        "policy": spec.policy,
        "seed": spec.seed,
        "randomize": spec.randomize,
        "others_yield": spec.others_yield_to_ego,
        **record.metrics().as_dict(),
    }
    found = false_filters(record)
    row["false_filters"] = len(found)
    audit = [
        {key: row[key] for key in ("env", "scenario", "policy", "seed")} | dataclasses.asdict(f)
        for f in found
    ]
    return row, record if keep else None, audit


def _write_gif(frames: list, path: Path, fps: int = 10) -> None:
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=1000 // fps, loop=0)


class Interrupted(Exception):
    """Raised in the main process by SIGINT or SIGTERM: stop, keep what is done."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise_interrupted(signum: int, frame: object) -> None:
    raise Interrupted(signum)


def _ignore_interrupts() -> None:
    """Worker initializer: the main process alone handles Ctrl-C and SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


@dataclass
class RunResult:
    """What :func:`run` produced: every finished episode, in job order.

    Attributes:
        rows: One metrics row per finished episode.
        figures: The records of each scenario's first episode, by policy.
        audit: Every false filter (:func:`rs_gym.audit.false_filters`), rows of
            ``AUDIT_FIELDS``.
        planned: The number of episodes the run was to have.
        interrupted: The signal that stopped the run early, or None.
    """

    rows: list[dict] = field(default_factory=list)
    figures: dict[tuple[str, str], dict] = field(default_factory=dict)
    audit: list[dict] = field(default_factory=list)
    planned: int = 0
    interrupted: int | None = None


def run(args: argparse.Namespace) -> RunResult:
    """Run every episode (in parallel with ``--workers``; results equal the serial run).

    Each finished episode's row is appended to ``<out>/episodes.csv`` at once (in job order),
    so an interrupted run keeps every episode written. SIGINT (Ctrl-C) and SIGTERM stop the
    run within a few seconds (the workers are terminated) and return what is done, with
    :attr:`RunResult.interrupted` set.
    """
    specs = episode_specs(args)
    video_dir = args.out / "videos" if args.video else None
    if video_dir is not None:
        video_dir.mkdir(parents=True, exist_ok=True)
    jobs = [(spec, spec.seed == args.seed, video_dir) for spec in specs]
    result = RunResult(planned=len(jobs))
    previous = {sig: signal.signal(sig, _raise_interrupted) for sig in INTERRUPTS}
    bar = tqdm(total=len(jobs), desc="episodes", unit="ep", file=sys.stderr)
    pool = None
    try:
        with open(args.out / "episodes.csv", "w", newline="") as handle:
            writer: csv.DictWriter | None = None
            if args.workers == 1:
                outcomes = map(_run, jobs)
            else:
                pool = multiprocessing.get_context("spawn").Pool(
                    args.workers, initializer=_ignore_interrupts
                )
                outcomes = pool.imap(_run, jobs)
            for (row, record, found), spec in zip(outcomes, specs, strict=False):
                if writer is None:
                    writer = csv.DictWriter(handle, fieldnames=list(row))
                    writer.writeheader()
                writer.writerow(row)
                handle.flush()
                result.rows.append(row)
                result.audit.extend(found)
                if record is not None:
                    result.figures.setdefault((spec.env, spec.scenario), {})[spec.policy] = record
                bar.update()
    except Interrupted as stop:
        result.interrupted = stop.signum
    finally:
        if pool is not None:
            if result.interrupted is None:
                pool.close()
            else:
                pool.terminate()
            pool.join()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        bar.close()
    return result


def format_audit(rows: list[dict], audit: list[dict]) -> str:
    """Return the false-filter audit: per suite with a filter, the count and the first few.

    A *false filter* is an agent the planner did not see at a decision that came within
    ``d_thr`` of the ego within the filter's horizon (:mod:`rs_gym.audit`). Suites whose
    policy never filtered anything (the baselines) are left out.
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
    """Return one summary row per (env, scenario, policy): mean, std and 95 % interval."""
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
    figures: dict[tuple[str, str], dict],
    audit: Sequence[dict] = (),
) -> None:
    """Write episodes.csv, summary.csv/json/md, false_filters.csv and a figure per scenario."""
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
    for (env, scenario), records in figures.items():
        # highway-env's y axis points down (screen coordinates): draw it as the env renders.
        fig = comparison_figure(records, title=f"{env}: {scenario}", y_down=True)
        fig.savefig(out / f"{env}__{scenario}.png", dpi=90)


def check_out(out: Path) -> None:
    """Make sure ``out`` is a writable folder before any episode runs.

    Raises:
        ValueError: If it cannot be created or written, naming it and the reason.
    """
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise ValueError(f"--out {out}: not a writable folder ({exc.strerror or exc})") from None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the evaluation and print the summary table.

    Returns:
        0, or 128 + the signal number when SIGINT (130) or SIGTERM (143) stopped the run;
        the episodes finished by then are summarized and written all the same.
    """
    args = parse_args(argv)
    result = run(args)
    if not result.rows:
        print(f"interrupted before any episode finished; nothing written to {args.out}")
        return 128 + (result.interrupted or 0)
    entries = summary_rows(result.rows)
    write_outputs(args.out, result.rows, entries, result.figures, result.audit)
    print(format_table(entries))
    print()
    print(format_audit(result.rows, result.audit))
    print(
        f"\nwrote {args.out}/episodes.csv, summary.csv, summary.json, summary.md,"
        " false_filters.csv and figures"
    )
    if result.interrupted is not None:
        name = signal.Signals(result.interrupted).name
        print(
            f"{name}: stopped after {len(result.rows)} of {result.planned} episodes; the"
            " finished ones are summarized above",
            file=sys.stderr,
        )
        return 128 + result.interrupted
    return 0


if __name__ == "__main__":
    sys.exit(main())
