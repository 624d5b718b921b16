"""The evaluation CLI."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "evaluate.py", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )


def test_help() -> None:
    result = run_cli("--help")
    assert result.returncode == 0
    for option in ("--episodes", "--randomize", "--workers", "--video", "--out", "sb3:RUN_DIR"):
        assert option in result.stdout


def test_bad_arguments_are_named() -> None:
    result = run_cli("--policies", "greedy")
    assert result.returncode == 2 and "unknown policy 'greedy'" in result.stderr
    result = run_cli("--scenarios", "trukc")
    assert result.returncode == 2 and "unknown scenario 'trukc'" in result.stderr
    result = run_cli("--seed", "-1")
    assert result.returncode == 2 and "--seed must be >= 0" in result.stderr


SMALL_RUN = (
    "--envs",
    "following",
    "--scenarios",
    "strong_brake",
    "--policies",
    "risk-maps",
    "risk-maps-shadowing",
    "--episodes",
    "2",
    "--randomize",
)


@pytest.mark.slow
def test_small_run_writes_every_output(tmp_path: Path) -> None:
    out = tmp_path / "res"
    result = run_cli(*SMALL_RUN, "--workers", "2", "--out", str(out))
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert len(rows) == 4
    assert {r["policy"] for r in rows} == {"risk-maps", "risk-maps-shadowing"}
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary) == 2 and all(entry["episodes"] == 2 for entry in summary)
    assert (out / "following__strong_brake.png").stat().st_size > 10_000
    table = (out / "summary.md").read_text().splitlines()
    assert len(table) == 2 + 2 and table[0].startswith("| env | scenario | policy")
    assert "risk-maps-shadowing" in result.stdout
    # The false-filter audit: a CSV with a header, a count per episode, a printed section.
    audit = list(csv.DictReader(open(out / "false_filters.csv")))
    assert all(entry["reason"] in ("shadowed", "out_of_reach") for entry in audit)
    assert sum(int(r["false_filters"]) for r in rows) == len(audit)
    assert "false filters" in result.stdout
    # Parallel episodes give the serial results.
    serial = tmp_path / "serial"
    result = run_cli(*SMALL_RUN, "--out", str(serial))
    assert result.returncode == 0, result.stderr
    assert (serial / "episodes.csv").read_text() == (out / "episodes.csv").read_text()


def test_the_audit_lists_the_first_false_filters_of_each_suite() -> None:
    from policies.evaluation.report import format_audit

    row = {"env": "intersection", "scenario": "s", "policy": "p", "seed": 3}
    rows = [row | {"shadowed_fraction": 0.2, "out_of_reach_fraction": 0.0}]
    audit = [
        row
        | {
            "time": 0.1 * k,
            "agent": "car",
            "reason": "shadowed",
            "blocker": "truck",
            "when": 2.0,
            "gap": 0.5,
        }
        for k in range(5)
    ]
    text = format_audit(rows, audit)
    assert "intersection s p: 5 in 1 episode(s)" in text
    assert text.count("blocked by truck") == 3
    quiet = [row | {"shadowed_fraction": 0.0, "out_of_reach_fraction": 0.0}]
    assert "no policy filtered" in format_audit(quiet, [])


def test_main_runs_from_any_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The console script's entry point: no path relative to the checkout, results/ in the cwd.
    from policies.evaluation.cli import main

    monkeypatch.chdir(tmp_path)
    args = ["--envs", "following", "--scenarios", "similar_speeds", "--policies", "constant-speed"]
    assert main(args) == 0
    summary = json.loads((tmp_path / "results" / "summary.json").read_text())
    assert [entry["policy"] for entry in summary] == ["constant-speed"]
    # A baseline's per-decision counts: both others present and relevant, nothing filtered.
    (row,) = csv.DictReader(open(tmp_path / "results" / "episodes.csv"))
    counts = ("present", "shadowed", "out_of_reach", "relevant")
    assert [float(row[f"{name}_per_decision"]) for name in counts] == [2.0, 0.0, 0.0, 2.0]
    assert summary[0]["present_per_decision_mean"] == 2.0
    assert summary[0]["relevant_per_decision_mean"] == 2.0
    # The freeze rate: this episode drove on (never stood), so it is no freeze.
    assert row["frozen"] == "False" and float(row["standing_time"]) == 0.0
    assert summary[0]["frozen_mean"] == 0.0


def test_per_decision_counts_in_the_summary_and_table() -> None:
    from policies.evaluation.report import format_table, summary_rows

    base = {"env": "dense", "scenario": "left", "policy": "p", "seed": 0, "randomize": True}
    rows = [
        base
        | {
            "collided": False,
            "goal_reached": True,
            "shadowed_fraction": 0.1,
            "out_of_reach_fraction": 0.4,
            "present_per_decision": present,
            "shadowed_per_decision": 1.0,
            "out_of_reach_per_decision": 6.0,
            "relevant_per_decision": present - 7.0,
        }
        for present in (12.0, 14.0)
    ]
    (entry,) = summary_rows(rows)
    assert entry["present_per_decision_mean"] == 13.0
    assert entry["present_per_decision_std"] == pytest.approx(2**0.5)
    assert entry["relevant_per_decision_mean"] == 6.0
    assert entry["shadowed_per_decision_std"] == 0.0
    header, _, line = format_table([entry]).splitlines()
    for label in ("present", "n shadowed", "n out reach", "relevant", "shadowed", "out of reach"):
        assert label in header
    assert "13.00±1.41" in line and "6.00±0.00" in line and "1.00±0.00" in line


def test_the_freeze_rate_is_a_rate_column_of_the_table() -> None:
    from policies.evaluation.report import format_table, summary_rows

    base = {"env": "crowded", "scenario": "crowded_20", "policy": "p", "randomize": True}
    rows = [
        base | {"seed": seed, "collided": False, "goal_reached": not frozen, "frozen": frozen}
        for seed, frozen in enumerate([True, True, False, False])
    ]
    (entry,) = summary_rows(rows)
    assert entry["frozen_mean"] == 0.5
    assert 0.0 < entry["frozen_ci_low"] < 0.5 < entry["frozen_ci_high"] < 1.0
    header, _, line = format_table([entry]).splitlines()
    assert "freeze" in header.split()
    cells = line.split("  ")
    assert f"0.50 [{entry['frozen_ci_low']:.2f},{entry['frozen_ci_high']:.2f}]" in cells
