"""Re-evaluate trained RL runs on held-out dense episodes and rebuild the comparison table.

Every run of the manifest (``experiments/dense_v1/manifest.yml``: run folders, each with its
arm, seed, commit, command and steps) is evaluated on the same episodes: the run's env (its
``args.yml``: flow, route, observation) started from a *held-out* pool of warmed-up traffic
states (``warmup_pool_seed``, default 1; training uses pool 0) with reset seeds
``--seed ... --seed + episodes - 1``, its wrapper rebuilt as it trained (``wrap_for_run``),
the final ``model.zip`` deterministic. Per episode: success (goal without collision),
collision, time-out, freeze (a time-out with the ego standing more than 5 s), time to goal,
RMS jerk (over the decisions), and for filtered arms the *false blanks*: rows the policy did
not see (``last_blanked``) whose agent's true footprint comes within 1 m of the ego's in the
next 8 s. Per arm: the mean over its seeds with a 95 % bootstrap interval over seeds
(``scipy.stats.bootstrap``, percentile); per pair of arms, the difference of the means with
its 95 % bootstrap interval (seeds resampled within each arm). ``--reference`` adds the Risk
Maps agents (default system, baseline and shadowing) on the same episodes (the env with the
continuous action at 10 Hz: the same traffic states).

Run: ``python scripts/rl_evaluate.py [--episodes 200] [--out docs/rl/dense_v1]``; writes
``episodes.csv``, ``summary.json`` and ``summary.md`` into ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import time
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml
from scipy.stats import bootstrap
from wrapper_audit import true_gaps  # scripts/ (the script's folder is on sys.path)

import rs_gym
from policies.sb3 import load_policy, observation_config, read_args, wrap_for_run
from policies.sb3.env import make_run_env
from rs_gym.wrappers import RiskShadowingObservation

METRICS = ("success", "collision", "timeout", "freeze", "time_to_goal", "rms_jerk", "false_blanks")
FREEZE = 5.0  # [s] a time-out with the ego standing longer than this is a freeze
STANDING = 0.1  # [m/s]
HORIZON = 8.0  # [s] the filter's horizon (false blanks)
D_THR = 1.0  # [m]


def _layer(env: gym.Env) -> RiskShadowingObservation | None:
    while isinstance(env, gym.Wrapper):
        if isinstance(env, RiskShadowingObservation):
            return env
        env = env.env
    return None


def run_episode(env: gym.Env, policy: Any, seed: int) -> dict[str, float]:
    """Run one episode and return its metrics."""
    layer = _layer(env)
    obs, info = env.reset(seed=seed)
    dt = 1.0 / env.unwrapped.config["policy_frequency"]
    blanked, gaps, jerks = [], [], []
    standing = 0.0
    done = False
    terminated = False
    while not done:
        if layer is not None:
            blanked.append(set(layer.last_blanked))
            gaps.append(true_gaps(env))
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        jerks.append(float(info["jerk"]))
        standing = standing + dt if info["speed"] < STANDING else 0.0
    if layer is not None:
        gaps.append(true_gaps(env))
    ahead = round(HORIZON / dt)
    false = sum(
        1
        for t, ids in enumerate(blanked)
        for key in ids
        if any(g.get(key, np.inf) < D_THR for g in gaps[t : t + ahead + 1])
    )
    crashed = bool(info["crashed"])
    goal = bool(info["goal_reached"]) and not crashed
    timeout = not terminated
    return {
        "success": float(goal),
        "collision": float(crashed),
        "timeout": float(timeout),
        "freeze": float(timeout and standing > FREEZE),
        "time_to_goal": float(info["time"]) if goal else np.nan,
        "rms_jerk": float(np.sqrt(np.mean(np.square(jerks)))) if jerks else np.nan,
        "false_blanks": float(false) if layer is not None else np.nan,
    }


def make_env(run: Path, route: str, pool_seed: int) -> gym.Env:
    """The run's evaluation env on the held-out pool, wrapped as it trained."""
    args = read_args(run)
    config = {**observation_config(str(run)), "warmup_pool_seed": pool_seed}
    env = make_run_env(
        str(args["env"]),
        [route],
        randomize=bool(args["randomize"]),
        shadowing=False,
        env_config=config,
    )
    return wrap_for_run(env, str(run))


