"""PPO throughput with and without ``RiskShadowingObservation``, side by side in one run.

Trains stable-baselines3's PPO (the shipped ``ppo.yml`` hyperparameters) on one env in a
``DummyVecEnv``, with one torch thread, pinned to one core, for ``--steps`` timesteps per run;
plain and wrapped runs alternate for ``--rounds`` rounds, so a busy machine slows both alike.
Prints every run's timesteps per second (wall clock of ``learn``, rollouts and updates) and
the wrapped throughput as a share of the plain one, median over the rounds; a third run per
round wraps with the compiled kernels off (``rs_gym._kernels.ENABLED = False``: the numpy
paths of the filter, as before the kernels).

Run: ``python benchmarks/bench_ppo.py [--steps 16384] [--rounds 2] [--env intersection]``.
Target (issue 14): the wrapped throughput at least 80 % of the plain one.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import warnings

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from policies.sb3.config import algorithm_kwargs, load_hyperparams, resolve_env_id
from policies.sb3.env import make_run_env
from rs_gym import _kernels

warnings.filterwarnings("ignore", message=".*out of date.*")


def throughput(env_id: str, scenario: str, shadowing: bool, steps: int, seed: int) -> float:
    """Return the timesteps per second of one PPO run of ``steps`` timesteps."""
    vec_env = DummyVecEnv(
        [lambda: make_run_env(env_id, [scenario], randomize=True, shadowing=shadowing)]
    )
    params = load_hyperparams("ppo", env_id)
    kwargs = algorithm_kwargs("ppo", params, 1)
    model = PPO(env=vec_env, seed=seed, device="cpu", verbose=0, **kwargs)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    elapsed = time.perf_counter() - start
    vec_env.close()
    return model.num_timesteps / elapsed


def main() -> None:
    """Print the side-by-side throughput table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=16384, help="timesteps per run")
    parser.add_argument("--rounds", type=int, default=2, help="plain + wrapped runs each")
    parser.add_argument("--env", default="intersection", help="env name or gymnasium id")
    parser.add_argument("--scenario", default="truck_obstruction")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    torch.set_num_threads(1)
    env_id = resolve_env_id(args.env)
    compiled = _kernels.ENABLED
    variants = {"plain": (False, compiled), "wrapped": (True, compiled), "numpy": (True, False)}
    runs: dict[str, list[float]] = {name: [] for name in variants}
    print(f"PPO on {env_id} ({args.scenario}, randomized), {args.steps} steps per run, one core")
    for k in range(args.rounds):
        for name, (shadowing, enabled) in variants.items():
            _kernels.ENABLED = enabled
            fps = throughput(env_id, args.scenario, shadowing, args.steps, seed=k)
            _kernels.ENABLED = compiled
            runs[name].append(fps)
            print(f"round {k + 1}: {name:<8} {fps:8.0f} steps/s")
    plain, wrapped, numpy = (statistics.median(runs[name]) for name in variants)
    print(
        f"median: plain {plain:.0f}, wrapped {wrapped:.0f} ({wrapped / plain:.0%}),"
        f" wrapped on the numpy paths {numpy:.0f} ({numpy / plain:.0%}) steps/s"
    )


if __name__ == "__main__":
    main()
