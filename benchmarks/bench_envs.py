"""Speed of the rs-gym environments against highway-env's stock ``intersection-v0``.

Plain script: ``python benchmarks/bench_envs.py [--seconds 10] [--frequency 20]``. Every env
runs random actions at the SAME simulation frequency for a fixed wall-clock budget, resetting
when an episode ends (resets included in the time), and the script prints simulated seconds
per wall second, frames per second, the mean reset time and the ratio to the stock env.
The stock env keeps its own policy frequency (1 Hz: fewer, cheaper decisions per simulated
second); ours run at their default 10 Hz policy.
"""

from __future__ import annotations

import argparse
import time
import warnings

import gymnasium as gym
import highway_env  # noqa: F401  (registers the stock ids)

import rs_gym  # noqa: F401  (registers rs_gym/*)

warnings.filterwarnings("ignore", message=".*out of date.*", category=DeprecationWarning)


def measure(env_id: str, config: dict, seconds: float, seed: int = 0) -> dict[str, float]:
    env = gym.make(env_id, config=config)
    env.unwrapped.enable_auto_render = False
    policy_hz = env.unwrapped.config["policy_frequency"]
    sim_hz = env.unwrapped.config["simulation_frequency"]
    env.action_space.seed(seed)
    steps = resets = 0
    reset_time = 0.0
    start = time.perf_counter()
    t0 = time.perf_counter()
    env.reset(seed=seed)
    reset_time += time.perf_counter() - t0
    while time.perf_counter() - start < seconds:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        steps += 1
        if terminated or truncated:
            resets += 1
            t0 = time.perf_counter()
            env.reset()
            reset_time += time.perf_counter() - t0
    wall = time.perf_counter() - start
    env.close()
    simulated = steps / policy_hz
    return {
        "sim_s_per_s": simulated / wall,
        "frames_per_s": simulated * sim_hz / wall,
        "steps_per_s": steps / wall,
        "reset_ms": 1000.0 * reset_time / (resets + 1),
        "policy_hz": policy_hz,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="wall time per env [s]")
    parser.add_argument("--frequency", type=int, default=20, help="simulation frequency [Hz]")
    args = parser.parse_args()
    sim = {"simulation_frequency": args.frequency}
    cases = [
        ("intersection-v0 (stock)", "intersection-v0", dict(sim)),
        ("rs_gym/intersection-v0", "rs_gym/intersection-v0", dict(sim)),
        ("rs_gym/following-v0", "rs_gym/following-v0", dict(sim)),
    ]
    results = {name: measure(env_id, config, args.seconds) for name, env_id, config in cases}
    stock = results["intersection-v0 (stock)"]["sim_s_per_s"]
    print(f"simulation frequency {args.frequency} Hz, random actions, {args.seconds:g} s each")
    header = f"{'env':26s} {'policy Hz':>9s} {'sim s/s':>9s} {'frames/s':>9s} {'steps/s':>8s}"
    print(header + f" {'reset ms':>9s} {'x stock':>8s}")
    for name, r in results.items():
        print(
            f"{name:26s} {r['policy_hz']:9d} {r['sim_s_per_s']:9.1f} {r['frames_per_s']:9.0f}"
            f" {r['steps_per_s']:8.0f} {r['reset_ms']:9.1f} {r['sim_s_per_s'] / stock:8.1f}"
        )


if __name__ == "__main__":
    main()