class _RiskMaps:
    """The hand-written agent on the same traffic (continuous action, 10 Hz)."""

    def __init__(self, env: gym.Env, shadowing: bool) -> None:
        from policies.risk_maps import RiskMapsPolicy

        self.policy = RiskMapsPolicy(env, shadowing=shadowing)

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[Any, None]:
        return self.policy.predict(obs, deterministic=deterministic)


class _Constant:
    """Drive on at one target speed whatever happens: what a policy gets for free."""

    def __init__(self, action: int) -> None:
        self.action = action

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[Any, None]:
        return self.action, None


def reference_env(run: Path, route: str, pool_seed: int) -> gym.Env:
    args = read_args(run)
    config = {
        **dict(args.get("env_options", {})),
        "ego_route": route,
        "randomize": bool(args["randomize"]),
        "warmup_pool_seed": pool_seed,
        "action_type": "continuous",
        "policy_frequency": 10,
    }
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        return gym.make(str(args["env"]), config=config)


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per arm: mean over seeds and 95 % bootstrap intervals; pairwise differences."""
    per_seed: dict[str, dict[str, list[float]]] = {}
    for (arm, _seed), group in itertools.groupby(
        sorted(rows, key=lambda r: (r["arm"], r["seed"])), key=lambda r: (r["arm"], r["seed"])
    ):
        group = list(group)
        for metric in METRICS:
            values = np.array([g[metric] for g in group], dtype=float)
            value = float(np.nanmean(values)) if np.isfinite(values).any() else np.nan
            if metric == "false_blanks":
                value = (
                    float(np.nansum(values)) / len(group) if np.isfinite(values).any() else np.nan
                )
            per_seed.setdefault(arm, {}).setdefault(metric, []).append(value)
    rng = np.random.default_rng(0)

    def interval(*samples: np.ndarray) -> tuple[float, float]:
        if any(len(s) < 2 for s in samples) or any(np.isnan(s).any() for s in samples):
            return (np.nan, np.nan)
        if all(np.ptp(s) == 0 for s in samples):
            value = float(np.mean(samples[0]) - (np.mean(samples[1]) if len(samples) > 1 else 0))
            return (value, value)
        stat = (
            (lambda x: np.mean(x)) if len(samples) == 1 else (lambda x, y: np.mean(x) - np.mean(y))
        )
        found = bootstrap(samples, stat, method="percentile", n_resamples=10_000, rng=rng)
        return (float(found.confidence_interval.low), float(found.confidence_interval.high))

    arms = {}
    for arm, metrics in per_seed.items():
        arms[arm] = {
            m: {"mean": float(np.mean(v)), "ci95": interval(np.array(v)), "seeds": v}
            for m, v in metrics.items()
        }
    differences = {}
    for a, b in itertools.combinations(sorted(per_seed), 2):
        differences[f"{a} - {b}"] = {
            m: {
                "mean": float(np.mean(per_seed[a][m]) - np.mean(per_seed[b][m])),
                "ci95": interval(np.array(per_seed[a][m]), np.array(per_seed[b][m])),
            }
            for m in METRICS
        }
    return {"arms": arms, "differences": differences}


def table(summary: dict[str, Any]) -> str:
    def cell(entry: dict[str, Any], digits: int = 2) -> str:
        mean, (lo, hi) = entry["mean"], entry["ci95"]
        if np.isnan(mean):
            return "-"
        ci = "" if np.isnan(lo) else f" [{lo:.{digits}f}, {hi:.{digits}f}]"
        return f"{mean:.{digits}f}{ci}"

    head = "| arm | seeds | " + " | ".join(METRICS) + " |"
    lines = [head, "|---|---:|" + "---|" * len(METRICS)]
    for arm, metrics in sorted(summary["arms"].items()):
        seeds = len(metrics["success"]["seeds"])
        lines.append(f"| {arm} | {seeds} | " + " | ".join(cell(metrics[m]) for m in METRICS) + " |")
    if summary["differences"]:
        lines += [
            "",
            "| difference | " + " | ".join(METRICS) + " |",
            "|---|" + "---|" * len(METRICS),
        ]
        for name, metrics in summary["differences"].items():
            lines.append(f"| {name} | " + " | ".join(cell(metrics[m]) for m in METRICS) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--manifest", type=Path, default=Path("experiments/dense_v1/manifest.yml"))
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=100_000, help="first reset seed")
    parser.add_argument("--pool-seed", type=int, default=1, help="held-out traffic pool")
    parser.add_argument("--arms", nargs="*", default=None, help="only these arms")
    parser.add_argument("--reference", action="store_true", help="add the Risk Maps agents")
    parser.add_argument("--out", type=Path, default=Path("docs/rl/dense_v1"))
    args = parser.parse_args()
    manifest = yaml.safe_load(args.manifest.read_text())
    runs = [r for r in manifest["runs"] if args.arms is None or r["arm"] in args.arms]
    rows: list[dict[str, Any]] = []
    start = time.perf_counter()
    for entry in runs:
        run = args.manifest.parent / entry["folder"]
        route = read_args(run)["scenarios"][0]
        env = make_env(run, route, args.pool_seed)
        policy = load_policy(str(run), env)
        for k in range(args.episodes):
            rows.append(
                {
                    "arm": entry["arm"],
                    "seed": entry["seed"],
                    "episode": args.seed + k,
                    **run_episode(env, policy, args.seed + k),
                }
            )
        print(
            f"{entry['arm']} seed {entry['seed']}: {time.perf_counter() - start:.0f} s", flush=True
        )
    if args.reference and runs:
        run = args.manifest.parent / runs[0]["folder"]
        route = read_args(run)["scenarios"][0]
        env = make_env(run, route, args.pool_seed)  # plain: drive on at 9 m/s (target 3)
        env = env.env if isinstance(env, RiskShadowingObservation) else env
        for k in range(args.episodes):
            rows.append(
                {
                    "arm": "drive-on-9",
                    "seed": 0,
                    "episode": args.seed + k,
                    **run_episode(env, _Constant(3), args.seed + k),
                }
            )
        for name, shadowing in (("risk-maps", False), ("risk-maps-shadowing", True)):
            env = reference_env(run, route, args.pool_seed)
            policy = _RiskMaps(env, shadowing)
            for k in range(args.episodes):
                rows.append(
                    {
                        "arm": name,
                        "seed": 0,
                        "episode": args.seed + k,
                        **run_episode(env, policy, args.seed + k),
                    }
                )
    summary = summarise(rows)
    summary["args"] = {k: str(v) for k, v in vars(args).items()}
    summary["rs_gym"] = rs_gym.__version__ if hasattr(rs_gym, "__version__") else None
    args.out.mkdir(parents=True, exist_ok=True)
    with (args.out / "episodes.csv.tmp").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["arm", "seed", "episode", *METRICS])
        writer.writeheader()
        writer.writerows(rows)
    (args.out / "episodes.csv.tmp").replace(args.out / "episodes.csv")
    (args.out / "summary.json.tmp").write_text(json.dumps(summary, indent=1))
    (args.out / "summary.json.tmp").replace(args.out / "summary.json")
    text = table(summary)
    (args.out / "summary.md.tmp").write_text(text + "\n")
    (args.out / "summary.md.tmp").replace(args.out / "summary.md")
    print(text)


if __name__ == "__main__":
    main()
