"""Overhead of ``RiskShadowingObservation`` per environment step.

Runs each env with and without the wrapper side by side (same seeds, zero actions, resets
included, the two interleaved in rounds so that a busy machine slows both alike) and prints
the median step time of both, the wrapped step as a multiple of the plain one and the
wrapper's overhead; the last two columns are the same wrapper with the compiled kernels
turned off (``rs_gym._kernels.ENABLED = False``: the numpy paths), interleaved too. Pinned to
one core where the OS allows it.

Run: ``python benchmarks/bench_wrapper.py [--steps 2000]``. Target (issue 14): a wrapped step
at most 3x a plain one.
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
from rs_gym import _kernels
from rs_gym.wrappers import RiskShadowingObservation

warnings.filterwarnings("ignore", message=".*out of date.*")

CASES = (
    ("rs_gym/intersection-v0", "truck_obstruction"),
    ("rs_gym/intersection-v0", "turning"),
    ("rs_gym/following-v0", "strong_brake"),
)


def step_times(env: gym.Env, steps: int, *, reset: bool = True) -> list[float]:
    """Return the wall time of every step (a reset after each episode end is included).

    ``reset=False`` goes on from where the env is (the next round of the same run).
    """
    action = np.zeros(1, dtype=np.float32)
    if reset:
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
    print(
        f"{'env':<24} {'scenario':<18} {'plain ms':>9} {'wrapped ms':>11} {'ratio':>6}"
        f" {'overhead':>9} {'numpy ms':>11} {'ratio':>6}"
    )
    rounds = 10
    for env_id, scenario in CASES:
        plain = gym.make(env_id, config={"scenario": scenario})
        wrapped = RiskShadowingObservation(gym.make(env_id, config={"scenario": scenario}))
        numpy = RiskShadowingObservation(gym.make(env_id, config={"scenario": scenario}))
        compiled = _kernels.ENABLED
        step_times(plain, 50), step_times(wrapped, 50), step_times(numpy, 50)  # warm-up
        plain.reset(seed=0), wrapped.reset(seed=0), numpy.reset(seed=0)
        times_plain, times_wrapped, times_numpy = [], [], []
        for _ in range(rounds):
            times_plain += step_times(plain, args.steps // rounds, reset=False)
            times_wrapped += step_times(wrapped, args.steps // rounds, reset=False)
            _kernels.ENABLED = False  # the same wrapper on the numpy paths
            times_numpy += step_times(numpy, args.steps // rounds, reset=False)
            _kernels.ENABLED = compiled
        t_plain = statistics.median(times_plain)
        t_wrapped = statistics.median(times_wrapped)
        t_numpy = statistics.median(times_numpy)
        overhead = (t_wrapped - t_plain) / t_plain
        print(
            f"{env_id:<24} {scenario:<18} {1e3 * t_plain:>9.3f} {1e3 * t_wrapped:>11.3f}"
            f" {t_wrapped / t_plain:>5.1f}x {100 * overhead:>8.0f}%"
            f" {1e3 * t_numpy:>11.3f} {t_numpy / t_plain:>5.1f}x"
        )


if __name__ == "__main__":
    main()
