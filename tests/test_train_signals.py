"""train.py under SIGINT and SIGTERM: the model is saved, the exit status says so, --resume goes on.

Each test starts ``python train.py`` on a tiny config with a total it cannot reach, waits
until training has written its first checkpoint (so it is past all setup), sends the
signal and checks the checkpoint, the exit status and a resume from the saved step count.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from policies.sb3 import check_run, read_args
from policies.sb3.training import latest_model, saved_timesteps

ROOT = Path(__file__).resolve().parents[1]
TINY_PPO = ["n_steps=64", "batch_size=32", "n_epochs=1", "policy_kwargs={net_arch: [16]}"]
TINY_SAC = [
    "learning_starts=32",
    "batch_size=16",
    "buffer_size=2000",
    "policy_kwargs={net_arch: [16]}",
]
START_TIMEOUT = 240.0  # [s] interpreter start, imports and the first 64 steps on a busy machine
EXIT_TIMEOUT = 120.0  # [s] from the signal to the exit
pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore:tensorboard is not installed")]


def _start(runs: Path, *extra: str) -> subprocess.Popen:
    argv = [
        sys.executable,
        "train.py",
        "--scenario",
        "truck_obstruction",
        "--runs-dir",
        str(runs),
        "--timesteps",
        "1000000",
        "--eval-freq",
        "0",
        "--checkpoint-freq",
        "64",
        "--no-progress-bar",
        *extra,
    ]
    # a session of its own: a process group to signal like a terminal's Ctrl-C, and no
    # signal meant for it reaches pytest
    return subprocess.Popen(
        argv,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _wait_for_checkpoint(proc: subprocess.Popen, runs: Path) -> Path:
    """Return the run folder once its first checkpoint exists (training is under way)."""
    deadline = time.monotonic() + START_TIMEOUT
    while time.monotonic() < deadline:
        found = list(runs.glob("*/checkpoints/model_*_steps.zip"))
        if found:
            return found[0].parents[1]
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"train.py ended early ({proc.returncode}):\n{out}\n{err}")
        time.sleep(0.2)
    pytest.fail(f"no checkpoint after {START_TIMEOUT} s")


def _stop(proc: subprocess.Popen, signum: int, group: bool = False) -> tuple[str, str]:
    if group:
        os.killpg(proc.pid, signum)
    else:
        proc.send_signal(signum)
    return proc.communicate(timeout=EXIT_TIMEOUT)


def _kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()


def _resume(run_dir: Path, timesteps: int, *more: str) -> subprocess.CompletedProcess:
    argv = ["--resume", str(run_dir), "--timesteps", str(timesteps), "--no-progress-bar", *more]
    return subprocess.run(
        [sys.executable, "train.py", *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=START_TIMEOUT,
        check=False,
    )


def _check_stopped(run_dir: Path, signum: int, returncode: int, out: str, err: str) -> int:
    """Check a stopped run; return the step count it saved."""
    assert returncode == 128 + signum, err
    assert out.strip().splitlines()[-1] == str(run_dir)
    assert "Traceback" not in err
    assert not (run_dir / "model.zip").exists()  # model.zip means finished
    model, _ = latest_model(run_dir)
    steps = saved_timesteps(model)
    assert model == run_dir / "checkpoints" / f"model_{steps}_steps.zip"
    assert steps >= 64
    name = signal.Signals(signum).name
    assert f"{name}: saved {model} at {steps} of 1000000 timesteps" in err
    assert f"python train.py --resume {run_dir}" in err
    with pytest.raises(FileNotFoundError, match=f"stopped at {steps} of 1000000"):
        check_run(run_dir)
    return steps


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_saves_and_resume_continues(tmp_path: Path, signum: int) -> None:
    proc = _start(tmp_path, "--hp", *TINY_PPO)
    try:
        run_dir = _wait_for_checkpoint(proc, tmp_path)
        out, err = _stop(proc, signum)
    finally:
        _kill(proc)
    steps = _check_stopped(run_dir, signum, proc.returncode, out, err)

    result = _resume(run_dir, steps + 64)
    assert result.returncode == 0, result.stderr
    assert f"from checkpoints/model_{steps}_steps.zip at {steps} of {steps + 64}" in result.stderr
    assert saved_timesteps(check_run(run_dir)) >= steps + 64
    assert read_args(run_dir)["timesteps"] == steps + 64
    assert (run_dir / "logs" / "1" / "progress.csv").is_file()
    assert (run_dir / "monitor" / "1.monitor.csv").is_file()  # numbered on after segment 0


def test_sigterm_off_policy_saves_replay_buffer(tmp_path: Path) -> None:
    proc = _start(tmp_path, "--algo", "sac", "--hp", *TINY_SAC)
    try:
        run_dir = _wait_for_checkpoint(proc, tmp_path)
        out, err = _stop(proc, signal.SIGTERM)
    finally:
        _kill(proc)
    steps = _check_stopped(run_dir, signal.SIGTERM, proc.returncode, out, err)
    replay = run_dir / "checkpoints" / f"model_replay_buffer_{steps}_steps.pkl"
    assert latest_model(run_dir)[1] == replay

    result = _resume(run_dir, steps + 16, "--trust-run")  # our own run: its pickle may load
    assert result.returncode == 0, result.stderr
    assert f"with checkpoints/{replay.name} at {steps} of {steps + 16}" in result.stderr
    assert (run_dir / "replay_buffer.pkl").is_file()
    assert saved_timesteps(check_run(run_dir)) >= steps + 16


def test_ctrl_c_to_the_process_group_with_worker_envs(tmp_path: Path) -> None:
    # a terminal's Ctrl-C reaches the workers too: they must leave the stop to train.py
    hp = ["n_steps=32", "batch_size=32", "n_epochs=1", "policy_kwargs={net_arch: [16]}"]
    proc = _start(tmp_path, "--n-envs", "2", "--hp", *hp)
    try:
        run_dir = _wait_for_checkpoint(proc, tmp_path)
        out, err = _stop(proc, signal.SIGINT, group=True)
    finally:
        _kill(proc)
    _check_stopped(run_dir, signal.SIGINT, proc.returncode, out, err)
    assert "KeyboardInterrupt" not in err and "EOFError" not in err


@pytest.mark.parametrize(
    ("program", "expected"),
    [
        ("/usr/local/bin/rs-gym-train", "rs-gym-train --resume R"),
        ("train.py", "python train.py --resume R"),
    ],
)
def test_the_resume_hint_names_the_command_that_was_run(
    monkeypatch: pytest.MonkeyPatch, program: str, expected: str
) -> None:
    from policies.sb3.stopping import resume_command

    monkeypatch.setattr(sys, "argv", [program])
    assert resume_command("R") == expected
