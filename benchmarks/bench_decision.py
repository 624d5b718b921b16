"""Per-decision wall time of ``RiskMapsPolicy.predict`` over crowded intersection episodes.

For every crowded scenario (:mod:`envs.crowded`: 10, 20 and 40 other agents) and every Risk
Maps system (baseline and risk shadowing, default and paper presets), run ``--episodes``
randomized episodes (seeds from ``--seed``, the others yielding to the ego, as in the crowded
suites) and time each ``policy.predict(obs)`` call (``time.perf_counter``; the env step is not
timed). Reported per scenario and policy: the number of decisions, the median, p95 and max [ms],
the mean number of agents the planner saw (others plus pull-away hypotheses), and whether
the episode ended early by an exception (its message; e.g. the pull-away hypotheses of many
queued agents exceeding ``risk_shadowing_multipath``'s ``max_combinations``). An episode
stops after ``--max-decisions`` decisions, so that a slow system cannot hold the run up.

Pinned to one core where the OS allows it (``os.sched_setaffinity``); run it on an otherwise
idle machine. Target of the issue: p95 <= 50 ms at 20 others (:data:`TARGET_MS`).

Run: ``python benchmarks/bench_decision.py [--episodes 2] [--sizes 10 20 40]``.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

import gymnasium as gym
import numpy as np

import rs_gym  # noqa: F401  (registers the environments)
from envs.crowded import CROWDED_SIZES
from policies.evaluation.rollout import POLICIES

SYSTEMS = ("risk-maps", "risk-maps-shadowing", "risk-maps-paper", "risk-maps-shadowing-paper")
TARGET_MS = {20: 50.0}  # p95 of one decision [ms] at this many other agents


def pin_to_one_core() -> str:
    """Run on one core, as the target is stated for one core; return a note on the core."""
    if hasattr(os, "sched_setaffinity"):
        core = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
        return f"pinned to core {core}"
    return "not pinned (no os.sched_setaffinity)"


def time_episode(
    scenario: str, policy_name: str, seed: int, max_decisions: int
) -> tuple[list[float], list[int], str | None]:
    """Run one episode and time every decision.

    Args:
        scenario: Crowded scenario name.
        policy_name: A key of :data:`policies.evaluation.rollout.POLICIES`.
        seed: Reset seed (randomized starts and speeds).
        max_decisions: Stop after this many decisions.

    Returns:
        ``(times_ms, planned, error)``: the time of each decision [ms], the number of agents the
        planner saw at each, and the exception that ended the episode (None if none did).
    """
    config = {"scenario": scenario, "randomize": True, "others_yield_to_ego": True}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        env = gym.make("rs_gym/intersection-v0", config=config)
    policy = POLICIES[policy_name](env)
    obs, _ = env.reset(seed=seed)
    times: list[float] = []
    planned: list[int] = []
    error = None
    for _ in range(max_decisions):
        start = time.perf_counter()
        try:
            action, _ = policy.predict(obs)
        except Exception as exc:  # a crash is a finding: report it, keep benchmarking
            error = f"{type(exc).__name__}: {exc}"
            break
        times.append(1e3 * (time.perf_counter() - start))
        decision = policy.last_decision
        n_seen = len(env.unwrapped.agent_ids) - 1 - len(decision.filtered)
        planned.append(n_seen)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    env.close()
    return times, planned, error


def main() -> None:
    """Run the benchmark and print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=list(CROWDED_SIZES))
    parser.add_argument("--policies", nargs="+", default=list(SYSTEMS), choices=SYSTEMS)
    parser.add_argument("--episodes", type=int, default=1, help="episodes per cell")
    parser.add_argument("--seed", type=int, default=1000, help="seed of the first episode")
    parser.add_argument("--max-decisions", type=int, default=200, help="per episode")
    args = parser.parse_args()
    print(pin_to_one_core())
    print("| others | policy | decisions | median ms | p95 ms | max ms | planned | target |")
    print("|---|---|---|---|---|---|---|---|")
    for size in args.sizes:
        for name in args.policies:
            times: list[float] = []
            planned: list[int] = []
            errors = []
            for k in range(args.episodes):
                t, p, error = time_episode(
                    f"crowded_{size}", name, args.seed + k, args.max_decisions
                )
                times += t
                planned += p
                if error is not None:
                    errors.append(f"seed {args.seed + k}: {error}")
            p95 = float(np.percentile(times, 95)) if times else float("nan")
            target = TARGET_MS.get(size)
            verdict = "" if target is None else ("ok" if p95 <= target else f"> {target:.0f}")
            cells = [
                str(size),
                name,
                str(len(times)),
                f"{np.median(times):.1f}" if times else "-",
                f"{p95:.1f}",
                f"{max(times):.1f}" if times else "-",
                f"{np.mean(planned):.1f}" if planned else "-",
                verdict,
            ]
            print("| " + " | ".join(cells) + " |", flush=True)
            for error in errors:
                print(f"  exception, {error}", flush=True)


if __name__ == "__main__":
    main()
