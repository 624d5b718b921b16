r"""Evaluate train.py runs on a stock highway-env env on the same fixed-seed episodes.

``evaluate.py`` runs the rs-gym suites; a run on a stock env (``train.py --env
intersection-v0``) is evaluated here instead, with the same loading functions
(:func:`policies.sb3.observation_config`, :func:`policies.sb3.wrap_for_run`,
:func:`policies.sb3.load_policy`: the run's env config and wrapper). Every run plays the same
episodes, one per reset seed (``--first-seed`` .. ``--first-seed + --episodes - 1``), with
deterministic actions. Per episode: collision (``info["crashed"]`` at the end), arrival
(``info["goal_reached"]``, highway-env's ``has_arrived``), the episode reward, the episode
length (steps, one per second on ``intersection-v0``), and for a run with the filter the mean
share of the observed vehicle rows it blanked.

The table has one row per run and one per system (the runs of one kind pooled: rates with
95 % Wilson intervals over all their episodes, means with 95 % normal intervals, and the
spread of the per-seed values, min to max).

Example:
    python scripts/rl_stock_evaluate.py RUNS/stock-intersection-v0__ppo__* \\
        --episodes 100 --out docs/rl/stock_results
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from policies.evaluation.stats import summarize
from policies.sb3 import load_policy, make_run_env, observation_config, read_args, wrap_for_run
from policies.sb3.training import run_kind

FIRST_SEED = 5000  # reset seeds of the evaluation: apart from training (0..) and EVAL_SEED
METRICS = ("collision", "arrived", "reward", "length", "blanked_share")


class ConstantAction:
    """A reference policy that always takes one discrete action (SB3's ``predict``).

    Args:
        action: The action index (``intersection-v0``: 0 SLOWER, 1 IDLE, 2 FASTER).
    """

    def __init__(self, action: int) -> None:
        self.action = action

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """Return the constant action."""
        return np.array(self.action), None


def evaluate_run(run: Path, seeds: Sequence[int]) -> list[dict[str, Any]]:
    """Play one deterministic episode per seed with the run's final model.

    Args:
        run: A finished run folder of ``train.py`` on a stock env.
        seeds: Reset seeds, one episode each.

    Returns:
        One row per episode: ``seed``, ``collision``, ``arrived``, ``reward``, ``length`` and
        ``blanked_share`` (NaN for a run without the filter).
    """
    args = read_args(run)
    env = make_run_env(
        str(args["env"]),
        [],
        randomize=False,
        shadowing=False,
        env_config=observation_config(str(run)),
    )
    env = wrap_for_run(env, str(run))
    return play(env, load_policy(str(run), env), seeds)


def play(env: Any, model: Any, seeds: Sequence[int]) -> list[dict[str, Any]]:
    """Play one deterministic episode of ``model`` per seed on ``env`` (rows as evaluate_run)."""
    rows = []
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        total, steps, done = 0.0, 0, False
        shares = []
        while not done:
            if "filtered" in info:
                present = [key for key in info["agent_ids"][1:] if key is not None]
                shares.append(len(info["filtered"]) / len(present) if present else 0.0)
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            steps += 1
            done = terminated or truncated
        rows.append(
            {
                "seed": seed,
                "collision": bool(info["crashed"]),
                "arrived": bool(info["goal_reached"]),
                "reward": total,
                "length": steps,
                "blanked_share": float(np.mean(shares)) if shares else float("nan"),
            }
        )
    env.close()
    return rows


def _cell(summary: Any, rate: bool) -> str:
    if summary.n == 0:
        return "-"
    if rate:
        return f"{summary.mean:.3f} [{summary.ci_low:.3f}, {summary.ci_high:.3f}]"
    return f"{summary.mean:.2f} [{summary.ci_low:.2f}, {summary.ci_high:.2f}]"


def table(results: dict[str, dict[str, Any]]) -> str:
    """Return the markdown table: one row per run, then one per system (pooled)."""
    header = (
        "| run | episodes | collision rate | arrival rate | episode reward | episode length"
        " [steps] | rows blanked |\n|---|---:|---|---|---|---|---|"
    )
    lines = [header]
    kinds: dict[str, list[str]] = {}
    for name, result in results.items():
        kinds.setdefault(result["kind"], []).append(name)
        s = summarize(result["episodes"])
        lines.append(
            f"| {result['kind']} seed {result['seed']} | {s['collision'].n} |"
            f" {_cell(s['collision'], True)} | {_cell(s['arrived'], True)} |"
            f" {_cell(s['reward'], False)} | {_cell(s['length'], False)} |"
            f" {_cell(s['blanked_share'], True) if s['blanked_share'].n else '-'} |"
        )
    for kind, names in kinds.items():
        if len(names) < 2:
            continue
        pooled = [row for name in names for row in results[name]["episodes"]]
        s = summarize(pooled)
        per_seed = {
            key: [float(np.mean([r[key] for r in results[n]["episodes"]])) for n in names]
            for key in ("collision", "arrived", "reward", "length")
        }
        spread = {key: f" ({min(v):.2f} to {max(v):.2f})" for key, v in per_seed.items()}
        lines.append(
            f"| **{kind}, {len(names)} seeds pooled** | {s['collision'].n} |"
            f" {_cell(s['collision'], True)}{spread['collision']} |"
            f" {_cell(s['arrived'], True)}{spread['arrived']} |"
            f" {_cell(s['reward'], False)}{spread['reward']} |"
            f" {_cell(s['length'], False)}{spread['length']} |"
            f" {_cell(s['blanked_share'], True) if s['blanked_share'].n else '-'} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Evaluate the runs, write ``<out>.json`` / ``<out>.csv`` / ``<out>.md``, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders of train.py")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--first-seed", type=int, default=FIRST_SEED)
    parser.add_argument("--out", type=Path, default=Path("stock_results"))
    parser.add_argument(
        "--constant",
        type=int,
        nargs="*",
        default=[],
        metavar="ACTION",
        help="also evaluate policies that always take ACTION (intersection-v0: 0 SLOWER, 1 IDLE,"
        " 2 FASTER) on the plain env",
    )
    parser.add_argument("--env", default="intersection-v0", help="env of --constant")
    options = parser.parse_args(argv)
    if options.episodes < 1:
        parser.error("--episodes must be >= 1")
    seeds = list(range(options.first_seed, options.first_seed + options.episodes))
    results: dict[str, dict[str, Any]] = {}
    for run in options.runs:
        args = read_args(run)
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*out of date.*")
            episodes = evaluate_run(run, seeds)
        seconds = time.perf_counter() - start
        results[run.name] = {
            "kind": run_kind(args),
            "seed": int(args["seed"]),
            "seconds": seconds,
            "episodes": episodes,
        }
        print(f"{run.name}: {len(episodes)} episodes in {seconds:.0f} s", file=sys.stderr)
    for action in options.constant:
        start = time.perf_counter()
        env = make_run_env(options.env, [], randomize=False, shadowing=False, env_config={})
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*out of date.*")
            episodes = play(env, ConstantAction(action), seeds)
        results[f"constant-{action}"] = {
            "kind": f"constant action {action}",
            "seed": "-",
            "seconds": time.perf_counter() - start,
            "episodes": episodes,
        }
    out = options.out
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(results, indent=1))
    with open(out.with_suffix(".csv"), "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["run", "kind", "train_seed", "seed", *METRICS])
        for name, result in results.items():
            for row in result["episodes"]:
                writer.writerow(
                    [name, result["kind"], result["seed"], *(row[k] for k in ("seed", *METRICS))]
                )
    text = table(results)
    out.with_suffix(".md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
