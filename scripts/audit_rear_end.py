"""Measure what the default rear-end rule changes: false filters and collisions.

Runs the randomized intersection suites with risk shadowing under ``rear_end="follower"``
(the default) and ``rear_end="both"`` (the paper's literal rule), everything else at the
defaults, and counts per scenario the collisions, the shadowed fraction and the false filters
(:func:`policies.evaluation.audit.false_filters`).

    python scripts/audit_rear_end.py --episodes 100 --seed 1000 [--others-yield] [--workers 2]
"""

from __future__ import annotations

import argparse
import dataclasses
from concurrent.futures import ProcessPoolExecutor

from envs.intersection import IntersectionEnv
from policies.evaluation.audit import count_by_reason, false_filters
from policies.evaluation.rollout import EpisodeSpec, make_env, run_episode
from policies.risk_maps import RiskMapsPolicy
from rs_gym.config import ShadowingConfig
from rs_gym.pipeline import PipelineConfig


def _one(job: tuple[str, str, int, bool]) -> tuple[str, str, bool, int, int, int, int]:
    scenario, rule, seed, others_yield = job
    spec = EpisodeSpec("intersection", scenario, "risk-maps-shadowing", seed, True, others_yield)
    env = make_env(spec)
    config = dataclasses.replace(PipelineConfig(), filter=ShadowingConfig(rear_end=rule))
    policy = RiskMapsPolicy(env, shadowing=True, config=config)
    record = run_episode(spec, policy=policy, env=env)
    found = false_filters(record)
    counts = count_by_reason(found)
    shadowed = sum(
        sum(1 for key in s.filtered if s.result.reason[key] == "shadowed") for s in record.steps
    )
    entries = sum(len(s.others) for s in record.steps)
    return (
        scenario,
        rule,
        record.collided,
        counts["shadowed"] + counts["out_of_reach"],
        shadowed,
        entries,
        len({f.agent for f in found}),
    )


def main() -> None:
    """Run the comparison and print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--others-yield", action="store_true")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [
        (scenario, rule, args.seed + k, args.others_yield)
        for scenario in IntersectionEnv.PAPER_SCENARIOS
        for rule in ("follower", "both")
        for k in range(args.episodes)
    ]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(_one, jobs, chunksize=4))
    print("| scenario | rear_end | collisions | false filters (episodes) | shadowed fraction |")
    print("|---|---|---|---|---|")
    for scenario in IntersectionEnv.PAPER_SCENARIOS:
        for rule in ("follower", "both"):
            mine = [r for r in rows if r[0] == scenario and r[1] == rule]
            collisions = sum(r[2] for r in mine)
            false = sum(r[3] for r in mine)
            episodes = sum(1 for r in mine if r[3])
            fraction = sum(r[4] for r in mine) / max(1, sum(r[5] for r in mine))
            cells = [scenario, rule, f"{collisions}/{len(mine)}", f"{false} ({episodes})"]
            print("| " + " | ".join([*cells, f"{fraction:.2f}"]) + " |")


if __name__ == "__main__":
    main()
