"""Issue 32's data and trust cases: nothing finished is lost, no code runs from a file.

One test per case: evaluate.py's output folder (D1-D3, ``--out ""``), a resumed run's
finished model and arguments (D4), a sweep whose state cannot be restored (D5), pickles in a
run or sweep folder (model fields, replay buffers, Tune's ``tuner.pkl``), ``--seed -1``, and
Ray's retries and lost cluster. The runs are tiny (64 timesteps).
"""

from __future__ import annotations

import base64
import contextlib
import csv
import errno
import json
import pickle
import re
import shutil
import signal
import time
import warnings
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from policies.evaluation import cli as evaluate_cli
from policies.evaluation import ray_backend, report
from policies.evaluation.report import LOCK_NAME, OutputLocked, atomic_write, lock_out
from policies.sb3 import cli as train_cli
from policies.sb3.config import MAX_N_ENVS, TrainArgs
from policies.sb3.run import load_policy
from policies.sb3.sweep import MAX_TRIALS, expand_grid, load_sweep, run_sweep
from policies.sb3.training import resume, saved_timesteps, train
from policies.sb3.trust import UntrustedContent

pytestmark = pytest.mark.filterwarnings(
    "ignore:tensorboard is not installed", "ignore::DeprecationWarning"
)

QUICK = ["--envs", "following", "--scenarios", "similar_speeds", "--policies", "constant-speed"]
OUTPUTS = {
    "episodes.csv",
    "summary.csv",
    "summary.json",
    "summary.md",
    "false_filters.csv",
    "following__similar_speeds.png",
}
HP = {
    "ppo": {"n_steps": 64, "batch_size": 32, "n_epochs": 1, "policy_kwargs": {"net_arch": [8]}},
    "sac": {"learning_starts": 8, "batch_size": 8, "buffer_size": 500},
}


def _train(algo: str, root: Path) -> Path:
    args = TrainArgs(
        algo=algo,
        scenarios=["truck_obstruction"],
        timesteps=64,
        eval_freq=0,
        checkpoint_freq=0,
        progress_bar=False,
        hp=HP[algo],
        runs_dir=str(root),
    )
    return train(args)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A finished 64-step PPO run and SAC run (with its replay buffer)."""
    root = tmp_path_factory.mktemp("runs")
    return {algo: _train(algo, root) for algo in HP}


def _copy(run: Path, tmp_path: Path) -> Path:
    copy = tmp_path / run.name
    shutil.copytree(run, copy)
    return copy


class _CreateFile:
    """Unpickled, it creates ``path`` (the harmless stand-in for code run from a file)."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self) -> tuple[Any, tuple[str, str]]:
        return open, (self.path, "w")


def _with_payload(model: Path, field: str, marker: Path) -> None:
    """Put a pickle that creates ``marker`` into ``field`` of the model's data JSON."""
    with zipfile.ZipFile(model) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(members["data"])
    payload = base64.b64encode(pickle.dumps(_CreateFile(marker))).decode()
    data[field] = {":type:": "<class 'builtins.object'>", ":serialized:": payload}
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(model, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)


def _run_env(run: Path) -> Any:
    from policies.evaluation.rollout import EpisodeSpec, make_env

    return make_env(EpisodeSpec("intersection", "truck_obstruction", f"sb3:{run}", 0))


def _parse_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as exit_info:
        evaluate_cli.parse_args(argv)
    assert exit_info.value.code == 2
    return capsys.readouterr().err


# ------------------------------------------------------------------ D1-D3: evaluate.py --out


def test_d1_a_non_empty_out_is_refused_without_overwrite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "episodes.csv").write_text("old results\n")
    err = _parse_error([*QUICK, "--out", str(tmp_path)], capsys)
    assert "not empty (episodes.csv)" in err and "--overwrite" in err
    assert (tmp_path / "episodes.csv").read_text() == "old results\n"


def test_d1_overwrite_replaces_the_results_and_leaves_nothing_stale(tmp_path: Path) -> None:
    (tmp_path / "episodes.csv").write_text("old results\n")
    (tmp_path / "intersection__crossing.png").write_bytes(b"stale figure")
    (tmp_path / "videos").mkdir()
    (tmp_path / "videos" / "old.gif").write_bytes(b"stale video")
    (tmp_path / "notes.txt").write_text("not evaluate.py's")
    assert evaluate_cli.main([*QUICK, "--out", str(tmp_path), "--overwrite"]) == 0
    assert {p.name for p in tmp_path.iterdir()} == OUTPUTS | {"notes.txt"}
    (row,) = csv.DictReader(open(tmp_path / "episodes.csv"))
    assert row["policy"] == "constant-speed"


