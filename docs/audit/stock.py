"""Risk shadowing on stock highway-env envs: filtered share, speed and false filters.

Per stock env, runs N random-action episodes (``env.action_space`` seeded per episode, the
env reset with ``seed + episode``) and at every policy step reads the scene with
:class:`envs.stock.StockScene` and runs :func:`rs_gym.risk_shadowing` with the default
:class:`rs_gym.ShadowingConfig`. Reports:

- filtered: share of the (vehicle, step) pairs whose vehicle is filtered;
- shadowed: share of the filtered ones whose reason is ``"shadowed"``;
- filter ms: time per ``risk_shadowing`` call; adapter ms: per ``StockScene.agents()``;
  env step ms: per ``env.step`` (all wall-clock means, noisy on a shared machine);
- false filters: (decision, vehicle) pairs where a vehicle filtered at a step comes within
  ``d_thr`` of the ego within the filter's horizon afterwards, judged at the later policy
  steps on the vehicles' real footprints (highway-env's positions and headings, not the
  agents' paths: a lane-changing vehicle sits off its path), ego crashes included;
- crashes: episodes that ended with the ego crashed.

    python docs/audit/stock.py [--episodes 5] [--seed 0] [--envs intersection-v0 merge-v0]
"""

from __future__ import annotations

import argparse
import time
import warnings
from typing import Any

import gymnasium as gym
import highway_env  # noqa: F401  (registers the stock ids)
import numpy as np
import shapely

from envs.stock import EGO_ID, StockScene
from rs_gym import ShadowingConfig, risk_shadowing
from rs_gym.footprint import footprint_polygons

STOCK_ENVS = ("intersection-v0", "intersection-v1", "roundabout-v0", "highway-v0", "merge-v0")


def _footprints(scene: StockScene) -> dict[str, Any]:
    objects = scene.objects()
    keys = list(objects)
    xy = np.array([objects[k].position for k in keys], dtype=float)
    heading = np.array([objects[k].heading for k in keys], dtype=float)
    u = np.stack([np.cos(heading), np.sin(heading)], axis=1)
    length = np.array([objects[k].LENGTH for k in keys], dtype=float)
    width = np.array([objects[k].WIDTH for k in keys], dtype=float)
    polygons = footprint_polygons(xy, u, length, width)
    return dict(zip(keys, polygons, strict=True))


def run_env(env_id: str, episodes: int, seed: int, config: ShadowingConfig) -> dict[str, float]:
    """Run ``episodes`` random-action episodes of ``env_id`` and return the measurements."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        env = gym.make(env_id)
    scene = StockScene(env)
    dt = 1.0 / env.unwrapped.config["policy_frequency"]
    ahead = round(config.horizon / dt)
    pairs = filtered = shadowed = false = crashes = 0
    t_env, t_adapter, t_filter, steps = 0.0, 0.0, 0.0, 0
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        env.action_space.seed(seed + episode)
        decisions: list[tuple[str, ...]] = []
        shapes: list[dict[str, Any]] = []
        done = False
        while True:
            t0 = time.perf_counter()
            ego, others = scene.agents()
            t1 = time.perf_counter()
            result = risk_shadowing(ego, others, config)
            t2 = time.perf_counter()
            t_adapter += t1 - t0
            t_filter += t2 - t1
            pairs += len(others)
            filtered += len(result.filtered)
            shadowed += sum(1 for k in result.filtered if result.reason[k] == "shadowed")
            decisions.append(result.filtered)
            shapes.append(_footprints(scene))
            if done:
                break
            t3 = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            t_env += time.perf_counter() - t3
            steps += 1
            done = terminated or truncated
        crashes += bool(env.unwrapped.vehicle.crashed)
        for k, ids in enumerate(decisions):
            for key in ids:
                for later in shapes[k : k + ahead + 1]:
                    if key in later and EGO_ID in later:
                        if shapely.distance(later[EGO_ID], later[key]) < config.d_thr:
                            false += 1
                            break
    calls = steps + episodes
    return {
        "filtered": filtered / max(pairs, 1),
        "shadowed": shadowed / max(filtered, 1),
        "filter_ms": 1e3 * t_filter / calls,
        "adapter_ms": 1e3 * t_adapter / calls,
        "step_ms": 1e3 * t_env / max(steps, 1),
        "vehicles": pairs / calls,
        "steps": steps,
        "false": false,
        "crashes": crashes,
    }


def main() -> None:
    """Parse the arguments and print the table (markdown)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--envs", nargs="+", default=list(STOCK_ENVS))
    args = parser.parse_args()
    config = ShadowingConfig()
    print(
        f"{args.episodes} random-action episodes per env, seeds {args.seed}..,"
        f" horizon {config.horizon} s, d_thr {config.d_thr} m"
    )
    print(
        "| env | steps | others/step | filtered | shadowed (of filtered) | filter ms"
        " | adapter ms | env step ms | false filters | ego crashes |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for env_id in args.envs:
        r = run_env(env_id, args.episodes, args.seed, config)
        print(
            f"| {env_id} | {r['steps']} | {r['vehicles']:.1f} | {r['filtered']:.0%}"
            f" | {r['shadowed']:.0%} | {r['filter_ms']:.1f} | {r['adapter_ms']:.1f}"
            f" | {r['step_ms']:.0f} | {r['false']} | {r['crashes']}/{args.episodes} |"
        )


if __name__ == "__main__":
    main()
