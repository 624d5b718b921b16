"""train.py and policies.sb3: training, run folders, hyperparameters, resume, reloading."""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import yaml
from stable_baselines3.common.env_util import is_wrapped, unwrap_wrapper

import rs_gym
from policies.evaluation.rollout import EpisodeSpec, make_env, make_policy, run_episode
from policies.sb3 import (
    ScenarioMixture,
    check_run,
    load_hyperparams,
    make_run_env,
    read_args,
    resume,
    train,
)
from policies.sb3.cli import build_parser
from policies.sb3.config import (
    TrainArgs,
    hyperparams_keys,
    parse_assignments,
    resolve_scenarios,
    scenario_key,
)
from policies.sb3.stopping import StopRequest, TrainingInterrupted
from policies.sb3.training import latest_model, run_kind, saved_timesteps
from rs_gym.wrappers import RiskShadowingObservation, sound_config

ROOT = Path(__file__).resolve().parents[1]
INTERSECTION = "rs_gym/intersection-v0"
DENSE = "rs_gym/intersection-dense-v0"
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
    for name in (
        "model.zip",
        "best_model.zip",  # SB3's EvalCallback
        "args.yml",
        "hyperparams.yml",
        "versions.yml",
        "evaluations.csv",
    ):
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
    assert [p.name for p in monitor] == ["0.monitor.csv"]  # SB3's make_vec_env names
    assert "goal_reached" in monitor[0].read_text().splitlines()[1]
    evaluations = rows(run_dir / "evaluations.csv")
    assert [int(r["timesteps"]) for r in evaluations] == [0, 64, 128]
    assert {"goal_rate", "collision_rate", "rms_jerk", "mean_reward"} <= set(evaluations[0])
    progress = rows(run_dir / "logs" / "0" / "progress.csv")
    # SB3's eval/* (success_rate from info["is_success"]) and ours
    keys = {"eval/mean_reward", "eval/success_rate", "eval/collision_rate", "eval/rms_jerk"}
    assert keys <= set(progress[0])
    goal_rates = [float(r["goal_rate"]) for r in evaluations]
    success = [float(r["eval/success_rate"]) for r in progress if r["eval/success_rate"]]
    assert success == goal_rates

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
    # the resume's env is numbered on after the first segment's
    assert sorted(p.name for p in (run_dir / "monitor").iterdir()) == [
        "0.monitor.csv",
        "1.monitor.csv",
    ]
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
    assert monitors == ["0.monitor.csv", "1.monitor.csv"]
    assert "scenario" in (run_dir / "monitor" / monitors[0]).read_text().splitlines()[1]


# The observation of each kind of run: (train.py flags, the wrapper's blank mode or None).
DENSE_KINDS = {
    "plain": ([], None),
    "shadowing": (["--shadowing"], "filtered"),
    "reach": (["--shadowing", "--blank", "out_of_reach"], "out_of_reach"),
}


@pytest.mark.parametrize("kind", list(DENSE_KINDS))
def test_train_on_dense(tmp_path: Path, capsys: pytest.CaptureFixture, kind: str) -> None:
    # The dense intersection selects by config["ego_route"]: --scenario names the ego route.
    argv = ["--env", "dense", "--scenario", "left", "--randomize", "--timesteps", "256"]
    argv += ["--runs-dir", str(tmp_path), "--eval-freq", "128", "--eval-episodes", "1"]
    argv += ["--checkpoint-freq", "0", "--no-progress-bar", "--hp", *TINY]
    flags, blank = DENSE_KINDS[kind]
    assert _train_module().main(argv + flags) == 0
    run_dir = Path(capsys.readouterr().out.strip().splitlines()[-1])
    assert run_dir.name.startswith(f"intersection-dense-v0__ppo__{kind}__0__")
    assert (run_dir / "model.zip").is_file()
    args = read_args(run_dir)
    assert args["env"] == DENSE and args["scenarios"] == ["left"]
    assert args["blank"] == (blank or "filtered") and run_kind(args) == kind
    assert [int(r["timesteps"]) for r in rows(run_dir / "evaluations.csv")] == [0, 128, 256]
    # evaluate.py's path: the env built as in training, on the route asked for
    env = make_env(EpisodeSpec("dense", "left", f"sb3:{run_dir}", 0))
    assert isinstance(env, RiskShadowingObservation) is (blank is not None)
    if blank is not None:
        assert env.blank == blank  # the run's mode, not the default
    assert env.unwrapped.config["ego_route"] == "left"
    observation, _ = env.reset(seed=0)
    action, _ = make_policy(f"sb3:{run_dir}", env).predict(observation)
    assert env.action_space.contains(action)


