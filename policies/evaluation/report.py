"""The evaluation's report: summary rows, tables, the false-filter audit and the output files.

What ``evaluate.py`` (:mod:`policies.evaluation.cli`) writes to its ``--out`` folder:
``episodes.csv`` (one row per episode), ``summary.csv``/``summary.json``/``summary.md`` (one row
per env, scenario and policy: mean, std and 95 % interval of every metric),
``false_filters.csv`` (the filter's safety audit, :mod:`policies.evaluation.audit`) and a
comparison figure per scenario (:mod:`policies.evaluation.plotting`).

The ``freeze`` column is the freeze rate: the fraction of episodes that timed out with the
ego standing (speed < 0.1 m/s) for more than 5 s at a stretch (``frozen`` in the files, with
``standing_time``, the longest such stretch; :class:`policies.evaluation.metrics.EpisodeMetrics`).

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

import contextlib
import csv
import errno
import fcntl
import fnmatch
import io
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterator, Sequence
from functools import partial
from pathlib import Path
from typing import IO, Any

from policies.evaluation.records import EpisodeRecord
from policies.evaluation.stats import summarize

__all__ = [
    "AUDIT_FIELDS",
    "AUDIT_LISTED",
    "LOCK_NAME",
    "OUTPUT_PATTERNS",
    "PARTIAL_EPISODES",
    "RATE_COLUMNS",
    "TABLE_COLUMNS",
    "OutputLocked",
    "atomic_write",
    "check_out",
    "clear_outputs",
    "format_audit",
    "format_table",
    "lock_out",
    "output_files",
    "summary_rows",
    "write_outputs",
]

#: The summary table's columns: (metric name, column label).
TABLE_COLUMNS = (
    ("collided", "collision"),
    ("goal_reached", "goal"),
    ("frozen", "freeze"),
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
#: The columns shown as rates with their 95 % Wilson interval (the boolean metrics).
RATE_COLUMNS = ("collided", "goal_reached", "frozen")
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
    if name in RATE_COLUMNS:
        low = entry.get(f"{name}_ci_low", math.nan)
        high = entry.get(f"{name}_ci_high", math.nan)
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


#: The rows of the episodes finished so far, appended one by one while the run goes on
#: (:func:`policies.evaluation.cli.run`); removed once ``episodes.csv`` is written.
PARTIAL_EPISODES = "episodes.partial.csv"
#: The lock file of an output folder (:func:`lock_out`), removed on release.
LOCK_NAME = ".lock"
#: What evaluate.py writes to ``--out`` (glob patterns, relative to it): the files
#: ``--overwrite`` replaces and clears (nothing else in the folder is touched).
OUTPUT_PATTERNS = (
    "episodes.csv",
    PARTIAL_EPISODES,
    "summary.csv",
    "summary.json",
    "summary.md",
    "false_filters.csv",
    "*__*.png",
    "videos/*.gif",
)


class OutputLocked(ValueError):
    """Another process holds the lock of an output folder (:func:`lock_out`)."""


def atomic_write(path: Path, write: Callable[[IO[Any]], object], *, binary: bool = False) -> None:
    """Write ``path`` through a temporary file in its folder, then rename it into place.

    A kill or a full disk while writing leaves the old file (or none) and never a truncated
    one; the temporary file is removed on an error.

    Args:
        path: The file to write.
        write: Writes the content to the open temporary file.
        binary: Open it in binary mode (else text, ``newline=""`` as the csv module wants).

    Raises:
        OSError: If the file cannot be written (the old one is left as it was).
    """
    handle, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        f: IO[Any] = os.fdopen(handle, "wb") if binary else os.fdopen(handle, "w", newline="")
        with f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _put(data: bytes | str, handle: IO[Any]) -> None:
    """Write ``data`` to ``handle`` (an :func:`atomic_write` writer)."""
    handle.write(data)


def _write_csv(path: Path, fieldnames: Sequence[str], rows: Sequence[dict]) -> None:
    def write(handle: IO[Any]) -> None:
        writer = csv.DictWriter(handle, fieldnames=list(fieldnames))
        writer.writeheader()
        writer.writerows(rows)

    atomic_write(path, write)


def write_outputs(
    out: Path,
    rows: list[dict],
    entries: list[dict],
    figures: dict[tuple[str, str], dict[str, EpisodeRecord]],
    audit: Sequence[dict] = (),
) -> list[Path]:
    """Write episodes.csv, summary.csv/json/md, false_filters.csv and a figure per scenario.

    Every file goes to a temporary file first and is renamed into place: an interruption or
    a full disk never leaves a truncated file (the old one, if any, stays). Once
    ``episodes.csv`` is written, :data:`PARTIAL_EPISODES` is removed.

    Args:
        out: The output folder (created if missing).
        rows: The episodes' metrics rows (``episodes.csv``).
        entries: :func:`summary_rows` output (``summary.*``).
        figures: Per (env, scenario), the records to compare, by policy
            (``<env>__<scenario>.png``).
        audit: Every false filter, rows of :data:`AUDIT_FIELDS` (``false_filters.csv``).

    Returns:
        The files written.

    Raises:
        OSError: If a file cannot be written (e.g. a full disk); the files written before
            it are complete.
    """
    out.mkdir(parents=True, exist_ok=True)
    written = [out / name for name in ("false_filters.csv", "episodes.csv", "summary.csv")]
    written += [out / "summary.json", out / "summary.md"]
    _write_csv(out / "false_filters.csv", AUDIT_FIELDS, audit)
    for name, table in (("episodes.csv", rows), ("summary.csv", entries)):
        _write_csv(out / name, list(table[0]), table)
    (out / PARTIAL_EPISODES).unlink(missing_ok=True)
    atomic_write(
        out / "summary.json", lambda handle: json.dump(entries, handle, indent=2, allow_nan=True)
    )
    markdown = format_table(entries, markdown=True) + "\n"
    atomic_write(out / "summary.md", partial(_put, markdown))
    if figures:  # matplotlib is loaded only where figures are drawn
        from policies.evaluation.plotting import comparison_figure
    for (env, scenario), records in figures.items():
        # highway-env's y axis points down (screen coordinates): draw it as the env renders.
        fig = comparison_figure(records, title=f"{env}: {scenario}", y_down=True)
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=90)
        atomic_write(out / f"{env}__{scenario}.png", partial(_put, buffer.getvalue()), binary=True)
        written.append(out / f"{env}__{scenario}.png")
    return written


def output_files(out: Path) -> list[Path]:
    """Return the files of ``out`` that evaluate.py writes (:data:`OUTPUT_PATTERNS`)."""
    if not out.is_dir():
        return []
    found = []
    for path in sorted(out.rglob("*")):
        name = path.relative_to(out).as_posix()
        if path.is_file() and any(fnmatch.fnmatchcase(name, p) for p in OUTPUT_PATTERNS):
            found.append(path)
    return found


def clear_outputs(out: Path, keep: Sequence[Path] = ()) -> list[Path]:
    """Remove evaluate.py's outputs from ``out`` (``--overwrite``), except ``keep``.

    Only the files of :data:`OUTPUT_PATTERNS` are removed (an empty ``videos/`` too);
    anything else in the folder is left alone.

    Args:
        out: The output folder.
        keep: Files to leave (those the new run wrote).

    Returns:
        The files removed.
    """
    kept = {Path(p).resolve() for p in keep}
    removed = []
    for path in output_files(out):
        if path.resolve() not in kept:
            path.unlink(missing_ok=True)
            removed.append(path)
    videos = out / "videos"
    if videos.is_dir() and not any(videos.iterdir()):
        videos.rmdir()
    return removed


def _entries(out: Path) -> list[str]:
    """The names in ``out`` other than its lock and write tests (what makes it non-empty)."""
    if not out.is_dir():
        return []
    return sorted(
        p.name
        for p in out.iterdir()
        if p.name != LOCK_NAME and not p.name.startswith(".write-test-")
    )


def check_out(out: Path, *, overwrite: bool = True, probe_lock: bool = True) -> None:
    """Make sure ``out`` is a writable folder before any episode runs.

    Args:
        out: The output folder (created if missing).
        overwrite: Accept a folder that is not empty (``--overwrite``); otherwise a folder
            with anything in it is refused, so that no result is replaced unasked.
        probe_lock: Check that no other evaluation holds the folder's lock (False for the
            holder of the lock itself).

    Raises:
        ValueError: If it is empty (``--out ""``), cannot be created or written, is not
            empty without ``overwrite``, or another evaluation holds its lock
            (:class:`OutputLocked`), naming it and the reason.
    """
    if not str(out).strip() or str(out) != str(out).strip():
        raise ValueError(f"--out {str(out)!r}: an empty or blank folder name; give a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise ValueError(f"--out {out}: not a writable folder ({exc.strerror or exc})") from None
    if probe_lock:
        with lock_out(out):  # another evaluation writing there: say so, not "not empty"
            pass
    entries = _entries(out)
    if entries and not overwrite:
        shown = ", ".join(entries[:5]) + (", ..." if len(entries) > 5 else "")
        raise ValueError(
            f"--out {out}: the folder is not empty ({shown}); pass --overwrite to replace"
            " evaluate.py's outputs there (nothing else is touched), or choose an empty or"
            " new folder"
        )


@contextlib.contextmanager
def lock_out(out: Path) -> Iterator[None]:
    """Hold the lock of the output folder ``out`` (``out/.lock``, ``fcntl.flock``).

    A second evaluation into the same folder fails at once instead of mixing its rows with
    the first's. The lock file holds the owner's pid and is removed on release.

    Raises:
        OutputLocked: If another process holds it, naming the folder and that process.
        ValueError: If the lock file cannot be created.
    """
    path = out / LOCK_NAME
    while True:
        try:
            handle = open(path, "a+")
        except OSError as exc:
            raise ValueError(f"--out {out}: cannot create {path} ({exc.strerror or exc})") from None
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            handle.seek(0)
            owner = handle.read().strip() or "unknown"
            handle.close()
            if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise ValueError(f"--out {out}: cannot lock {path} ({exc.strerror})") from None
            raise OutputLocked(
                f"--out {out}: another evaluation (pid {owner}) is writing to this folder"
                f" ({path} is locked); wait for it to finish or choose another --out"
            ) from None
        try:  # the file may have been removed by its last owner between open and flock
            same = os.fstat(handle.fileno()).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        handle.close()
    try:
        with contextlib.suppress(OSError):  # the pid is for the message only (a full disk)
            handle.seek(0)
            handle.truncate()
            handle.write(f"{os.getpid()}\n")
            handle.flush()
        yield
    finally:
        with contextlib.suppress(OSError):
            path.unlink()
        handle.close()
