"""evaluate.py keeps what it finished: incremental episodes, SIGINT/SIGTERM, a bad --out."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LONG_RUN = (
    "--envs",
    "following",
    "--scenarios",
    "strong_brake",
    "--policies",
    "risk-maps",
    "--randomize",
    "--episodes",
    "200",
)


def test_an_unwritable_out_is_refused_before_any_episode(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    start = time.monotonic()
    result = subprocess.run(
        [sys.executable, "evaluate.py", "--out", str(blocker / "res")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 2
    assert f"--out {blocker / 'res'}: not a writable folder" in result.stderr
    assert "episodes" not in result.stderr.splitlines()[-1]
    assert time.monotonic() - start < 60


def _rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("signum", "code", "workers"),
    [(signal.SIGINT, 130, "2"), (signal.SIGTERM, 143, "2"), (signal.SIGINT, 130, "1")],
)
def test_a_signal_stops_the_run_and_keeps_the_finished_episodes(
    tmp_path: Path, signum: int, code: int, workers: str
) -> None:
    out = tmp_path / "res"
    process = subprocess.Popen(
        [sys.executable, "evaluate.py", *LONG_RUN, "--workers", workers, "--out", str(out)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 240
        while len(_rows(out / "episodes.partial.csv")) < 2:  # written as they finish
            assert process.poll() is None, process.communicate()
            assert time.monotonic() < deadline, "no episode finished in time"
            time.sleep(0.2)
        process.send_signal(signum)
        sent = time.monotonic()
        stdout, stderr = process.communicate(timeout=30)
        assert time.monotonic() - sent < 15  # within a few seconds, workers included
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == code, stderr
    rows = _rows(out / "episodes.csv")
    assert 2 <= len(rows) < 200
    assert f"stopped after {len(rows)} of 200 episodes" in stderr
    assert (out / "summary.json").exists() and "risk-maps" in stdout


@pytest.mark.parametrize("make", ["missing", "empty"])
def test_an_unfinished_sb3_run_is_refused_before_any_episode(tmp_path: Path, make: str) -> None:
    run = tmp_path / "run"
    if make == "empty":
        run.mkdir()
    result = subprocess.run(
        [sys.executable, "evaluate.py", "--policies", f"sb3:{run}", "--out", str(tmp_path / "o")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 2
    assert f"sb3:{run}:" in result.stderr
    assert not (tmp_path / "o" / "episodes.csv").exists()


def test_two_sigterms_50_ms_apart_stop_clearly_and_keep_the_episodes(tmp_path: Path) -> None:
    # The probe: with --workers 2 the second SIGTERM came inside the pool's clean-up and
    # ended the run with a traceback of multiprocessing's internals (rc 1).
    out = tmp_path / "res"
    process = subprocess.Popen(
        [sys.executable, "evaluate.py", *LONG_RUN, "--workers", "2", "--out", str(out)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while not _rows(out / "episodes.partial.csv"):
            assert process.poll() is None, process.communicate()
            assert time.monotonic() < deadline, "no episode finished in time"
            time.sleep(0.05)
        process.send_signal(signal.SIGTERM)
        time.sleep(0.05)
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 143, stderr
    assert "Traceback" not in stderr and "Error" not in stderr, stderr
    rows = _rows(out / "episodes.csv") + _rows(out / "episodes.partial.csv")
    assert 1 <= len(rows) < 200
    last = stderr.strip().splitlines()[-1]
    assert last.startswith("SIGTERM") and f"the {len(rows)} finished episode(s) are in" in last
    leftovers = {p.name for p in out.iterdir()} - {
        "episodes.csv",
        "episodes.partial.csv",
        "false_filters.csv",
        "summary.csv",
        "summary.json",
        "summary.md",
        "following__strong_brake.png",
    }
    assert not leftovers  # no lock, no temporary file


def test_a_second_signal_while_stopping_keeps_the_partial_episodes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # The second signal of the probe, made to land in the clean-up (deterministically).
    import os

    from policies.evaluation import cli

    real_run, real_again = cli._run, cli._record_again
    done: list[int] = []

    def run_then_signal(job: cli.Job) -> cli.Outcome:
        if len(done) == 2:
            os.kill(os.getpid(), signal.SIGTERM)  # the first: raised here
        done.append(1)
        return real_run(job)

    def again(result: cli.RunResult) -> None:
        real_again(result)
        os.kill(os.getpid(), signal.SIGTERM)  # the second, while the run stops

    monkeypatch.setattr(cli, "_run", run_then_signal)
    monkeypatch.setattr(cli, "_record_again", again)
    before = signal.getsignal(signal.SIGTERM)  # SIG_DFL, or Ray's if a Ray test ran first
    argv = [*LONG_RUN[:6], "--episodes", "5", "--out", str(tmp_path)]
    assert cli.main(argv) == 143
    err = capsys.readouterr().err
    assert "SIGTERM again while stopping after SIGTERM: stopped at once" in err
    assert f"the 2 finished episode(s) are in {tmp_path / 'episodes.partial.csv'}" in err
    assert len(_rows(tmp_path / "episodes.partial.csv")) == 2
    assert {p.name for p in tmp_path.iterdir()} == {"episodes.partial.csv"}
    assert signal.getsignal(signal.SIGTERM) is before  # restored