def test_dense_scenarios_are_ego_routes() -> None:
    assert scenario_key(DENSE) == "ego_route" and scenario_key(INTERSECTION) == "scenario"
    # all: every ego route; none: the default route
    assert resolve_scenarios(DENSE, ["all"]) == ["straight", "left", "right"]
    assert resolve_scenarios(DENSE, []) == ["straight"]
    with pytest.raises(ValueError, match=r"unknown scenario 'crossing'.*straight, left, right"):
        resolve_scenarios(DENSE, ["crossing"])
    env = make_run_env(DENSE, ["right"], randomize=False, shadowing=False)
    env.reset(seed=0)
    assert env.unwrapped.config["ego_route"] == "right"
    env = make_run_env(DENSE, resolve_scenarios(DENSE, ["all"]), randomize=True, shadowing=False)
    drawn = []
    for k in range(6):
        _, info = env.reset(seed=k)
        assert env.unwrapped.config["ego_route"] == info["scenario"]
        assert env.unwrapped.scenario.name == info["scenario"]
        drawn.append(info["scenario"])
    assert len(set(drawn)) > 1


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
    assert main(["--hp", "learning_rate"]) == 2
    assert "expected key=value" in capsys.readouterr().err
    assert main(["--shadowing", "--shadowing-config", "marg=1"]) == 2
    assert "unknown ShadowingConfig field 'marg'; valid: horizon" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


# Bad inputs of train.py: (extra arguments, files to write first, what stderr must name).
# "{dir}" is the case's folder; the run folder would go to {dir}/runs.
BadInput = tuple[list[str], dict[str, bytes], str]
BAD_INPUTS: dict[str, BadInput] = {
    "learning_rate_abc": (["--hp", "learning_rate=abc"], {}, "'learning_rate'"),
    "n_steps_negative": (["--hp", "n_steps=-5"], {}, "'n_steps'"),
    "n_steps_float": (["--hp", "n_steps=1.5"], {}, "'n_steps'"),
    "batch_size_zero": (["--hp", "batch_size=0"], {}, "'batch_size'"),
    "policy_kwargs_yaml": (["--hp", "policy_kwargs={net_arch: [16]"], {}, "'policy_kwargs'"),
    "yaml_corrupt": (
        ["--hyperparams-file", "{dir}/ppo.yml"],
        {"ppo.yml": b"default:\n  policy: MlpPolicy\n  n_steps: [64\n"},
        "{dir}/ppo.yml",
    ),
    "yaml_binary": (
        ["--hyperparams-file", "{dir}/ppo.yml"],
        {"ppo.yml": bytes(range(256)) * 4},
        "{dir}/ppo.yml",
    ),
    "device": (["--device", "gpu"], {}, "--device"),
    "runs_dir_unwritable": (["--runs-dir", "{dir}/file/runs"], {"file": b""}, "--runs-dir"),
}
# More of the same kinds, checked in-process (each subprocess costs seconds of imports).
MORE_BAD_INPUTS: dict[str, BadInput] = {
    "policy_kwargs_list": (["--hp", "policy_kwargs=[16]"], {}, "'policy_kwargs'"),
    "policy_kwargs_key": (["--hp", "policy_kwargs={net_arch: [16], nett: 1}"], {}, "'nett'"),
    "batch_size_one": (["--hp", "batch_size=1"], {}, "`batch_size` must be greater than 1"),
    "yaml_nul": (
        ["--hyperparams-file", "{dir}/ppo.yml"],
        {"ppo.yml": b"default:\n  policy: \x00\n"},
        "{dir}/ppo.yml",
    ),
    "yaml_bad_value": (
        ["--hyperparams-file", "{dir}/ppo.yml"],
        {"ppo.yml": b"default:\n  policy: MlpPolicy\n  n_steps: -5\n"},
        "{dir}/ppo.yml [default]: hyperparameter 'n_steps'",
    ),
    "yaml_missing": (["--hyperparams-file", "{dir}/nope.yml"], {}, "{dir}/nope.yml"),
    "yaml_folder": (["--hyperparams-file", "{dir}"], {}, "{dir}: cannot read"),
    "device_index": (["--device", "cuda:x"], {}, "--device"),
    "shadowing_config": (
        ["--shadowing", "--shadowing-config", "margin=abc"],
        {},
        "margin",
    ),
    "blank_without_shadowing": (["--blank", "out_of_reach"], {}, "needs --shadowing"),
    "shadowing_config_without_shadowing": (
        ["--shadowing-config", "margin=0.5"],
        {},
        "--shadowing-config needs --shadowing",
    ),
    "stock_scenario": (
        ["--env", "intersection-v0", "--scenario", "crossing"],
        {},
        "--scenario: the stock env intersection-v0 has no scenarios",
    ),
    "stock_randomize": (["--env", "intersection-v0", "--randomize"], {}, "--randomize: the"),
    "stock_blank": (
        ["--env", "intersection-v0", "--shadowing", "--blank", "out_of_reach"],
        {},
        "--blank out_of_reach: a stock env's wrapper",
    ),
    "stock_unknown_id": (["--env", "intersection-v9"], {}, "stock highway-env id: intersection-v0"),
    "stock_shadowing_config": (
        ["--env", "intersection-v0", "--shadowing", "--shadowing-config", "margin=-1"],
        {},
        "margin",
    ),
}


