"""Median time of one ``RiskMapsPlanner.plan`` call, and what the risk shadowing filter saves.

1. ``plan(ego, others)`` for 3 and 20 other agents, default ``PlannerConfig`` (51 candidates
   x 81 times), on two kinds of random scenes (``rs_gym.examples.random_scene``): a sparse
   3 x 3-block urban grid (80 m blocks; most agents far from the ego) and a dense single
   crossing area (one 60 m block; every agent near the ego, so the exact footprint gaps are
   computed almost everywhere: the worst case).
2. The paper's claim that the filter makes planning cheaper: dense scenes of 50 agents on the
   sparse grid, of which few are relevant, timing ``risk_shadowing + plan(relevant)``
   against ``plan(all)`` (the baseline), and why the filtered agents were filtered (mean per
   scene): *shadowed* (a third agent's collision point hides them) or *out of reach* (filtered
   even alone with the ego), from ``ShadowingResult.reason``.

3. The same on scenes of the dense intersection (``rs_gym/intersection-dense-v0``, heavy
   flows, 17-23 other vehicles, from ``--dense-seeds`` episodes of a constant-speed ego).

Each figure is the median of ``--repeats`` scenes x ``--inner`` calls per scene
(``time.perf_counter`` around each call). Pinned to one core where the OS allows it.

Run: ``python benchmarks/bench_planner.py [--repeats 40]`` (or ``taskset -c 0 python ...``).
Targets (one core of the 2-core dev machine): 3 agents at most 5 ms, 20 agents at most 25 ms;
the filtered system at 50 agents at least 3x faster than ``plan(all)`` (issue 14).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

import numpy as np

from rs_gym.agent import Agent
from rs_gym.examples import grid_paths, random_scene
from rs_gym.path import Path
from rs_gym.planner import RiskMapsPlanner
from rs_gym.shadowing import risk_shadowing

TARGETS_MS = {3: 5.0, 20: 25.0}


def pin_to_one_core() -> None:
    """Run on one core, as the targets are stated for one core."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})


def scenes(n_others: int, paths: list[Path], repeats: int, seed: int) -> list:
    """Return ``repeats`` random scenes ``(ego, others)`` with ``n_others`` other agents."""
    rng = np.random.default_rng(seed)
    return [random_scene(n_others + 1, rng, paths=paths) for _ in range(repeats)]


def timed_ms(call: Callable[[], object], inner: int) -> list[float]:
    """Return ``inner`` timings of ``call()`` [ms]."""
    times = []
    for _ in range(inner):
        start = time.perf_counter()
        call()
        times.append(1e3 * (time.perf_counter() - start))
    return times


def plan_table(planner: RiskMapsPlanner, grids: dict[str, list[Path]], args: argparse.Namespace):
    """Print the median plan() time per grid and agent count."""
    n_cand, n_times = len(planner.candidates), len(planner.times)
    print(f"RiskMapsPlanner.plan, {n_cand} candidates x {n_times} times, one core")
    print(f"{'grid':<28} {'others':>6} {'median ms':>10} {'target ms':>10}")
    for name, paths in grids.items():
        for n in TARGETS_MS:
            batch = scenes(n, paths, args.repeats, args.seed)
            planner.plan(*batch[0])  # warm-up
            times = [t for s in batch for t in timed_ms(lambda s=s: planner.plan(*s), args.inner)]
            print(f"{name:<28} {n:>6} {statistics.median(times):>10.2f} {TARGETS_MS[n]:>10.0f}")


def filter_table(planner: RiskMapsPlanner, paths: list[Path], args: argparse.Namespace) -> None:
    """Print baseline plan(all) against risk_shadowing + plan(relevant) on 50-agent scenes."""
    batch = scenes(49, paths, args.repeats, args.seed + 1)
    baseline, shadowing, filter_only, relevant = [], [], [], []
    shadowed, out_of_reach = [], []

    def filtered_plan(ego: Agent, others: list[Agent]) -> None:
        planner.plan(ego, risk_shadowing(ego, others).select(others))

    for ego, others in batch:
        baseline += timed_ms(lambda e=ego, o=others: planner.plan(e, o), args.inner)
        shadowing += timed_ms(lambda e=ego, o=others: filtered_plan(e, o), args.inner)
        filter_only += timed_ms(lambda e=ego, o=others: risk_shadowing(e, o), args.inner)
        result = risk_shadowing(ego, others)
        relevant.append(len(result.relevant))
        shadowed.append(len(result.shadowed))
        out_of_reach.append(len(result.out_of_reach))
    base, shad = statistics.median(baseline), statistics.median(shadowing)
    print()
    print("Dense scene: 50 agents (ego + 49) on the 3x3-block grid, median over all calls")
    print(f"  relevant others after the filter: median {statistics.median(relevant):.0f}")
    print(f"  (range {min(relevant)}-{max(relevant)})")
    print(
        f"  filtered others per scene: mean {statistics.mean(shadowed):.1f} shadowed"
        f" + {statistics.mean(out_of_reach):.1f} out of reach"
        f" (shadowed range {min(shadowed)}-{max(shadowed)})"
    )
    print(f"{'system':<36} {'median ms':>10}")
    print(f"{'baseline: plan(all 49)':<36} {base:>10.2f}")
    print(f"{'risk_shadowing alone':<36} {statistics.median(filter_only):>10.2f}")
    print(f"{'risk_shadowing + plan(relevant)':<36} {shad:>10.2f}")
    print(f"{'speed-up of the filtered system':<36} {base / shad:>9.2f}x")


