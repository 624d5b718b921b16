"""Overhead of ``RiskShadowingObservation`` per environment step.

Runs each env with and without the wrapper side by side (same seeds, zero actions, resets
included) and prints the median step time of both and the wrapper's overhead relative to a
plain env step. Pinned to one core where the OS allows it.

Run: ``python benchmarks/bench_wrapper.py [--steps 2000]``. Target (issue 5): under 20 % of
an env step.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import warnings

import gymnasium as gym
import numpy as np

import rs_gym  # noqa: F401  (registers the environments)
from rs_gym.wrappers import RiskShadowingObservation

warnings.filterwarnings("ignore", message=".*out of date.*")

CASES = (
    ("rs_gym/intersection-v0", "truck_obstruction"),
    ("rs_gym/intersection-v0", "turning"),
    ("rs_gym/following-v0", "strong_brake"),
)


def step_times(env: gym.Env, steps: int) -> list[float]:
    """Return the wall time of every step (a reset after each episode end is included)."""
    action = np.zeros(1, dtype=np.float32)
    env.reset(seed=0)
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
        times.append(time.perf_counter() - start)
    return times


def main() -> None:
    """Print the comparison table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="steps per env")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    print(f"median step time over {args.steps} steps, one core")
    print(f"{'env':<24} {'scenario':<18} {'plain ms':>9} {'wrapped ms':>11} {'overhead':>9}")
    for env_id, scenario in CASES:
        plain = gym.make(env_id, config={"scenario": scenario})
        wrapped = RiskShadowingObservation(gym.make(env_id, config={"scenario": scenario}))
        step_times(plain, 50), step_times(wrapped, 50)  # warm-up
        t_plain = statistics.median(step_times(plain, args.steps))
        t_wrapped = statistics.median(step_times(wrapped, args.steps))
        overhead = (t_wrapped - t_plain) / t_plain
        print(
            f"{env_id:<24} {scenario:<18} {1e3 * t_plain:>9.3f} {1e3 * t_wrapped:>11.3f}"
            f" {100 * overhead:>8.0f}%"
        )


if __name__ == "__main__":
    main()
