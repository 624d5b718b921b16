"""Median time of one ``risk_shadowing`` call for n = 3, 10, 30, 100 agents.

Random agents on urban-grid paths (``rs_gym.examples.random_scene``): a sparse 3 x 3-block grid
(80 m blocks) and a dense single crossing area (one 60 m block), so both the culling and the
per-time-step distances are exercised. Every scene is filtered once before the timed calls
(warm-up: the per-path data the filter keeps, e.g. a path's stations as Python lists, is built
on a path's first use, as in an environment whose routes repeat step after step). Only the
filter's decision is timed: ``filtered`` / ``relevant``, as the planner and the gymnasium
wrapper use it (the reasons and the areas' polygons are built on first access, not here).
``numpy ms``: the same scenes with the compiled kernels off (``rs_gym._kernels.ENABLED``
False: the numpy paths), each scene timed both ways in turn. Pinned to one core where the OS
allows it.

Run: ``python benchmarks/bench_shadowing.py [--repeats 30]``. Targets (issue 14, one core of
the 2-core dev machine): n = 3 at most 0.15 ms, n = 10 at most 0.4 ms, n = 100 on the dense
grid at most 5 ms.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from rs_gym import _kernels, risk_shadowing
from rs_gym.examples import grid_paths, random_scene

SIZES = (3, 10, 30, 100)
TARGETS_MS = {3: 0.15, 10: 0.4, 100: 5.0}


def pin_to_one_core() -> None:
    """Run on one core, as the targets are stated for one core."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})


def median_ms(n: int, paths: list, repeats: int, seed: int) -> tuple[float, float, float]:
    """Return the median call times [ms] (compiled, numpy) and the mean relevant count.

    Every scene is filtered with the compiled kernels and then with the numpy paths
    (``rs_gym._kernels.ENABLED`` False), alternately; without numba both columns are numpy.
    """
    rng = np.random.default_rng(seed)
    scenes = [random_scene(n, rng, paths=paths) for _ in range(repeats)]
    compiled = _kernels.ENABLED
    times: list[list[float]] = [[], []]
    relevant = []
    for warm_up in (True, False):
        for ego, others in scenes:
            for k, enabled in enumerate((compiled, False)):
                _kernels.ENABLED = enabled
                start = time.perf_counter()
                result = risk_shadowing(ego, others)
                if not warm_up:
                    times[k].append(time.perf_counter() - start)
            _kernels.ENABLED = compiled
            relevant.append(len(result.relevant))
    return (
        1e3 * statistics.median(times[0]),
        1e3 * statistics.median(times[1]),
        float(np.mean(relevant[len(scenes) :])),
    )


def main() -> None:
    """Print the table of median times."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30, help="scenes per size")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    pin_to_one_core()
    grids = {
        "sparse (3x3 blocks of 80 m)": grid_paths(blocks=3, spacing=80.0),
        "dense (1 block of 60 m)": grid_paths(blocks=1, spacing=60.0),
    }
    print(f"risk_shadowing, median of {args.repeats} random scenes, one core")
    print(
        f"{'grid':<28} {'n':>4} {'median ms':>10} {'numpy ms':>9} {'relevant':>9} {'target ms':>10}"
    )
    for name, paths in grids.items():
        for n in SIZES:
            ms, numpy_ms, relevant = median_ms(n, paths, args.repeats, args.seed)
            target = f"{TARGETS_MS[n]:g}" if n in TARGETS_MS else "-"
            print(f"{name:<28} {n:>4} {ms:>10.2f} {numpy_ms:>9.2f} {relevant:>9.1f} {target:>10}")


if __name__ == "__main__":
    main()