def _bad_argv(folder: Path, case: BadInput) -> list[str]:
    extra, files, _ = case
    folder.mkdir()
    for name, content in files.items():
        (folder / name).write_bytes(content)
    argv = ["--runs-dir", str(folder / "runs"), "--timesteps", "64", "--no-progress-bar"]
    return argv + [arg.replace("{dir}", str(folder)) for arg in extra]


def _check_bad_input(folder: Path, case: BadInput, returncode: int, stderr: str) -> None:
    lines = stderr.strip().splitlines()
    assert returncode == 2, stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    assert case[2].replace("{dir}", str(folder)) in lines[0]
    assert not (folder / "runs").exists()  # no run folder, not even the runs folder
    assert sorted(p.name for p in folder.iterdir()) == sorted(case[1])


def _run_bad_input(folder: Path, case: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "train.py", *_bad_argv(folder, BAD_INPUTS[case])],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


@pytest.fixture(scope="module")
def bad_input_results(
    tmp_path_factory: pytest.TempPathFactory,
) -> dict[str, tuple[Path, subprocess.CompletedProcess]]:
    """Run every bad input at once (each is a fresh interpreter: seconds of imports)."""
    root = tmp_path_factory.mktemp("bad_inputs")
    with ThreadPoolExecutor(max_workers=min(len(BAD_INPUTS), 2 * (os.cpu_count() or 1))) as pool:
        futures = {case: pool.submit(_run_bad_input, root / case, case) for case in BAD_INPUTS}
        return {case: (root / case, future.result()) for case, future in futures.items()}


@pytest.mark.slow  # the fixture starts 9 interpreters: ~20 s on 2 busy cores
@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_one_line_error(
    bad_input_results: dict[str, tuple[Path, subprocess.CompletedProcess]], case: str
) -> None:
    folder, result = bad_input_results[case]
    assert "Traceback" not in result.stderr
    _check_bad_input(folder, BAD_INPUTS[case], result.returncode, result.stderr)


@pytest.mark.parametrize("case", list(MORE_BAD_INPUTS))
def test_more_bad_inputs_in_process(
    tmp_path: Path, capsys: pytest.CaptureFixture, case: str
) -> None:
    folder = tmp_path / "case"
    returncode = _train_module().main(_bad_argv(folder, MORE_BAD_INPUTS[case]))
    _check_bad_input(folder, MORE_BAD_INPUTS[case], returncode, capsys.readouterr().err)


