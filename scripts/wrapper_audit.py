"""Audit the RL observation wrapper on dense traffic: false blanks and what it hides.

For policies the filter cannot know (uniform random actions; brake to the stop line, wait 3 s,
then full throttle; keep speed), on ``rs_gym/intersection-dense-v0`` episodes over the three
routes, every step is filtered twice on the same state: by the wrapper's sound default
(``RiskShadowingObservation(env)``, ``ego_behaviour="auto"``) and by the paper's
constant-speed ego (``ego_behaviour="constant_speed"``). A blanked (step, agent) entry is a
row of the observation the policy did not see; it is a *false blank* when that agent's true
footprint (highway-env's vehicle polygon) comes within ``d_thr`` (1 m) of the ego's within
the filter's horizon (8 s) of the recorded future. Also counted: the share of the present
(observed) rows blanked while the ego stands (speed < 0.1 m/s) and while it moves, split by
reason, and the share of crossing/oncoming vehicles within 30 m of the junction's centre
blanked while the ego stands.

Run: ``python scripts/wrapper_audit.py --episodes 100 --out docs/rl/wrapper_audit.json``
(episodes per policy; seeds from ``--seed``). ``--trained RUN`` adds a trained model: on its
own env (``rs_gym/intersection-dense-v1``, its route, the held-out traffic pool), acting on
the unblanked observation (a plain run), the wrapper's blanks audited under its driving.
Writes the totals as JSON and prints a table.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import warnings
from collections import defaultdict
from pathlib import Path as FilePath
from typing import Any

import gymnasium as gym
import numpy as np
import shapely

import rs_gym
from envs.dense import EGO_ROUTES
from rs_gym import ShadowingConfig
from rs_gym.wrappers import RiskShadowingObservation, sound_config

POLICIES = ("random", "wait_then_go", "keep_speed")
VARIANTS = ("sound", "constant_speed")
STOP_LINE = 100.0  # [m] along the ego's route (envs.dense: the start is 45 m before it)
WAIT = 3.0  # [s] how long wait_then_go stands at its stop line
STANDING = 0.1  # [m/s]
NEAR_CENTRE = 30.0  # [m]


class Policy:
    """The three test policies, as functions of the env state (not of the observation)."""

    def __init__(self, name: str, rng: np.random.Generator) -> None:
        self.name, self.rng = name, rng
        self.waited = 0.0
        self.go = False

    def act(self, env: Any, dt: float) -> np.ndarray:
        if self.name == "random":
            return self.rng.uniform(-1.0, 1.0, size=1).astype(np.float32)
        if self.name == "keep_speed":
            return np.zeros(1, dtype=np.float32)
        ego = env.unwrapped.road.vehicles[0]
        if self.go:
            return np.ones(1, dtype=np.float32)
        if ego.speed < STANDING:
            self.waited += dt
            self.go = self.waited >= WAIT
            return -np.ones(1, dtype=np.float32)
        room = max(STOP_LINE - 0.5 * ego.LENGTH - float(ego.s), 0.05)
        a = -(ego.speed**2) / (2.0 * room)
        return env.unwrapped.acceleration_to_action(a)


def true_gaps(env: gym.Env) -> dict[str, float]:
    """Every other vehicle's distance to the ego now [m], on highway-env's own polygons."""
    vehicles = {v.agent_id: v for v in env.unwrapped.road.vehicles}
    ego = shapely.Polygon(vehicles["ego"].polygon()[:4])
    return {
        key: float(shapely.distance(ego, shapely.Polygon(v.polygon()[:4])))
        for key, v in vehicles.items()
        if key != "ego"
    }


class Trained:
    """A trained model of a run folder, acting on the unblanked observation (plain arm)."""

    def __init__(self, run: str) -> None:
        from policies.sb3 import read_args

        self.run = run
        self.args = read_args(run)
        self.model: Any = None

    def make(self, seed: int) -> gym.Env:
        from policies.sb3 import load_policy, observation_config

        config = {
            **observation_config(self.run),
            "ego_route": self.args["scenarios"][0],
            "randomize": True,
            "warmup_pool_seed": 1,  # held out: training drew pool 0
        }
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*out of date.*")
            env = gym.make(str(self.args["env"]), config=config)
        if self.model is None:
            self.model = load_policy(self.run, env)
        return env

    def act(self, env: Any, dt: float) -> Any:
        obs = env.unwrapped.observation_type.observe()
        return self.model.predict(obs, deterministic=True)[0]


def run(
    episodes: int,
    seed: int,
    policies: tuple[str, ...] = POLICIES,
    trained: str | None = None,
    **sound: float,
) -> dict[str, Any]:
    """Return the totals per (policy, variant).

    ``sound`` overrides fields of the sound default's config (``margin``) or of its
    behaviour model (``pull_away_speed``), for experiments.
    """
    config = sound_config()
    if "margin" in sound:
        config = dataclasses.replace(config, margin=sound["margin"])
    if "pull_away_speed" in sound and config.behaviour is not None:
        behaviour = dataclasses.replace(config.behaviour, pull_away_speed=sound["pull_away_speed"])
        config = dataclasses.replace(config, behaviour=behaviour)
    totals: dict[str, dict[str, Any]] = {}
    names = list(policies) + (["trained"] if trained else [])
    model = Trained(trained) if trained else None
    for policy_name in names:
        stats: dict[str, dict[str, float]] = {v: defaultdict(float) for v in VARIANTS}
        for k in range(episodes):
            route = list(EGO_ROUTES)[k % len(EGO_ROUTES)]
            episode_seed = seed + k
            policy: Policy | Trained
            if policy_name == "trained" and model is not None:
                base, policy = model.make(episode_seed), model
            else:
                with warnings.catch_warnings():
                    warnings.filterwarnings("ignore", message=".*out of date.*")
                    base = gym.make(
                        "rs_gym/intersection-dense-v0",
                        config={"ego_route": route, "randomize": True},
                    )
                policy = Policy(policy_name, np.random.default_rng(episode_seed))
            env = RiskShadowingObservation(base, config)
            paper_config = ShadowingConfig()
            _, info = env.reset(seed=episode_seed)
            dt = 1.0 / env.unwrapped.config["policy_frequency"]
            steps: list[dict[str, Any]] = []
            done = False
            while True:
                ego, others = env.unwrapped.agents()
                paper = rs_gym.risk_shadowing(ego, others, paper_config)
                observed = {key for key in info["agent_ids"][1:] if key is not None}
                gaps = true_gaps(env)
                sound = env.last_result
                assert sound is not None
                steps.append(
                    {
                        "standing": ego.speed < STANDING,
                        "observed": observed,
                        "gaps": gaps,
                        "near": {
                            a.id for a in others if float(np.hypot(*a.position)) < NEAR_CENTRE
                        },
                        "sound": (set(env.last_blanked), dict(sound.reason)),
                        "constant_speed": (
                            set(paper.filtered) & observed,
                            dict(paper.reason),
                        ),
                    }
                )
                if done:
                    break
                _, _, terminated, truncated, info = env.step(policy.act(env, dt))
                done = terminated or truncated
            horizon = round(paper_config.horizon / dt)
            for variant in VARIANTS:
                s = stats[variant]
                s["episodes"] += 1
                for t, step in enumerate(steps):
                    blanked, reason = step[variant]
                    mode = "standing" if step["standing"] else "moving"
                    s[f"present_{mode}"] += len(step["observed"])
                    s[f"blanked_{mode}"] += len(blanked)
                    for key in blanked:
                        s[f"blanked_{mode}_{reason[key]}"] += 1
                    if step["standing"]:
                        near = step["near"] & step["observed"]
                        s["near_standing"] += len(near)
                        s["near_standing_blanked"] += len(near & blanked)
                    for key in blanked:
                        future = steps[t : t + horizon + 1]
                        if any(f["gaps"].get(key, np.inf) < paper_config.d_thr for f in future):
                            s["false_blanks"] += 1
                            s[f"false_blanks_{reason[key]}"] += 1
                            s.setdefault("false_episodes_set", set()).add(k)  # type: ignore[arg-type]
                s["blanked"] += sum(len(step[variant][0]) for step in steps)
            env.close()
        for variant in VARIANTS:
            s = stats[variant]
            s["false_episodes"] = len(s.pop("false_episodes_set", set()))  # type: ignore[arg-type]
        totals[policy_name] = {v: dict(stats[v]) for v in VARIANTS}
    return totals


def table(totals: dict[str, Any]) -> str:
    def share(num: float, den: float) -> str:
        return f"{100.0 * num / den:.1f} %" if den else "-"

    lines = [
        "| policy | ego | false blanks (episodes) | blanked, standing (shadowed / out of reach)"
        " | blanked, moving (shadowed / out of reach) | near junction blanked, standing |",
        "|---|---|---:|---|---|---:|",
    ]
    for policy, variants in totals.items():
        for variant, s in variants.items():
            parts = []
            for mode in ("standing", "moving"):
                n = s.get(f"present_{mode}", 0.0)
                parts.append(
                    f"{share(s.get(f'blanked_{mode}', 0.0), n)}"
                    f" ({share(s.get(f'blanked_{mode}_shadowed', 0.0), n)}"
                    f" / {share(s.get(f'blanked_{mode}_out_of_reach', 0.0), n)})"
                )
            lines.append(
                f"| {policy} | {variant} | {int(s.get('false_blanks', 0))}"
                f" ({int(s.get('false_episodes', 0))} of {int(s['episodes'])})"
                f" | {parts[0]} | {parts[1]}"
                f" | {share(s.get('near_standing_blanked', 0.0), s.get('near_standing', 0.0))} |"
            )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100, help="episodes per policy")
    parser.add_argument("--seed", type=int, default=3000, help="first episode seed")
    parser.add_argument("--out", type=FilePath, default=None, help="JSON file for the totals")
    parser.add_argument("--policies", nargs="*", default=list(POLICIES), choices=POLICIES)
    parser.add_argument(
        "--trained", default=None, metavar="RUN", help="also a trained run's model (its route)"
    )
    parser.add_argument("--margin", type=float, default=None, help="experiment: sound margin")
    parser.add_argument(
        "--pull-away-speed", type=float, default=None, help="experiment: sound pull-away cap"
    )
    args = parser.parse_args()
    start = time.perf_counter()
    overrides = {
        key: value
        for key, value in (("margin", args.margin), ("pull_away_speed", args.pull_away_speed))
        if value is not None
    }
    totals = run(args.episodes, args.seed, tuple(args.policies), args.trained, **overrides)
    print(table(totals))
    print(f"{time.perf_counter() - start:.0f} s")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_suffix(".tmp")
        record = {"args": vars(args) | {"out": str(args.out)}, **totals}
        tmp.write_text(json.dumps(record, indent=1))
        tmp.replace(args.out)


if __name__ == "__main__":
    main()
