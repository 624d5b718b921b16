"""train.py and policies.sb3: training, run folders, hyperparameters, resume, reloading."""

from __future__ import annotations

import csv
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from policies.rollout import EpisodeSpec, make_env, run_episode
from policies.sb3 import ScenarioMixture, load_hyperparams, make_run_env, read_args, resume
from policies.sb3_config import hyperparams_keys, parse_assignments
from rs_gym.wrappers import RiskShadowingObservation

ROOT = Path(__file__).resolve().parents[1]
INTERSECTION = "rs_gym/intersection-v0"
# a tiny PPO: 64-step rollouts, one epoch, a small net
pytestmark = pytest.mark.filterwarnings("ignore:tensorboard is not installed")
TINY = ["n_steps=64", "batch_size=32", "n_epochs=1", "policy_kwargs={net_arch: [16]}"]


def _train_module():
    spec = importlib.util.spec_from_file_location("train_script", ROOT / "train.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def train_main(
    tmp_path: Path, capsys: pytest.CaptureFixture, *extra: str, progress_bar: bool = False
) -> Path:
    argv = [
        "--scenario",
        "truck_obstruction",
        "--randomize",
        "--runs-dir",
        str(tmp_path),
        "--eval-freq",
        "64",
        "--eval-episodes",
        "1",
        "--checkpoint-freq",
        "64",
        *([] if progress_bar else ["--no-progress-bar"]),
        *extra,
    ]
    assert _train_module().main(argv) == 0
    captured = capsys.readouterr()
    train_main.stderr = captured.err  # type: ignore[attr-defined]
    return Path(captured.out.strip().splitlines()[-1])


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_help() -> None:
    result = subprocess.run(
        [sys.executable, "train.py", "--help"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    for option in ("--shadowing", "--scenario", "--hp", "--resume", "--n-envs", "--algo"):
        assert option in result.stdout


@pytest.mark.parametrize("shadowing", [False, True], ids=["plain", "shadowing"])
def test_train_reload_evaluate(
    tmp_path: Path, capsys: pytest.CaptureFixture, shadowing: bool
) -> None:
    flags = ["--shadowing", "--shadowing-config", "margin=0.5"] if shadowing else []
    run_dir = train_main(tmp_path, capsys, "--timesteps", "128", "--hp", *TINY, *flags)
    kind = "shadowing" if shadowing else "plain"
    assert run_dir.parent == tmp_path
    assert run_dir.name.startswith(f"intersection-v0__ppo__{kind}__0__")
    for name in ("model.zip", "args.yml", "hyperparams.yml", "versions.yml", "evaluations.csv"):
        assert (run_dir / name).is_file(), name
    assert sorted(p.name for p in (run_dir / "checkpoints").iterdir()) == [
        "model_128_steps.zip",
        "model_64_steps.zip",
    ]
    args = read_args(run_dir)
    assert args["shadowing"] is shadowing
    assert args["scenarios"] == ["truck_obstruction"]
    assert args["shadowing_config"]["horizon"] == 8.0
    hyperparams = yaml.safe_load((run_dir / "hyperparams.yml").read_text())
    assert hyperparams["n_steps"] == 64 and hyperparams["gamma"] == 0.99
    monitor = list((run_dir / "monitor").glob("*.monitor.csv"))
    assert len(monitor) == 1 and "goal_reached" in monitor[0].read_text().splitlines()[1]
    evaluations = rows(run_dir / "evaluations.csv")
    assert [int(r["timesteps"]) for r in evaluations] == [0, 64, 128]
    progress = rows(run_dir / "logs" / "0" / "progress.csv")
    assert {"eval/collision_rate", "eval/rms_jerk", "eval/goal_rate"} <= set(progress[0])

    # evaluate.py's code path: the env built and wrapped as in training, the model reloaded
    spec = EpisodeSpec("intersection", "truck_obstruction", f"sb3:{run_dir}", 7, True)
    env = make_env(spec)
    assert isinstance(env, RiskShadowingObservation) is shadowing
    if shadowing:
        assert env.config.margin == 0.5  # the run's ShadowingConfig, not the default
    assert env.observation_space.shape == (21,)
    record = run_episode(spec, env=env)
    assert len(record.steps) > 2
    assert record.metrics().duration > 0


def test_resume_continues_run(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    run_dir = train_main(tmp_path, capsys, "--timesteps", "64", "--hp", *TINY)
    argv = ["--resume", str(run_dir), "--timesteps", "128", "--no-progress-bar"]
    assert _train_module().main(argv) == 0
    assert Path(capsys.readouterr().out.strip().splitlines()[-1]) == run_dir
    assert len(list(tmp_path.iterdir())) == 1  # no new run folder
    assert (run_dir / "logs" / "1" / "progress.csv").is_file()
    assert (run_dir / "monitor" / "s1-env0.monitor.csv").is_file()
    assert [int(r["timesteps"]) for r in rows(run_dir / "evaluations.csv")] == [0, 64, 128]
    assert read_args(run_dir)["timesteps"] == 128
    assert resume(run_dir, progress_bar=False) == run_dir  # already done: a no-op


def test_subproc_envs_and_progress_bar(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    hp = ["n_steps=32", "batch_size=32", "n_epochs=1", "policy_kwargs={net_arch: [16]}"]
    extra = ["--n-envs", "2", "--timesteps", "128", "--scenario", "crossing", "turning"]
    run_dir = train_main(tmp_path, capsys, *extra, "--hp", *hp, progress_bar=True)
    assert "128/128" in train_main.stderr  # the tqdm progress bar
    assert read_args(run_dir)["scenarios"] == ["crossing", "turning"]
    monitors = sorted(p.name for p in (run_dir / "monitor").iterdir())
    assert monitors == ["s0-env0.monitor.csv", "s0-env1.monitor.csv"]
    assert "scenario" in (run_dir / "monitor" / monitors[0]).read_text().splitlines()[1]


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_smoke(tmp_path: Path, capsys: pytest.CaptureFixture, algo: str) -> None:
    hp = ["learning_starts=32", "batch_size=16", "policy_kwargs={net_arch: [16]}"]
    run_dir = train_main(tmp_path, capsys, "--algo", algo, "--timesteps", "64", "--hp", *hp)
    assert (run_dir / "model.zip").is_file() and (run_dir / "replay_buffer.pkl").is_file()
    record = run_episode(EpisodeSpec("intersection", "crossing", f"sb3:{run_dir}", 0))
    assert record.steps


def test_yaml_rejects_unknown_keys(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"unknown hyperparameter 'learning_rat'.*learning_rate"):
        load_hyperparams("ppo", INTERSECTION, overrides={"learning_rat": 1e-4})
    path = tmp_path / "ppo.yml"
    path.write_text("default:\n  policy: MlpPolicy\n  n_step: 128\n")
    with pytest.raises(ValueError, match=r"\[default\]: unknown hyperparameter 'n_step'.*n_steps"):
        load_hyperparams("ppo", INTERSECTION, path)
    path.write_text("default:\n  policy: MlpPolicy\nrs_gym/intersecton-v0:\n  n_steps: 1\n")
    with pytest.raises(ValueError, match=r"unknown section 'rs_gym/intersecton-v0'"):
        load_hyperparams("ppo", INTERSECTION, path)
    path.write_text("rs_gym/intersection-v0:\n  n_steps: 1\n")
    with pytest.raises(ValueError, match="default"):
        load_hyperparams("ppo", INTERSECTION, path)
    with pytest.raises(ValueError, match="action_noise_std"):  # off-policy only
        load_hyperparams("ppo", INTERSECTION, overrides={"action_noise_std": 0.1})


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_shipped_hyperparams_load(algo: str) -> None:
    for env_id in (INTERSECTION, "rs_gym/following-v0"):
        params = load_hyperparams(algo, env_id)
        assert params["policy"] == "MlpPolicy"
        assert set(params) <= set(hyperparams_keys(algo))


def test_cli_errors_name_the_fix(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    main = _train_module().main
    assert main(["--scenario", "trukc", "--runs-dir", str(tmp_path)]) == 2
    assert "valid: all, truck_obstruction" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--hp", "learning_rate"])
    assert "expected key=value" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--shadowing", "--shadowing-config", "marg=1"])
    assert "unknown ShadowingConfig field 'marg'; valid: horizon" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_parse_assignments_plain_yaml() -> None:
    parsed = parse_assignments(["learning_rate=1e-4", "n_steps=256", "ent_coef=auto", "x=null"])
    assert parsed == {"learning_rate": 1e-4, "n_steps": 256, "ent_coef": "auto", "x": None}
    assert isinstance(parsed["learning_rate"], float)


def test_scenario_mixture_is_seeded() -> None:
    names = ["truck_obstruction", "crossing", "following", "turning"]

    def draws(seed: int) -> list[str]:
        env = make_run_env(INTERSECTION, names, randomize=True, shadowing=True)
        assert isinstance(env.env, ScenarioMixture)
        drawn = [env.reset(seed=seed)[1]["scenario"]]
        drawn += [env.reset()[1]["scenario"] for _ in range(11)]
        assert env.unwrapped.scenario.name == drawn[-1]
        return drawn

    assert draws(3) == draws(3)
    assert len(set(draws(3))) > 1