def test_hyperparameter_rules() -> None:
    def error(algo: str = "ppo", **overrides: object) -> str:
        with pytest.raises(ValueError) as info:
            load_hyperparams(algo, INTERSECTION, overrides=overrides)
        return str(info.value)

    assert "'gamma' must be a number >= 0 and <= 1, got 1.5" in error(gamma=1.5)
    assert "'learning_rate' must be a finite number > 0" in error(learning_rate=float("nan"))
    assert "'n_epochs' must be an integer >= 1, got True" in error(n_epochs=True)
    assert "'policy_kwargs.net_arch'" in error(policy_kwargs={"net_arch": [0]})
    assert "must be one of tanh, relu" in error(policy_kwargs={"activation_fn": "sigmoid"})
    assert "'policy' must be one of MlpPolicy" in error(policy="MlpPolicyy")
    assert "'ent_coef' must be 'auto', 'auto_<initial value>'" in error("sac", ent_coef="x")
    assert "'train_freq'" in error("td3", train_freq=[4, "epsiode"])
    # integral floats of integer keys are ints (YAML reads 1e6 as a float)
    params = load_hyperparams("sac", INTERSECTION, overrides={"buffer_size": 1e6})
    assert params["buffer_size"] == 1_000_000 and isinstance(params["buffer_size"], int)
    params = load_hyperparams("sac", INTERSECTION, overrides={"ent_coef": "auto_0.1"})
    assert params["ent_coef"] == "auto_0.1"


def test_stop_before_the_run_folder_leaves_nothing(tmp_path: Path) -> None:
    stop = StopRequest()
    stop.set(15)
    args = TrainArgs(runs_dir=str(tmp_path / "runs"), timesteps=64, hp=parse_assignments(TINY))
    with pytest.raises(TrainingInterrupted) as info:
        train(args, stop=stop)
    assert info.value.run_dir is None and info.value.exit_code == 143
    assert not (tmp_path / "runs").exists()


