"""Overhead of ``RiskShadowingObservation`` per environment step.

Runs each env without the wrapper, with its sound default (``ego_behaviour="auto"``: the ego's
action bounds, the hypotheses filter) and with the paper's constant-speed ego side by side
(same seeds, zero actions, resets included, interleaved in rounds so that a busy machine slows
all alike) and prints the median step time of each and the wrapped steps as multiples of the
plain one. Pinned to one core where the OS allows it. The dense case steps the RL task's env
``rs_gym/intersection-dense-v1`` where it is registered (its policy step holds several
simulation frames), else the dense v0 env.

Run: ``python benchmarks/bench_wrapper.py [--steps 2000]``. Target (issue 28): a wrapped step
(sound default) at most 2x a plain one.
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

DENSE = (
    "rs_gym/intersection-dense-v1"
    if "rs_gym/intersection-dense-v1" in gym.registry
    else "rs_gym/intersection-dense-v0"
)
CASES = (
    ("rs_gym/intersection-v0", {"scenario": "truck_obstruction"}),
    ("rs_gym/intersection-v0", {"scenario": "turning"}),
    ("rs_gym/following-v0", {"scenario": "strong_brake"}),
    (DENSE, {"ego_route": "left"}),
)


def step_times(env: gym.Env, steps: int, *, reset: bool = True) -> list[float]:
    """Return the wall time of every step (a reset after each episode end is included).

    ``reset=False`` goes on from where the env is (the next round of the same run).
    """
    space = env.action_space
    # a constant action: keep the speed, or on v1's target speeds drive on at 9 m/s
    action = space.n // 2 + 1 if isinstance(space, gym.spaces.Discrete) else np.zeros(1, np.float32)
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
        f"{'env':<28} {'case':<18} {'plain ms':>9} {'sound ms':>9} {'ratio':>6}"
        f" {'const. ms':>9} {'ratio':>6}"
    )
    rounds = 10
    for env_id, config in CASES:
        plain = gym.make(env_id, config=dict(config))
        sound = RiskShadowingObservation(gym.make(env_id, config=dict(config)))
        paper = RiskShadowingObservation(
            gym.make(env_id, config=dict(config)), ego_behaviour="constant_speed"
        )
        envs = (plain, sound, paper)
        for env in envs:  # warm-up
            step_times(env, 50)
            env.reset(seed=0)
        times: list[list[float]] = [[], [], []]
        for _ in range(rounds):
            for env, found in zip(envs, times, strict=True):
                found += step_times(env, args.steps // rounds, reset=False)
        t_plain, t_sound, t_paper = (statistics.median(t) for t in times)
        case = next(iter(config.values()))
        print(
            f"{env_id:<28} {case:<18} {1e3 * t_plain:>9.3f} {1e3 * t_sound:>9.3f}"
            f" {t_sound / t_plain:>5.1f}x {1e3 * t_paper:>9.3f} {t_paper / t_plain:>5.1f}x"
        )


if __name__ == "__main__":
    main()