def test_d1_a_fresh_out_gets_the_outputs_only(tmp_path: Path) -> None:
    out = tmp_path / "new"
    assert evaluate_cli.main([*QUICK, "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == OUTPUTS  # no lock, partial or temporary file


def test_d2_an_interrupt_before_any_episode_leaves_the_old_results(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    old = {name: f"old {name}\n" for name in ("episodes.csv", "summary.json")}
    for name, text in old.items():
        (tmp_path / name).write_text(text)

    def interrupted(*args: Any, **kwargs: Any) -> Any:
        raise evaluate_cli.Interrupted(signal.SIGINT)

    monkeypatch.setattr(evaluate_cli, "_outcome", interrupted)
    assert evaluate_cli.main([*QUICK, "--out", str(tmp_path), "--overwrite"]) == 130
    assert "old results are unchanged" in capsys.readouterr().out
    assert {p.name: p.read_text() for p in tmp_path.iterdir()} == old


def test_d2_a_failed_write_leaves_the_old_file_whole(tmp_path: Path) -> None:
    path = tmp_path / "summary.json"
    path.write_text("old")

    def write(handle: Any) -> None:
        handle.write("half of the new")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space"):
        atomic_write(path, write)
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]
    assert path.read_text() == "old"


def test_d3_a_second_evaluation_into_a_locked_out_stops(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with lock_out(tmp_path):
        err = _parse_error([*QUICK, "--out", str(tmp_path)], capsys)
        assert "another evaluation" in err and "is writing to this folder" in err
        with pytest.raises(OutputLocked), lock_out(tmp_path):
            pass
    assert not (tmp_path / LOCK_NAME).exists()  # released and removed


def test_an_empty_out_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    err = _parse_error([*QUICK, "--out", ""], capsys)
    assert "argument --out: '' is an empty folder name" in err


# ------------------------------------------------------------------ D4: a finished run


def test_d4_resuming_a_finished_run_keeps_its_model(runs: dict[str, Path], tmp_path: Path) -> None:
    run = _copy(runs["ppo"], tmp_path)
    finished = (run / "model.zip").read_bytes()
    resume(run, timesteps=128)
    assert saved_timesteps(run / "model.zip") == 128
    assert (run / "checkpoints" / "model_64_steps.zip").read_bytes() == finished
    assert yaml.safe_load((run / "args.yml").read_text())["timesteps"] == 128


def test_d4_a_total_below_the_saved_steps_is_refused(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _copy(runs["ppo"], tmp_path)
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    assert train_cli.main(["--resume", str(run), "--timesteps", "32"]) == 2
    err = capsys.readouterr().err
    assert "--timesteps 32 is below the 64 timesteps already saved" in err
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before


# ------------------------------------------------------------------ D5: a sweep's state


def _sweep(tmp_path: Path) -> Any:
    path = tmp_path / "tiny.yml"
    path.write_text(
        yaml.safe_dump(
            {
                "storage_path": str(tmp_path / "sweeps"),
                "param_space": {"seed": {"grid_search": [0, 1]}, "timesteps": 64},
            }
        )
    )
    sweep = load_sweep(path)
    sweep.folder.mkdir(parents=True)
    (sweep.folder / "sweep.yml").write_text(yaml.safe_dump(sweep.source, sort_keys=False))
    (sweep.folder / "results.csv").write_text("the finished trials\n")
    return sweep


def test_d5_a_damaged_experiment_state_stops_the_rerun(tmp_path: Path) -> None:
    sweep = _sweep(tmp_path)
    (sweep.folder / "tuner.pkl").write_bytes(b"not read")
    (sweep.folder / "experiment_state-2026-01-01_00-00-00.json").write_text('{"trial_da')
    with pytest.raises(ValueError, match="experiment state is damaged"):
        run_sweep(sweep, trust_run=True)
    assert (sweep.folder / "results.csv").read_text() == "the finished trials\n"


def test_d5_results_without_a_state_are_not_started_over(tmp_path: Path) -> None:
    sweep = _sweep(tmp_path)
    with pytest.raises(ValueError, match="no Ray Tune state"):
        run_sweep(sweep)
    assert (sweep.folder / "results.csv").read_text() == "the finished trials\n"


# ------------------------------------------------------------------ code in files


def test_a_tuner_pkl_is_not_loaded_without_trust(tmp_path: Path) -> None:
    sweep = _sweep(tmp_path)
    marker = tmp_path / "ran"
    (sweep.folder / "tuner.pkl").write_bytes(pickle.dumps(_CreateFile(marker)))
    (sweep.folder / "experiment_state-2026-01-01_00-00-00.json").write_text("{}")
    with pytest.raises(UntrustedContent, match="--trust-run"):
        run_sweep(sweep)
    assert not marker.exists()


def test_a_payload_in_a_rebuilt_model_field_never_runs(
    runs: dict[str, Path], tmp_path: Path
) -> None:
    run = _copy(runs["ppo"], tmp_path)
    marker = tmp_path / "ran"
    _with_payload(run / "model.zip", "policy_class", marker)
    model = load_policy(str(run), _run_env(run))  # rebuilt from the run, not unpickled
    assert type(model).__name__ == "PPO" and not marker.exists()


def test_a_payload_in_another_model_field_is_refused_unless_trusted(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _copy(runs["ppo"], tmp_path)
    marker = tmp_path / "ran"
    _with_payload(run / "model.zip", "evil", marker)
    with pytest.raises(UntrustedContent, match=r"evil.*--trust-run"):
        load_policy(str(run), _run_env(run))
    err = _parse_error(
        [*QUICK[:4], "--policies", f"sb3:{run}", "--out", str(tmp_path / "o")], capsys
    )
    assert "evil" in err and "--trust-run" in err
    assert train_cli.main(["--resume", str(run), "--timesteps", "128"]) == 2
    assert "--trust-run" in capsys.readouterr().err
    assert not marker.exists()
    load_policy(str(run), _run_env(run), trust=True)  # trusted: SB3 unpickles it
    assert marker.exists()


def test_untrusted_and_trusted_loads_give_the_same_model(runs: dict[str, Path]) -> None:
    for run in runs.values():
        env = _run_env(run)
        observation, _ = env.reset(seed=0)
        safe, trusted = load_policy(str(run), env), load_policy(str(run), env, trust=True)
        assert type(safe) is type(trusted)
        for got, want in zip(
            safe.policy.state_dict().values(), trusted.policy.state_dict().values(), strict=True
        ):
            assert np.array_equal(got.numpy(), want.numpy())
        got, want = (m.predict(observation, deterministic=True)[0] for m in (safe, trusted))
        assert np.array_equal(got, want)


def test_a_replay_buffer_is_not_loaded_without_trust(runs: dict[str, Path], tmp_path: Path) -> None:
    run = _copy(runs["sac"], tmp_path)
    marker = tmp_path / "ran"
    (run / "replay_buffer.pkl").write_bytes(pickle.dumps(_CreateFile(marker)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        resume(run, timesteps=72)
    assert any("not loading replay_buffer.pkl" in str(w.message) for w in caught)
    assert not marker.exists() and saved_timesteps(run / "model.zip") == 72


def test_train_refuses_a_negative_seed(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:  # a usage error, before anything runs
        train_cli.main(["--seed", "-1"])
    assert exit_info.value.code == 2
    assert "--seed must be >= 0 (a reset seed), got -1" in capsys.readouterr().err


def test_hang_a_thousand_training_envs_are_refused_before_any_is_spawned(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # The probe: `--n-envs 1000` spawned ~200 processes and ignored SIGTERM meanwhile.
    assert train_cli.main(["--n-envs", "1000", "--timesteps", "8"]) == 2
    assert f"n_envs must be <= {MAX_N_ENVS} (one process per env), got 1000" in (
        capsys.readouterr().err
    )


def test_hang_a_huge_sweep_grid_is_refused_at_once() -> None:
    # The probe: a 100,000-trial grid showed nothing for more than 5 minutes.
    space = {
        "seed": {"grid_search": list(range(100))},
        "hp": {"gamma": {"grid_search": [0.9] * 1000}},
    }
    started = time.perf_counter()
    with pytest.raises(ValueError, match=r"the grid has 100,000 trials \(seed \(100\) x hp.gamma"):
        expand_grid(space)
    assert time.perf_counter() - started < 1.0  # counted, not built
    assert len(expand_grid({"seed": {"grid_search": list(range(MAX_TRIALS))}})[0]) == MAX_TRIALS


# ------------------------------------------------------------------ Ray


def _double(job: int) -> int:
    return 2 * job


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    ray = pytest.importorskip("ray")
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=1, include_dashboard=False)
    yield
    if started:
        ray.shutdown()


def test_ray_retries_an_episode_whose_worker_died(local_ray: None, tmp_path: Path) -> None:
    marker = str(tmp_path / "died-once")

    def task(job: int) -> int:
        import os

        if not os.path.exists(marker):
            open(marker, "w").close()
            os._exit(1)  # the worker dies, as on a lost node
        return job * 2

    assert list(ray_backend.as_completed(task, [21])) == [(0, 42)]


def test_a_lost_cluster_is_a_clear_error(local_ray: None, monkeypatch: pytest.MonkeyPatch) -> None:
    import ray

    def gone(*args: Any, **kwargs: Any) -> Any:
        raise ray.exceptions.RaySystemError("the GCS is gone")

    monkeypatch.setattr(ray, "wait", gone)
    with pytest.raises(ray_backend.ClusterLost, match="RaySystemError: System error: the GCS"):
        list(ray_backend.as_completed(_double, [1]))


def test_a_lost_cluster_keeps_the_finished_episodes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def one_then_lost(fn: Any, jobs: Any, **kwargs: Any) -> Iterator[tuple[int, Any]]:
        yield 0, fn(jobs[0])
        raise ray_backend.ClusterLost("Ray lost the cluster (NodeDiedError: head)", 1)

    monkeypatch.setattr(ray_backend, "connect", lambda address: contextlib.nullcontext({}))
    monkeypatch.setattr(ray_backend, "as_completed", one_then_lost)
    argv = [*QUICK, "--episodes", "3", "--backend", "ray", "--out", str(tmp_path)]
    assert evaluate_cli.main(argv) == 1
    assert "stopped after 1 of 3 episodes" in capsys.readouterr().err
    assert len(list(csv.DictReader(open(tmp_path / "episodes.csv")))) == 1


def test_a_truncated_weights_file_is_named_before_any_episode(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    # a model.zip whose policy.pth is cut in half: torch's traceback at load time before
    run = _copy(runs["ppo"], tmp_path)
    model = run / "model.zip"
    with zipfile.ZipFile(model) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    members["policy.pth"] = members["policy.pth"][: len(members["policy.pth"]) // 2]
    with zipfile.ZipFile(model, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)
    out = tmp_path / "evaluation"
    argv = ["--scenarios", "truck_obstruction", "--policies", f"sb3:{run}", "--out", str(out)]
    with pytest.raises(SystemExit) as info:
        evaluate_cli.main(argv)
    assert info.value.code == 2
    assert "the model archive is damaged (policy.pth cannot be read)" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())  # nothing written
    with pytest.raises(ValueError, match="the model archive is damaged"):
        load_policy(str(run), _run_env(runs["ppo"]))


# ------------------------------------------------------------------ a full disk (--out)


def _full_disk(path: Path) -> OSError:
    return OSError(errno.ENOSPC, "No space left on device", str(path))


@pytest.mark.parametrize(
    ("failing", "kept_in"),
    [
        ("episodes.csv", "episodes.partial.csv"),
        ("summary.json", "episodes.csv"),
        ("following__similar_speeds.png", "episodes.csv"),
    ],
)
def test_a_full_disk_while_writing_the_results_names_it_and_keeps_the_episodes(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    failing: str,
    kept_in: str,
) -> None:
    # The probe: a PIL traceback, and the summaries lost.
    real = report.atomic_write

    def write(path: Path, writer: Any, *, binary: bool = False) -> None:
        if path.name != failing:
            return real(path, writer, binary=binary)

        def half(handle: Any) -> None:
            handle.write(b"half" if binary else "half")
            raise _full_disk(path)

        return real(path, half, binary=binary)

    monkeypatch.setattr(report, "atomic_write", write)
    out = tmp_path / "out"
    argv = [*QUICK, "--episodes", "2", "--out", str(out)]
    assert evaluate_cli.main(argv) == 2
    captured = capsys.readouterr()
    assert (
        f"error: --out {out}: cannot write the results (No space left on device:"
        f" {out / failing}); the 2 finished episode(s) are in {out / kept_in}"
    ) in captured.err
    assert "Traceback" not in captured.err and "constant-speed" in captured.out  # the table
    assert len(list(csv.DictReader(open(out / kept_in)))) == 2
    assert not (out / failing).exists() and not list(out.glob(".*.tmp"))  # no torn file
    assert not (out / LOCK_NAME).exists()


def test_a_full_disk_for_a_video_stops_the_run_and_keeps_the_episodes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    written: list[Path] = []

    def write_gif(path: Path, data: bytes) -> None:
        if written:
            raise _full_disk(path)
        written.append(path)

    monkeypatch.setattr(evaluate_cli, "_write_gif", write_gif)
    out = tmp_path / "out"
    argv = [*QUICK, "--episodes", "3", "--video", "--out", str(out)]
    assert evaluate_cli.main(argv) == 2
    err = capsys.readouterr().err
    gif = out / "videos" / "following__similar_speeds__constant-speed__1.gif"
    assert f"a write failed (No space left on device: {gif}): stopped after 1 of 3" in err
    assert "Traceback" not in err
    (row,) = csv.DictReader(open(out / "episodes.csv"))
    assert row["seed"] == "0" and (out / "summary.json").exists()


# ------------------------------------------------------------------ a run's settings


def _edit_args(run: Path, **changes: Any) -> None:
    args = yaml.safe_load((run / "args.yml").read_text())
    args.update(changes)
    (run / "args.yml").write_text(yaml.safe_dump(args))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"algo": "sac"},
            r"model\.zip: a PPO model \(its policy is stable_baselines3\.common\.policies's\),"
            r" but args\.yml says algo: sac \(SAC\); the model file is not this run's: put the"
            r" run's own model\.zip back, or set algo: ppo in args\.yml",
        ),
        (
            {"shadowing": True, "shadowing_config": {"horizon": -1.0}},
            r"args\.yml: shadowing_config: ShadowingConfig\.horizon must be > 0, got -1\.0;"
            r" args\.yml must hold the filter settings the run trained with: restore them"
            r" \(the defaults: horizon: 8\.0, dt: 0\.1",
        ),
        (
            {"shadowing": True, "shadowing_config": {"horizon": "8 s", "behaviour": None}},
            r"shadowing_config: ShadowingConfig\.horizon must be a real number, got '8 s'",
        ),
        (
            {"shadowing": True, "shadowing_config": {"horizont": 8.0, "behaviour": {}}},
            r"shadowing_config: unknown ShadowingConfig field 'horizont'; valid: horizon",
        ),
        (
            {"shadowing": True, "shadowing_config": [8.0, 0.1]},
            r"args\.yml: shadowing_config must be a mapping of rs_gym\.ShadowingConfig fields",
        ),
        (
            {"shadowing": True, "blank": "rows"},
            r"args\.yml: unknown blank mode 'rows'; valid: filtered, out_of_reach, random",
        ),
        ({"env_config": "flatten"}, r"args\.yml: env_config must be a mapping of env settings"),
    ],
    ids=["algo", "horizon", "horizon-str", "unknown-field", "not-a-mapping", "blank", "env"],
)
def test_a_bad_setting_in_args_yml_is_named_before_the_first_episode(
    runs: dict[str, Path],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    changes: dict[str, Any],
    message: str,
) -> None:
    # The probes: another algorithm in args.yml was caught at load time (a traceback after
    # the env was built), a bad horizon only after the first episode had started.
    run = _copy(runs["ppo"], tmp_path)
    _edit_args(run, **changes)

    def no_episode(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("an episode ran")

    monkeypatch.setattr(evaluate_cli, "_outcome", no_episode)
    out = tmp_path / "out"
    argv = ["--scenarios", "truck_obstruction", "--policies", f"sb3:{run}", "--out", str(out)]
    with pytest.raises(SystemExit) as info:
        evaluate_cli.main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert not out.exists() or not any(out.iterdir())
    with pytest.raises(ValueError, match=message):  # the library's callers too
        load_policy(str(run), _run_env(runs["ppo"]))


def test_an_sac_model_in_a_ppo_run_is_named(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _copy(runs["ppo"], tmp_path)
    shutil.copy(runs["sac"] / "model.zip", run / "model.zip")
    err = _parse_error(
        [*QUICK[:4], "--policies", f"sb3:{run}", "--out", str(tmp_path / "o")], capsys
    )
    assert (
        f"{run / 'model.zip'}: a SAC model (its policy is stable_baselines3.sac.policies's),"
        " but args.yml says algo: ppo (PPO); the model file is not this run's" in err
    )
    for trust in (False, True):  # named before SB3 is asked, trusted or not
        with pytest.raises(ValueError, match=r"a SAC model .* args\.yml says algo: ppo"):
            load_policy(str(run), _run_env(runs["ppo"]), trust=trust)


def test_the_readme_names_the_files_that_are_code() -> None:
    # The probe: the README said nothing about trusting run or sweep folders.
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    start = readme.index("**Trust boundary**")
    text = " ".join(readme[start : start + 600].split())
    for name in ("`replay_buffer.pkl`", "`tuner.pkl`", "are code", "`--trust-run`"):
        assert name in text, name
    assert "trust a folder from someone else before resuming from it" in text
