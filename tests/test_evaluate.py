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
    # Parallel episodes give the serial results.
    serial = tmp_path / "serial"
    result = run_cli(*SMALL_RUN, "--out", str(serial))
    assert result.returncode == 0, result.stderr
    assert (serial / "episodes.csv").read_text() == (out / "episodes.csv").read_text()