def test_resume_at_target_writes_model(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    run_dir = train_main(tmp_path, capsys, "--timesteps", "64", "--hp", *TINY)
    assert check_run(run_dir) == run_dir / "model.zip"
    # a run killed after its last checkpoint, before model.zip was written
    (run_dir / "model.zip").unlink()
    with pytest.raises(
        FileNotFoundError, match=r"stopped at 64 of 64 .*model_64_steps.zip.*--resume"
    ):
        check_run(run_dir)
    assert latest_model(run_dir) == (run_dir / "checkpoints" / "model_64_steps.zip", None)
    assert resume(run_dir, progress_bar=False) == run_dir
    assert "wrote model.zip from model_64_steps.zip" in capsys.readouterr().err
    assert check_run(run_dir) == run_dir / "model.zip"
    assert saved_timesteps(run_dir / "model.zip") == 64
    assert not (run_dir / "logs" / "1").exists()  # nothing was trained

    # model.zip older than the run's (new) total: a resume with a larger total was stopped
    (run_dir / "args.yml").write_text(
        (run_dir / "args.yml").read_text().replace("timesteps: 64", "timesteps: 1000")
    )
    with pytest.raises(ValueError, match=r"holds 64 of the run's 1000 timesteps.*--resume"):
        check_run(run_dir)


def test_check_run_names_what_is_missing(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no such run folder"):
        check_run(tmp_path / "nope")
    with pytest.raises(FileNotFoundError, match=r"no args\.yml"):
        check_run(tmp_path)
    (tmp_path / "args.yml").write_text("algo: ppo\ntimesteps: 64\n")
    with pytest.raises(FileNotFoundError, match=r"no model\.zip and no checkpoint.*train it again"):
        check_run(tmp_path)
    (tmp_path / "model.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match=r"model.zip: not a readable stable-baselines3 model"):
        check_run(tmp_path)
    (tmp_path / "args.yml").write_bytes(b"algo: [ppo\n")
    with pytest.raises(ValueError, match=r"args.yml: the run's arguments file is not valid YAML"):
        check_run(tmp_path)
    (tmp_path / "args.yml").write_text("algo: a2c\n")  # not an algorithm of train.py
    with pytest.raises(ValueError, match=r"not the arguments of a train\.py run"):
        check_run(tmp_path)


def test_parse_assignments_plain_yaml() -> None:
    parsed = parse_assignments(["learning_rate=1e-4", "n_steps=256", "ent_coef=auto", "x=null"])
    assert parsed == {"learning_rate": 1e-4, "n_steps": 256, "ent_coef": "auto", "x": None}
    assert isinstance(parsed["learning_rate"], float)


def test_scenario_mixture_is_seeded() -> None:
    names = ["truck_obstruction", "crossing", "following", "turning"]

    def draws(seed: int | None, run_seed: int = 0) -> list[str]:
        env = make_run_env(INTERSECTION, names, randomize=True, shadowing=True, seed=run_seed)
        assert is_wrapped(env, ScenarioMixture) and is_wrapped(env, RiskShadowingObservation)
        drawn = [env.reset(seed=seed)[1]["scenario"]]
        drawn += [env.reset()[1]["scenario"] for _ in range(11)]
        assert unwrap_wrapper(env, ScenarioMixture).scenario == drawn[-1]
        assert env.unwrapped.scenario.name == drawn[-1]
        return drawn

    assert draws(3) == draws(3)
    assert len(set(draws(3))) > 1
    # without a reset seed the draws follow the run's seed: no unseeded generator
    assert draws(None, run_seed=5) == draws(None, run_seed=5)
    assert draws(None, run_seed=5) != draws(None, run_seed=6)


def test_success_info_for_sb3() -> None:
    env = make_run_env(INTERSECTION, ["truck_obstruction"], randomize=False, shadowing=False)
    _, info = env.reset(seed=0)
    assert info["is_success"] is False
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step([1.0])
        assert info["is_success"] is info["goal_reached"]
        done = terminated or truncated


def test_options_are_generated_from_train_args() -> None:
    actions = build_parser()._actions
    assert all(action.help for action in actions)  # every field has its docstring line
    flags = {flag for action in actions for flag in action.option_strings}
    assert flags - {"-h", "--help"} == {
        "--algo",
        "--extractor",
        "--env",
        "--scenario",
        "--randomize",
        "--shadowing",
        "--blank",
        "--shadowing-config",
        "--env-options",
        "--no-ego-hypotheses",
        "--timesteps",
        "--seed",
        "--n-envs",
        "--device",
        "--hp",
        "--hyperparams-file",
        "--runs-dir",
        "--eval-freq",
        "--eval-episodes",
        "--checkpoint-freq",
        "--torch-threads",
        "--no-progress-bar",
        "--verbose",
        "--resume",
        "--sweep",  # cli.py's own options, next to the TrainArgs fields
        "--trust-run",
        "--ray-address",
    }


def test_resume_rejects_new_run_options(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as info:
        _train_module().main(["--resume", "runs/x", "--seed", "3"])
    assert info.value.code == 2
    assert "not --seed; only --timesteps, --n-envs" in capsys.readouterr().err


def test_runs_from_before_the_blank_option_load_as_filtered(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    # an args.yml written before TrainArgs had `blank`: a shadowing run blanked every filtered
    # agent; evaluate.py and --resume read it so
    run_dir = train_main(tmp_path, capsys, "--timesteps", "64", "--hp", *TINY, "--shadowing")
    args = read_args(run_dir)
    del args["blank"]
    (run_dir / "args.yml").write_text(yaml.safe_dump(args))
    assert run_kind(read_args(run_dir)) == "shadowing"
    env = make_env(EpisodeSpec("intersection", "truck_obstruction", f"sb3:{run_dir}", 0))
    assert isinstance(env, RiskShadowingObservation) and env.blank == "filtered"
    assert resume(run_dir, timesteps=128, progress_bar=False) == run_dir
    assert read_args(run_dir)["blank"] == "filtered"
    assert saved_timesteps(run_dir / "model.zip") == 128


@pytest.mark.parametrize("ego_flags", [(), ("--no-ego-hypotheses",)], ids=["sound", "paper"])
def test_a_shadowing_run_rebuilds_its_wrappers_ego(
    tmp_path: Path, capsys: pytest.CaptureFixture, ego_flags: tuple[str, ...]
) -> None:
    # new runs store the complete filter config (its behaviour model as plain values) and
    # train and evaluate with the sound ego unless --no-ego-hypotheses; a run saved before the
    # sound default (behaviour: null) is rebuilt with the constant-speed ego it trained with
    run_dir = train_main(
        tmp_path, capsys, "--timesteps", "64", "--hp", *TINY, "--shadowing", *ego_flags
    )
    args = read_args(run_dir)
    assert isinstance(args["shadowing_config"]["behaviour"], dict)
    assert args["shadowing_config"]["expiring_shadows"] is True  # sound_config()
    spec = EpisodeSpec("intersection", "truck_obstruction", f"sb3:{run_dir}", 0)
    env = make_env(spec)
    assert isinstance(env, RiskShadowingObservation)
    assert (env.ego_behaviour is None) == bool(ego_flags)
    assert env.config == sound_config()
    old = dict(args, shadowing_config=dataclasses.asdict(rs_gym.ShadowingConfig()))
    (run_dir / "args.yml").write_text(yaml.safe_dump(old))
    env = make_env(spec)
    assert env.ego_behaviour is None and env.config == rs_gym.ShadowingConfig()


# -- stock highway-env envs (--env intersection-v0) -----------------------------------------


STOCK = "intersection-v0"
STOCK_TINY = ["n_steps=32", "batch_size=16", "n_epochs=1", "policy_kwargs={net_arch: [16]}"]


def _train_stock(tmp_path: Path, capsys: pytest.CaptureFixture, *extra: str) -> Path:
    argv = [
        "--env",
        STOCK,
        "--runs-dir",
        str(tmp_path),
        "--timesteps",
        "64",
        "--eval-freq",
        "32",
        "--eval-episodes",
        "1",
        "--no-progress-bar",
        "--hp",
        *STOCK_TINY,
        *extra,
    ]
    assert _train_module().main(argv) == 0
    return Path(capsys.readouterr().out.strip().splitlines()[-1])


@pytest.mark.parametrize("shadowing", [False, True], ids=["plain", "shadowing"])
def test_train_on_a_stock_env(
    tmp_path: Path, capsys: pytest.CaptureFixture, shadowing: bool
) -> None:
    from envs.stock import STOCK_CONFIG, StockShadowingObservation, ego_speed_model
    from policies.sb3.env import StockInfo
    from policies.sb3.run import load_policy, observation_config, wrap_for_run

    run = _train_stock(tmp_path, capsys, *(["--shadowing"] if shadowing else []))
    kind = "shadowing" if shadowing else "plain"
    assert run.name.startswith(f"stock-{STOCK}__ppo__{kind}__0__")
    args = read_args(run)
    assert args["env"] == STOCK and args["scenarios"] == [] and args["env_config"] == {}
    # the stock filter: STOCK_CONFIG's plain fields (its behaviour model is implied)
    assert "behaviour" not in args["shadowing_config"]
    assert args["shadowing_config"]["rear_end"] == STOCK_CONFIG.rear_end
    evaluations = rows(run / "evaluations.csv")
    assert [int(r["timesteps"]) for r in evaluations] == [0, 32, 64]
    lines = next((run / "monitor").glob("*.monitor.csv")).read_text().splitlines()
    assert lines[1] == "r,l,t,crashed,goal_reached"
    # reload as evaluate.py does: the run's env config and wrapper
    env = make_run_env(
        STOCK, [], randomize=False, shadowing=False, env_config=observation_config(str(run))
    )
    assert is_wrapped(env, StockInfo)
    env = wrap_for_run(env, str(run))
    assert isinstance(env, StockShadowingObservation) == shadowing
    assert args["ego_hypotheses"] is True
    if shadowing:
        assert env.config == STOCK_CONFIG
        assert env.ego_behaviour == ego_speed_model(env)  # wrap()'s defaults
    model = load_policy(str(run), env)
    obs, info = env.reset(seed=5)
    action, _ = model.predict(obs, deterministic=True)
    _, _, _, _, info = env.step(action)
    assert {"time", "acceleration", "jerk", "goal_reached", "is_success"} <= set(info)
    # resume keeps the stock env and its (empty) config
    assert _train_module().main(["--resume", str(run), "--timesteps", "96"]) == 0
    capsys.readouterr()
    assert saved_timesteps(run / "model.zip") >= 96
    assert read_args(run)["env_config"] == {}


def test_stock_run_without_ego_hypotheses_and_runs_from_before_the_option(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from envs.stock import StockShadowingObservation
    from policies.sb3.run import wrap_for_run

    run = _train_stock(tmp_path, capsys, "--shadowing", "--no-ego-hypotheses")
    assert read_args(run)["ego_hypotheses"] is False

    def rebuilt() -> StockShadowingObservation:
        env = wrap_for_run(make_run_env(STOCK, [], randomize=False, shadowing=False), str(run))
        assert isinstance(env, StockShadowingObservation)
        return env

    env = rebuilt()
    assert env.ego_behaviour is None and env.ego_lane_changes is False
    # a run saved before the option (no key): rebuilt, and resumed, without them
    saved = read_args(run)
    del saved["ego_hypotheses"]
    (run / "args.yml").write_text(yaml.safe_dump(saved))
    env = rebuilt()
    assert env.ego_behaviour is None and env.ego_lane_changes is False
    assert _train_module().main(["--resume", str(run), "--timesteps", "96"]) == 0
    capsys.readouterr()
    assert read_args(run)["ego_hypotheses"] is False


def test_stock_info_and_env_options() -> None:
    import highway_env  # noqa: F401

    from envs.stock import StockShadowingObservation, applied_acceleration
    from policies.sb3.config import (
        STOCK_ENV_IDS,
        is_stock_env,
        resolve_env_id,
        stock_shadowing_config,
    )
    from policies.sb3.env import StockInfo, observation_config_of

    assert resolve_env_id(STOCK) == STOCK and is_stock_env(STOCK)
    assert all(is_stock_env(env_id) for env_id in STOCK_ENV_IDS)
    assert observation_config_of(STOCK) == {}
    assert observation_config_of("intersection") == {"observation_flatten": True}
    assert resolve_scenarios(STOCK, []) == []
    with pytest.raises(ValueError, match="has no scenarios"):
        resolve_scenarios(STOCK, ["crossing"])
    for bad in ({"scenarios": ["crossing"]}, {"randomize": True}, {"blank": "out_of_reach"}):
        kwargs = {"scenarios": [], "randomize": False, "shadowing": True, **bad}
        with pytest.raises(ValueError, match="the stock env intersection-v0 takes no"):
            make_run_env(STOCK, **kwargs)
    env = make_run_env(STOCK, [], randomize=False, shadowing=True)
    assert isinstance(env, StockShadowingObservation)
    _, info = env.reset(seed=0)
    assert info["time"] == 0.0 and info["jerk"] == 0.0 and info["is_success"] is False
    previous = info["acceleration"]
    for action in (2, 0):
        _, _, _, _, info = env.step(action)
        ego = env.unwrapped.vehicle
        assert info["acceleration"] == applied_acceleration(ego)
        assert info["jerk"] == pytest.approx(info["acceleration"] - previous)  # 1 Hz policy
        assert info["speed"] == ego.speed and info["goal_reached"] is False
        previous = info["acceleration"]
    with pytest.raises(ValueError, match="STOCK_BEHAVIOUR"):
        stock_shadowing_config({"behaviour": {"brake": 1.0}})
    assert isinstance(StockInfo(env.unwrapped).unwrapped, type(env.unwrapped))


def test_stock_hyperparams_are_highway_envs_ppo_script() -> None:
    params = load_hyperparams("ppo", STOCK)
    assert params["gamma"] == 0.8 and params["learning_rate"] == 5e-4
    assert params["n_steps"] == 768 and params["batch_size"] == 64 and params["n_epochs"] == 10
    assert params["policy_kwargs"] == {"net_arch": {"pi": [256, 256], "vf": [256, 256]}}


@pytest.mark.parametrize("env_id", ["intersection-v1", "intersection-v2", "highway-fast-v0"])
def test_every_stock_id_builds_with_the_filter(env_id: str) -> None:
    """The stock ids beyond tests/test_stock.py's: built, wrapped, stepped, rs-gym info keys."""
    from envs.stock import StockShadowingObservation

    env = make_run_env(env_id, [], randomize=False, shadowing=True)
    assert isinstance(env, StockShadowingObservation)
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space and info["agent_ids"][0] == "ego"
    _, _, _, _, info = env.step(env.action_space.sample())
    assert {"time", "acceleration", "jerk", "goal_reached", "is_success", "filtered"} <= set(info)


def test_resume_picks_the_model_with_most_steps_not_the_newest_file(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    # a copied or checked-out run folder has arbitrary mtimes (issue 32, D4)
    run_dir = train_main(
        tmp_path, capsys, "--timesteps", "128", "--checkpoint-freq", "64", "--hp", *TINY
    )
    final = run_dir / "model.zip"
    checkpoint = max((run_dir / "checkpoints").glob("model_*_steps.zip"), key=saved_timesteps)
    os.utime(final, (1, 1))  # the final model looks oldest
    assert saved_timesteps(checkpoint) <= saved_timesteps(final)
    assert latest_model(run_dir)[0] == final


def test_resume_keeps_counting_when_the_logs_did_not_travel(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    # a run folder checked out from git has no TensorBoard logs (they are not committed):
    # the resumed model must go on from its saved steps, not start again from 0
    run_dir = train_main(tmp_path, capsys, "--timesteps", "64", "--hp", *TINY)
    shutil.rmtree(run_dir / "logs")
    assert resume(run_dir, timesteps=128, progress_bar=False) == run_dir
    assert saved_timesteps(run_dir / "model.zip") == 128
