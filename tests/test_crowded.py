"""The crowded intersection scenarios (envs.crowded): specs, registration, 40 others, episodes."""

from __future__ import annotations

import itertools
import time
import warnings

import gymnasium as gym
import numpy as np
import pytest

import rs_gym  # noqa: F401  (registers the environments)
from envs.crowded import CROWDED_SCENARIOS, CROWDED_SIZES, crowded_scenario, intersection_route
from envs.intersection import IntersectionEnv
from envs.scenarios import INTERSECTION_SCENARIOS, SOUTH_NORTH, AgentSpec, ScenarioSpec
from policies.evaluation import cli as evaluate
from policies.evaluation.rollout import POLICIES
from rs_gym.agent import Agent
from rs_gym.behaviour import queued_agents
from rs_gym.examples import straight_path
from rs_gym.pipeline import PipelineConfig, ShadowedPlanner

INTERSECTION = "rs_gym/intersection-v0"
SYSTEMS = ("risk-maps", "risk-maps-shadowing", "risk-maps-paper", "risk-maps-shadowing-paper")


def make(**config: object) -> gym.Env:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*", category=DeprecationWarning)
        return gym.make(INTERSECTION, config=config)


@pytest.mark.parametrize("size", CROWDED_SIZES)
def test_specs_are_valid_and_deterministic(size: int) -> None:
    spec = CROWDED_SCENARIOS[f"crowded_{size}"]
    assert spec == crowded_scenario(size)  # a deterministic builder
    assert len(spec.others) == size and len(set(spec.agent_ids)) == size + 1
    ids = [o.id for o in spec.others]
    assert ids[:2] == ["ahead", "behind"]
    ahead, behind = spec.others[:2]
    assert ahead.route == behind.route == spec.ego.route == SOUTH_NORTH
    assert behind.start < spec.ego.start < ahead.start
    origins = {o.route[0] for o in spec.others[2:]}
    assert origins == {"o0", "o1", "o2", "o3"}  # queues on every approach
    assert all(o.start_range > 0 and o.speed_range > 0 for o in spec.others)
    if size >= 20:
        assert {o.kind for o in spec.others} == {"car", "truck"}
    # neighbours in one lane keep >= 2 m bumper to bumper whatever the randomization draws
    sizes = {"car": 4.5, "truck": 12.0}
    for route in {o.route[:2] for o in spec.others}:
        lane = sorted((o for o in spec.others if o.route[:2] == route), key=lambda o: o.start)
        for back, front in itertools.pairwise(lane):
            gap = front.start - back.start - (sizes[front.kind] + sizes[back.kind]) / 2
            assert gap - back.start_range - front.start_range >= 2.0 - 1e-9, (back.id, front.id)


def test_builder_rejects_too_few_agents() -> None:
    with pytest.raises(ValueError, match="n_others must be >= 2"):
        crowded_scenario(1)


def test_registered_but_not_in_the_default_run() -> None:
    for name in CROWDED_SCENARIOS:
        assert name in IntersectionEnv.SCENARIOS and name not in IntersectionEnv.PAPER_SCENARIOS
    assert set(IntersectionEnv.PAPER_SCENARIOS) == set(INTERSECTION_SCENARIOS)
    default = evaluate.parse_args([])
    assert not set(default.scenarios) & set(CROWDED_SCENARIOS)
    named = evaluate.parse_args(["--envs", "intersection", "--scenarios", "crowded_40"])
    assert {s.scenario for s in evaluate.episode_specs(named)} == {"crowded_40"}


