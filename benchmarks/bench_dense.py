"""Speed of ``rs_gym/intersection-dense-v0`` side by side with highway-env's ``intersection-v0``.

Plain script: ``python benchmarks/bench_dense.py [--seconds 5] [--repeats 5]``. Both envs spawn
traffic; both run at the same frequencies (simulation 20 Hz, policy 10 Hz, so an env step is
two frames for both), random actions, on one CPU core (the process is pinned to one core and
the numeric libraries to one thread). The envs are measured in turns (interleaved repeats of
``--seconds`` each, so that a slow phase of a shared machine hits both), resetting when an
episode ends, and the script prints the median over the repeats of:

- env steps per second, resets included (the dense env's reset simulates its 40 s warm-up);
- the mean time of a step alone and of a reset [ms];
- the other vehicles present (mean over the steps);
- the ratio dense / stock of the steps per second.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import statistics
import time
import warnings

import gymnasium as gym
import highway_env  # noqa: F401  (registers the stock ids)

import rs_gym  # noqa: F401  (registers rs_gym/*)

warnings.filterwarnings("ignore", message=".*out of date.*", category=DeprecationWarning)

FREQUENCIES = {"simulation_frequency": 20, "policy_frequency": 10}
CASES = {
    "intersection-v0 (stock)": ("intersection-v0", dict(FREQUENCIES)),
    "rs_gym/intersection-dense-v0": ("rs_gym/intersection-dense-v0", dict(FREQUENCIES)),
}


def _others(env: gym.Env) -> int:
    road = env.unwrapped.road
    return len(road.vehicles) - 1


def measure(env: gym.Env, seconds: float, seed: int) -> dict[str, float]:
    """Run ``env`` for ``seconds`` of wall time from a reset; return its rates."""
    env.action_space.seed(seed)
    steps = resets = others = 0
    step_time = reset_time = 0.0
    start = time.perf_counter()
    t0 = time.perf_counter()
    env.reset(seed=seed)
    reset_time += time.perf_counter() - t0
    while time.perf_counter() - start < seconds:
        action = env.action_space.sample()
        t0 = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        step_time += time.perf_counter() - t0
        steps += 1
        others += _others(env)
        if terminated or truncated:
            resets += 1
            t0 = time.perf_counter()
            env.reset()
            reset_time += time.perf_counter() - t0
    wall = time.perf_counter() - start
    return {
        "steps_per_s": steps / wall,
        "step_ms": 1000.0 * step_time / max(steps, 1),
        "reset_ms": 1000.0 * reset_time / (resets + 1),
        "others": others / max(steps, 1),
    }


def main() -> None:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="wall time per run [s]")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved runs per env")
    parser.add_argument("--core", type=int, default=None, help="CPU core (default: the first)")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        core = args.core if args.core is not None else min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
    envs = {}
    for name, (env_id, config) in CASES.items():
        envs[name] = gym.make(env_id, config=config)
        envs[name].unwrapped.enable_auto_render = False
        envs[name].reset(seed=0)  # builds the dense env's tables once, outside the timing
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in CASES}
    for repeat in range(args.repeats):
        for name, env in envs.items():
            runs[name].append(measure(env, args.seconds, seed=repeat))
    median = {
        name: {key: statistics.median(r[key] for r in results) for key in results[0]}
        for name, results in runs.items()
    }
    stock = median["intersection-v0 (stock)"]["steps_per_s"]
    print(
        f"one core, simulation {FREQUENCIES['simulation_frequency']} Hz, policy"
        f" {FREQUENCIES['policy_frequency']} Hz, random actions; median of {args.repeats}"
        f" interleaved runs of {args.seconds:g} s"
    )
    print(
        f"{'env':30s} {'steps/s':>8s} {'step ms':>8s} {'reset ms':>9s} {'others':>7s}"
        f" {'x stock':>8s}"
    )
    for name, r in median.items():
        print(
            f"{name:30s} {r['steps_per_s']:8.0f} {r['step_ms']:8.2f} {r['reset_ms']:9.1f}"
            f" {r['others']:7.1f} {r['steps_per_s'] / stock:8.2f}"
        )
    for env in envs.values():
        env.close()


if __name__ == "__main__":
    main()