def dense_scenes(seeds: int, lo: int = 17, hi: int = 23) -> list[tuple[Agent, list[Agent]]]:
    """Scenes of ``rs_gym/intersection-dense-v0`` (heavy flows) with ``lo``-``hi`` others.

    A constant-speed ego (zero action) for 20 s per seed; every 10th decision with that many
    other vehicles is kept.
    """
    import gymnasium as gym

    import rs_gym  # noqa: F401  (registers the environments)

    found = []
    for seed in range(seeds):
        env = gym.make("rs_gym/intersection-dense-v0", config={"flow_rate": "heavy"})
        env.reset(seed=seed)
        for step in range(200):
            _, _, terminated, truncated, _ = env.step(np.zeros(1, dtype=np.float32))
            if terminated or truncated:
                break
            ego, others = env.unwrapped.agents()
            if step % 10 == 0 and lo <= len(others) <= hi:
                found.append((ego, others))
        env.close()
    return found


def dense_table(planner: RiskMapsPlanner, args: argparse.Namespace) -> None:
    """Print risk_shadowing, plan(relevant) and plan(all) on dense-intersection scenes."""
    batch = dense_scenes(args.dense_seeds)
    if not batch:
        print("\nDense intersection: no scene with 17-23 others")
        return
    times: dict[str, list[float]] = {"filter": [], "relevant": [], "all": [], "filtered": []}
    kept, shadowed = [], []
    for ego, others in batch:
        result = risk_shadowing(ego, others)
        chosen = result.select(others)
        kept.append(len(chosen))
        shadowed.append(len(result.shadowed))
        times["filter"] += timed_ms(lambda e=ego, o=others: risk_shadowing(e, o), args.inner)
        times["relevant"] += timed_ms(lambda e=ego, c=chosen: planner.plan(e, c), args.inner)
        times["all"] += timed_ms(lambda e=ego, o=others: planner.plan(e, o), args.inner)
    med = {key: statistics.median(value) for key, value in times.items() if value}
    others_n = [len(o) for _, o in batch]
    print()
    print(
        f"Dense intersection (rs_gym/intersection-dense-v0, heavy): {len(batch)} scenes with"
        f" {min(others_n)}-{max(others_n)} others (mean {statistics.mean(others_n):.1f}),"
        f" {statistics.mean(kept):.1f} relevant, {statistics.mean(shadowed):.1f} shadowed"
    )
    print(f"{'system':<36} {'median ms':>10}")
    print(f"{'risk_shadowing alone':<36} {med['filter']:>10.2f}")
    print(f"{'plan(relevant)':<36} {med['relevant']:>10.2f}")
    print(f"{'plan(all)':<36} {med['all']:>10.2f}")
    both = med["filter"] + med["relevant"]
    print(f"{'filter + plan(relevant) vs plan(all)':<36} {med['all'] / both:>9.2f}x")


def main() -> None:
    """Print the tables of median times."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--repeats", type=int, default=40, help="scenes per figure")
    parser.add_argument("--inner", type=int, default=5, help="calls per scene")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--dense-seeds", type=int, default=20, help="dense-intersection episodes (0: skip)"
    )
    args = parser.parse_args()
    pin_to_one_core()
    planner = RiskMapsPlanner()
    grids = {
        "sparse (3x3 blocks of 80 m)": grid_paths(blocks=3, spacing=80.0),
        "dense (1 block of 60 m)": grid_paths(blocks=1, spacing=60.0),
    }
    plan_table(planner, grids, args)
    filter_table(planner, grids["sparse (3x3 blocks of 80 m)"], args)
    if args.dense_seeds:
        dense_table(planner, args)


if __name__ == "__main__":
    main()