def test_reset_and_step_with_40_others() -> None:
    env = make(scenario="crowded_40", randomize=True, others_yield_to_ego=True)
    obs, info = env.reset(seed=3)
    assert obs.shape == (41, 7) and env.observation_space.contains(obs)
    assert len(info["agent_ids"]) == 41 and info["agent_ids"][0] == "ego"
    ego, others = env.unwrapped.agents()
    assert ego.id == "ego" and len(others) == 40
    assert np.all(obs[:, 0] == 1.0)  # every row present
    for _ in range(30):
        obs, _, terminated, truncated, info = env.step(np.array([0.0], dtype=np.float32))
        assert env.observation_space.contains(obs)
        assert not terminated and not truncated
    assert not any(v.crashed for v in env.unwrapped.road.vehicles)
    moved = [v for v in env.unwrapped.road.scripted if v.speed > 1.0]
    assert len(moved) >= 30  # the queues flow


@pytest.mark.parametrize("policy", SYSTEMS)
def test_short_nominal_episode_of_each_system(policy: str) -> None:
    env = make(scenario="crowded_10", others_yield_to_ego=True)
    obs, _ = env.reset(seed=0)
    agent = POLICIES[policy](env)
    for _ in range(40):
        action, _ = agent.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        assert not info["crashed"]
        if terminated or truncated:
            break


@pytest.mark.slow
@pytest.mark.parametrize("policy", SYSTEMS)
def test_full_nominal_episode_crowded_20(policy: str) -> None:
    env = make(scenario="crowded_20", others_yield_to_ego=True)
    obs, _ = env.reset(seed=0)
    agent = POLICIES[policy](env)
    while True:
        obs, _, terminated, truncated, info = env.step(agent.predict(obs)[0])
        if terminated or truncated:
            break
    assert not info["crashed"]


def _queue(n: int) -> tuple[Agent, list[Agent]]:
    """The ego driving east and ``n`` cars standing bumper to bumper in a lane beside it."""
    ego = Agent("ego", straight_path((0.0, 0.0), (200.0, 0.0)), s=10.0, speed=8.0)
    lane = straight_path((0.0, 8.0), (200.0, 8.0))
    others = [Agent(f"q{k}", lane, s=100.0 - 6.5 * k, speed=0.0) for k in range(n)]
    return ego, others


def test_nine_queued_agents_are_decided() -> None:
    ego, others = _queue(9)
    decision = ShadowedPlanner(PipelineConfig.default()).decide(ego, others)
    assert len(decision.queued) == 8  # the queue's head has nobody ahead


def test_forty_standing_in_a_queue_do_not_crash_the_decision() -> None:
    # The former pull-away hypothesis was filtered over every joint combination: 10 queued
    # agents gave 1024 > max_combinations=512 and a ValueError (9: 512 filter calls, 35 s per
    # decision in crowded_40). The behaviour model's cost is polynomial.
    ego, others = _queue(40)
    start = time.perf_counter()
    decision = ShadowedPlanner(PipelineConfig.default()).decide(ego, others)
    assert len(decision.queued) == 39
    assert time.perf_counter() - start < 30.0  # generous: a busy 2-core machine


def test_the_queued_ones_are_those_with_an_agent_just_ahead() -> None:
    _, others = _queue(3)
    assert queued_agents(others, stopped=0.5, queue_gap=10.0, d_thr=1.0) == {"q1", "q2"}


# --- issue 30: decisive in crowds ---------------------------------------------------------------


def _episode(scenario: object, policy: str, seed: int, *, yielding: bool) -> dict[str, object]:
    """Run one randomized episode to its end; return the last step's info."""
    env = make(scenario=scenario, randomize=True, others_yield_to_ego=yielding)
    obs, info = env.reset(seed=seed)
    agent = POLICIES[policy](env)
    while True:
        obs, _, terminated, truncated, info = env.step(agent.predict(obs)[0])
        if terminated or truncated:
            return info


@pytest.mark.slow
@pytest.mark.parametrize("policy", SYSTEMS[:2])
def test_the_default_systems_cross_crowded_20_with_yielding_traffic(policy: str) -> None:
    # Before issue 30 both timed out here (goal 0.00 / 0.01 over 100 episodes): the ego waited
    # for crossing cars that were waiting for it. A car braking to a stand is now predicted to
    # stop (PlannerConfig.braking_stops), and the follower is no longer assumed to yield.
    info = _episode("crowded_20", policy, 1000, yielding=True)
    assert info["goal_reached"] and not info["crashed"]


