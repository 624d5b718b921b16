"""The wrapper's default is sound for any policy (DESIGN section 5, issue 28).

Property: over random scenes and random acceleration sequences of the ego within the bounds
of the env's action space, no agent that the wrapper's filter blanks comes within ``d_thr``
of the ego within the horizon, under any of its own hypotheses (each followed up to the end
of its reachability area, where the filter says it is held). The same check on the paper's
constant-speed ego finds violations: the test can fail.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
import shapely

import rs_gym
from envs.ego import speed_model
from rs_gym import Agent, ShadowingConfig
from rs_gym.behaviour import BehaviourModel, queued_agents
from rs_gym.examples import random_scene, straight_path
from rs_gym.footprint import footprint_polygons
from rs_gym.multipath import risk_shadowing_hypotheses
from rs_gym.wrappers import RiskShadowingObservation, sound_config

A_MIN, A_MAX = -6.0, 3.0  # the rs-gym envs' acceleration_range
# The swept areas on curves are unions of footprints sampled every 0.5 m of arc length: a
# footprint between two samples may stick out by a few centimetres (README, expiring shadows).
SAMPLING_TOLERANCE = 0.05  # [m]


def ego_sequences(
    speed: float, times: np.ndarray, rng: np.random.Generator, count: int
) -> np.ndarray:
    """``(count, T)`` arc lengths travelled by the ego under random admissible actions.

    Piecewise-constant accelerations in ``[A_MIN, A_MAX]`` held 0.1-2 s, plus the extremes a
    waiting policy uses: full braking to a stop, a wait, then full throttle; and full throttle
    throughout.
    """
    dt = float(times[1] - times[0])
    out = np.zeros((count, times.size))
    for k in range(count):
        pattern = k % 4
        v, s, t_switch, a = speed, 0.0, 0.0, 0.0
        wait_until = rng.uniform(0.0, times[-1])
        for i in range(1, times.size):
            t = times[i - 1]
            if pattern == 0:  # full throttle
                a = A_MAX
            elif pattern == 1:  # brake, wait, go
                a = A_MIN if t < wait_until else A_MAX
            elif t >= t_switch:  # random holds
                a = rng.uniform(A_MIN, A_MAX) if pattern == 2 else rng.choice([A_MIN, A_MAX])
                t_switch = t + rng.uniform(0.1, 2.0)
            v_new = max(v + a * dt, 0.0)
            s += 0.5 * (v + v_new) * dt
            v = v_new
            out[k, i] = s
    return out


def footprints(agent: Agent, arclength: np.ndarray) -> np.ndarray:
    xy = agent.path.position(arclength)
    heading = agent.path.heading(arclength)
    direction = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    return footprint_polygons(xy, direction, agent.length, agent.width)


def worst_gap(
    ego: Agent,
    others: list[Agent],
    blanked: tuple[str, ...],
    ends: dict[str, float],
    config: ShadowingConfig,
    rng: np.random.Generator,
) -> float:
    """The smallest footprint gap between the ego (random admissible motions) and any blanked
    agent (any of its hypotheses, held at the end of its area), over the horizon."""
    times = config.times
    model = config.behaviour or BehaviourModel()
    queued = queued_agents(
        [ego, *others],
        stopped=model.stopped,
        queue_gap=model.queue_gap,
        d_thr=config.d_thr,
        skip=1,
    )
    rows = model.rows(others, queued=queued)
    arclength = rows.arclength(times)
    ego_tracks = [
        footprints(ego, ego.s + travel) for travel in ego_sequences(ego.speed, times, rng, 12)
    ]
    worst = np.inf
    for r, k in enumerate(rows.owner.tolist()):
        agent = others[k]
        if agent.id not in blanked:
            continue
        held = np.minimum(arclength[r], ends[agent.id])
        mine = footprints(agent, held)
        for track in ego_tracks:
            worst = min(worst, float(np.min(shapely.distance(track, mine))))
    return worst


@pytest.mark.parametrize("seed", range(40))
def test_no_blanked_agent_meets_an_ego_driven_within_its_bounds(seed: int) -> None:
    rng = np.random.default_rng(seed)
    ego, others = random_scene(int(rng.integers(3, 12)), rng)
    config = sound_config()
    model = speed_model(A_MAX, -A_MIN, None, horizon=config.horizon)
    result = risk_shadowing_hypotheses(ego, others, config, ego_behaviour=model, ego_stops=False)
    ends = {key: result.reachability[key][0][1] for key in result.filtered}
    gap = worst_gap(ego, others, result.filtered, ends, config, rng)
    assert gap >= config.d_thr - SAMPLING_TOLERANCE


def test_the_constant_speed_ego_fails_the_same_check() -> None:
    # The paper's ego (kept as ego_behaviour="constant_speed") is not sound for a policy:
    # on the same random scenes some agent it filters meets an admissible ego motion.
    violations = 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        ego, others = random_scene(int(rng.integers(3, 12)), rng)
        config = ShadowingConfig()
        result = rs_gym.risk_shadowing(ego, others, config)
        ends = {key: result.reachability[key][1] for key in result.filtered}
        if worst_gap(ego, others, result.filtered, ends, config, rng) < config.d_thr:
            violations += 1
    assert violations > 0


def test_a_standing_ego_keeps_the_crossing_car_that_would_reach_it() -> None:
    # The ego stands 2 m before a crossing lane; a car comes along that lane at 10 m/s. At
    # constant speed the ego goes nowhere, so the car is out of reach and blanked; an ego that
    # may pull away at 3 m/s^2 enters the lane within the horizon: the car is kept.
    ego = Agent(
        "ego", straight_path((0.0, -60.0), (0.0, 60.0)), s=60.0 - 2.0 - 2.25 - 0.9, speed=0.0
    )
    car = Agent("car", straight_path((-80.0, 0.0), (80.0, 0.0)), s=40.0, speed=10.0)
    paper = rs_gym.risk_shadowing(ego, [car])
    assert paper.filtered == ("car",) and paper.reason["car"] == "out_of_reach"
    config = sound_config()
    model = speed_model(A_MAX, -A_MIN, None, horizon=config.horizon)
    sound = risk_shadowing_hypotheses(ego, [car], config, ego_behaviour=model, ego_stops=False)
    assert sound.relevant == ("car",)


def _dense(route: str) -> tuple[RiskShadowingObservation, RiskShadowingObservation]:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        config = {"ego_route": route, "randomize": True}
        envs = [gym.make("rs_gym/intersection-dense-v0", config=dict(config)) for _ in range(2)]
    return (
        RiskShadowingObservation(envs[0]),
        RiskShadowingObservation(envs[1], ego_behaviour="constant_speed"),
    )


@pytest.mark.parametrize("route", ["left", "straight"])
def test_an_ego_waiting_at_its_stop_line_sees_the_crossing_traffic(route: str) -> None:
    # Brake to the stop line and stand there: the paper's ego blanks most vehicles near the
    # junction (it goes nowhere), the sound default keeps every one its pull-away can meet.
    sound, paper = _dense(route)
    _, info_s = sound.reset(seed=7)
    paper.reset(seed=7)
    brake = np.array([-1.0], dtype=np.float32)
    kept_sound = kept_paper = 0
    for _ in range(120):
        _, _, term, trunc, info_s = sound.step(brake)
        _, _, term_p, trunc_p, info_p = paper.step(brake)
        ego, others = sound.unwrapped.agents()
        if ego.speed < 0.1:
            near = [a.id for a in others if np.hypot(*a.position) < 30.0]
            kept_sound += sum(key not in info_s["filtered"] for key in near)
            kept_paper += sum(key not in info_p["filtered"] for key in near)
        if term or trunc or term_p or trunc_p:
            break
    assert kept_sound > kept_paper


class _Recorder:
    """A random policy that notes, at every decision, the rows the wrapper blanked."""

    def __init__(self, env: RiskShadowingObservation) -> None:
        self.env, self.rng, self.blanked = env, np.random.default_rng(0), []

    def predict(self, obs, state=None, episode_start=None, deterministic=True):  # type: ignore[no-untyped-def]
        self.blanked.append(self.env.last_blanked)
        return self.rng.uniform(-1.0, 1.0, size=1).astype(np.float32), None


@pytest.mark.parametrize("blank", ["filtered", "out_of_reach"])
def test_the_audit_counts_the_rows_the_policy_did_not_see(blank: str) -> None:
    from policies.evaluation.audit import false_filters
    from policies.evaluation.rollout import EpisodeSpec, run_episode

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        base = gym.make("rs_gym/intersection-dense-v0", config={"ego_route": "left"})
    env = RiskShadowingObservation(base, blank=blank)  # type: ignore[arg-type]
    policy = _Recorder(env)
    record = run_episode(EpisodeSpec("dense", "left", "random", seed=5), policy=policy, env=env)
    seen = [step.filtered for step in record.steps[: len(policy.blanked)]]
    assert seen == policy.blanked and any(seen)
    hidden = {key for step in record.steps for key in step.filtered}
    assert all(step.result is not None for step in record.steps)
    if blank == "out_of_reach":  # shadowed rows stay visible: never counted as unseen
        assert all(
            step.result.reason[key] == "out_of_reach"
            for step in record.steps
            for key in step.filtered
        )
    assert hidden and false_filters(record) == []
