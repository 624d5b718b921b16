"""Scale-out on Ray: evaluate.py --backend ray and train.py --sweep (Ray Tune).

One local Ray instance (2 CPUs) serves the module; episode counts and timesteps are tiny.
"""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from policies.evaluation import cli as evaluate_cli
from policies.sb3 import cli as train_cli
from policies.sb3.sweep import expand_grid, load_sweep, train_trial

ray = pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.filterwarnings(
    "ignore:tensorboard is not installed", "ignore::DeprecationWarning"
)
EPISODES = ["--scenarios", "truck_obstruction", "--randomize", "--episodes", "2"]
TINY_HP = {"n_steps": 128, "batch_size": 64, "n_epochs": 1, "policy_kwargs": {"net_arch": [16]}}


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False)
    yield
    if started:
        ray.shutdown()


def _read(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_importing_the_packages_loads_no_ray() -> None:
    code = (
        "import sys, policies.evaluation, policies.evaluation.cli, policies.sb3.cli,"
        " policies.sb3.sweep, policies.evaluation.ray_backend;"
        " print(sorted(m for m in sys.modules if m == 'ray' or m.startswith('ray.')))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == "[]"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--ray-address", "auto"], "--ray-address needs --backend ray"),
        (["--backend", "ray", "--workers", "2"], "--workers is for --backend local"),
        (["--backend", "dask"], "argument --backend: invalid choice: 'dask'"),
    ],
)
def test_bad_ray_options_of_evaluate_are_named(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        evaluate_cli.parse_args([*argv, "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_the_default_backend_is_the_local_pool(tmp_path: Path) -> None:
    args = evaluate_cli.parse_args(["--out", str(tmp_path)])
    assert (args.backend, args.workers, args.ray_address) == ("local", 1, None)


def _sweep_file(tmp_path: Path, **changes: object) -> Path:
    sweep = {
        "name": "tiny",
        "storage_path": str(tmp_path / "sweeps"),
        "param_space": {
            "scenarios": "truck_obstruction",
            "seed": {"grid_search": [0, 1]},
            "timesteps": 256,
            "eval_freq": 256,
            "eval_episodes": 1,
            "checkpoint_freq": 0,
            "hp": TINY_HP,
        },
        "evaluate": {"episodes": 2, "policies": ["risk-maps"]},
    }
    sweep.update(changes)
    path = tmp_path / "sweep.yml"
    path.write_text(yaml.safe_dump(sweep))
    return path


@pytest.mark.parametrize(
    ("changes", "argv", "message"),
    [
        ({"trials": 3}, [], "unknown key 'trials'; valid: name, storage_path, param_space"),
        (
            {"param_space": {"lr": 1}},
            [],
            "param_space: unknown key 'lr'; valid: algo, extractor, env",
        ),
        ({"param_space": {"runs_dir": "x"}}, [], "param_space.runs_dir: set by the sweep"),
        (
            {"param_space": {"hp": {"n_steps": {"grid_search": [128, 0]}}}},
            [],
            "trial 1 (hp.n_steps=0)",
        ),
        ({"evaluate": {"episode": 2}}, [], "evaluate: unknown key 'episode'"),
        ({"evaluate": {"scenarios": ["crowded_20"]}}, [], "another number of agents"),
        ({}, ["--seed", "3"], "param_space.seed is a grid; drop the command-line value"),
        ({}, ["--runs-dir", "x"], "--runs-dir does not apply to --sweep"),
        ({}, ["--resume", "x"], "--sweep and --resume exclude each other"),
    ],
)
def test_bad_sweeps_are_refused_before_ray_starts(
    tmp_path: Path,
    capsys: pytest.CaptureFixture,
    changes: dict,
    argv: list[str],
    message: str,
) -> None:
    path = _sweep_file(tmp_path, **changes)
    try:
        code = train_cli.main(["--sweep", str(path), *argv])
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    assert code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "sweeps").exists()


def test_ray_address_without_sweep_is_refused(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as exit_info:
        train_cli.main(["--ray-address", "auto"])
    assert exit_info.value.code == 2
    assert "--ray-address needs --sweep" in capsys.readouterr().err


def test_the_grid_is_tunes_grid_search_at_any_depth(tmp_path: Path) -> None:
    variants, keys = expand_grid(
        {"shadowing": {"grid_search": [False, True]}, "hp": {"gamma": {"grid_search": [0.9, 1]}}}
    )
    assert keys == ["shadowing", "hp.gamma"]
    assert [(v["shadowing"], v["hp"]["gamma"]) for v in variants] == [
        (False, 0.9),
        (False, 1),
        (True, 0.9),
        (True, 1),
    ]
    sweep = load_sweep(_sweep_file(tmp_path), {"timesteps": 128, "hp": {"n_epochs": 2}})
    assert len(sweep.variants) == 2
    assert sweep.param_space["timesteps"] == 128
    assert sweep.param_space["hp"] == {**TINY_HP, "n_epochs": 2}  # merged, not replaced


def test_ray_backend_gives_the_same_outputs_as_one_worker(
    local_ray: None, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    outs = {}
    for name, backend in (("workers", ["--workers", "1"]), ("ray", ["--backend", "ray"])):
        outs[name] = tmp_path / name
        assert evaluate_cli.main([*EPISODES, *backend, "--out", str(outs[name])]) == 0
    assert "ray, 2 CPUs" in capsys.readouterr().err  # the progress bar
    for name in ("episodes.csv", "summary.json", "summary.csv", "false_filters.csv"):
        assert (outs["ray"] / name).read_bytes() == (outs["workers"] / name).read_bytes(), name
    assert len(_read(outs["ray"] / "episodes.csv")) == 4


@pytest.mark.slow
def test_ray_backend_writes_the_same_videos(local_ray: None, tmp_path: Path) -> None:
    argv = ["--scenarios", "truck_obstruction", "--policies", "risk-maps", "--video"]
    assert evaluate_cli.main([*argv, "--out", str(tmp_path / "w")]) == 0
    assert evaluate_cli.main([*argv, "--backend", "ray", "--out", str(tmp_path / "r")]) == 0
    [gif] = (tmp_path / "w" / "videos").glob("*.gif")  # the driver writes the task's bytes
    assert (tmp_path / "r" / "videos" / gif.name).read_bytes() == gif.read_bytes()


@pytest.mark.slow
def test_a_signal_stops_a_ray_run_and_keeps_the_finished_episodes(
    local_ray: None, tmp_path: Path
) -> None:
    out = tmp_path / "res"
    address = ray.get_runtime_context().gcs_address  # the module's instance, as a cluster
    argv = ["--envs", "following", "--scenarios", "strong_brake", "--policies", "risk-maps"]
    argv += ["--randomize", "--episodes", "300", "--backend", "ray", "--ray-address", address]
    process = subprocess.Popen(
        [sys.executable, "evaluate.py", *argv, "--out", str(out)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 300
        partial = out / "episodes.partial.csv"  # the rows so far (episodes.csv at the end)
        while not partial.exists() or len(_read(partial)) < 2:
            assert process.poll() is None, process.communicate()
            assert time.monotonic() < deadline, "no episode finished in time"
            time.sleep(0.2)
        process.send_signal(signal.SIGTERM)
        sent = time.monotonic()
        stdout, stderr = process.communicate(timeout=60)
        assert time.monotonic() - sent < 30  # tasks cancelled, Ray shut down
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 143, stderr
    rows = _read(out / "episodes.csv")
    assert 2 <= len(rows) < 300
    assert f"stopped after {len(rows)} of 300 episodes" in stderr
    assert (out / "summary.json").exists() and "risk-maps" in stdout


def test_a_trial_continues_the_run_in_its_folder(tmp_path: Path) -> None:
    config = {
        "scenarios": ["truck_obstruction"],
        "timesteps": 128,
        "eval_freq": 0,
        "checkpoint_freq": 0,
        "hp": TINY_HP,
    }
    first = train_trial(config, tmp_path)
    assert (first / "model.zip").is_file()
    assert train_trial(config, tmp_path) == first  # restored: already finished, kept
    (first / "model.zip").unlink()  # a run that saved nothing starts again
    again = train_trial(config, tmp_path)
    assert (again / "model.zip").is_file()
    assert [p.parent for p in tmp_path.glob("*/args.yml")] == [again]


@pytest.mark.slow
def test_a_sweep_trains_every_trial_evaluates_them_alike_and_restores(
    local_ray: None, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    path = _sweep_file(tmp_path)
    assert train_cli.main(["--sweep", str(path)]) == 0
    out = capsys.readouterr().out
    folder = tmp_path / "sweeps" / "tiny"
    assert out.strip().splitlines()[-1] == str(folder)
    assert "seed=0" in out and "seed=1" in out and "risk-maps" in out  # the results table
    results = _read(folder / "results.csv")
    assert [(r["seed"], r["policy"]) for r in results] == [
        ("0", "sb3"),
        ("1", "sb3"),
        ("-", "risk-maps"),
    ]
    for row in results[:2]:
        run = Path(row["run_dir"])
        assert run.parent.parent == folder / "runs" and (run / "model.zip").is_file()
        assert float(row["train/timesteps"]) == 256
    episodes = _read(folder / "evaluation" / "episodes.csv")
    seeds = {}
    for row in episodes:
        seeds.setdefault(row["policy"], []).append((row["scenario"], row["seed"]))
    assert len(seeds) == 3 and len({tuple(v) for v in seeds.values()}) == 1  # same episodes
    # Tuner.can_restore / Tuner.restore: the same command again restores the finished sweep;
    # Tune's state is pickles, so only a trusted folder is restored
    assert train_cli.main(["--sweep", str(path)]) == 2
    assert "--trust-run" in capsys.readouterr().err
    assert train_cli.main(["--sweep", str(path), "--trust-run"]) == 0
    assert "resuming the sweep" in capsys.readouterr().err
    assert _read(folder / "results.csv") == results
    # a changed sweep file for the same folder is refused
    _sweep_file(tmp_path, evaluate={"episodes": 3})
    assert train_cli.main(["--sweep", str(path)]) == 2
    assert "holds another sweep" in capsys.readouterr().err