@pytest.mark.slow
def test_strict_crowded_follower_no_longer_runs_into_the_default_ego() -> None:
    # Strict traffic: the follower does not react to the ego. Assumed to yield
    # (followers_yield, the default before issue 30), it ran into the ego at 5.3 s.
    info = _episode("crowded_20", "risk-maps-shadowing", 1000, yielding=False)
    assert not info["crashed"]


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="issue 30: strict crowded_20 seed 1001: e1 (east, straight) brakes for the car ahead"
    " of the ego and north cars merging into its exit; the ego takes that for a yield and"
    " follows across; e1, which does not react to the ego, goes again and hits it at 8.9 s",
)
def test_strict_crowded_a_car_braking_for_another_is_taken_for_a_yield() -> None:
    info = _episode("crowded_20", "risk-maps-shadowing", 1001, yielding=False)
    assert not info["crashed"]


def custom_crowded_spec() -> ScenarioSpec:
    """A crowded spec not built by :func:`crowded_scenario` (issue 30's review check).

    20 others: a car ahead of the ego that turns right (south to east), two cars behind it,
    and moving queues on the west, east and north approaches (11 m apart, a truck fourth in
    the west and east queues), positions and speeds unlike the built-in ones.
    """
    south, west, north, east = 0, 1, 2, 3
    ego = AgentSpec(
        "ego", intersection_route(south, north), 55.0, 8.0, start_range=2.0, speed_range=0.5
    )
    others = [
        AgentSpec("ahead", intersection_route(south, east), 71.0, 6.0, desired_speed=7.0),
        AgentSpec("behind", intersection_route(south, north), 42.0, 8.5, desired_speed=9.0),
        AgentSpec("behind2", intersection_route(south, north), 30.0, 8.5, desired_speed=9.0),
    ]
    queues = {
        west: (88.0, 5.0, 8.0, ("straight", "right")),
        east: (84.0, 4.0, 8.0, ("straight", "right")),
        north: (90.0, 4.5, 8.5, ("right",)),
    }
    exits = {"straight": 2, "right": -1}
    for origin, (lead, speed, desired, moves) in queues.items():
        start = lead
        count = 6 if origin != north else 5
        for k in range(count):
            kind = "truck" if k == 3 and origin != north else "car"
            if k:
                start -= 15.0 if kind == "truck" or k == 4 else 11.0
            move = "straight" if kind == "truck" else moves[k % len(moves)]
            others.append(
                AgentSpec(
                    f"{'swne'[origin]}{k}",
                    intersection_route(origin, (origin + exits[move]) % 4),
                    start,
                    speed,
                    kind=kind,
                    desired_speed=desired,
                    start_range=1.0,
                    speed_range=0.5,
                )
            )
    return ScenarioSpec(
        name="crowded_custom",
        description="issue 30's custom crowded check",
        ego=ego,
        others=tuple(others),
        goal=141.0,
    )


def test_the_custom_crowded_spec_has_twenty_others() -> None:
    spec = custom_crowded_spec()
    assert len(spec.others) == 20 and len(set(spec.agent_ids)) == 21
    assert {o.route[0] for o in spec.others[3:]} == {"o1", "o2", "o3"}


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="issue 30: in the custom crowded spec the car ahead, turning right out of the ego's"
    " lane, waits at its split zone for the ego standing behind it (envs.traffic gives the ego"
    " the priority there too): no system reaches the goal (paper systems included, 0 of 8)",
)
def test_the_default_ego_crosses_the_custom_crowded_spec() -> None:
    info = _episode(custom_crowded_spec(), "risk-maps-shadowing", 0, yielding=True)
    assert info["goal_reached"]
