"""The rs-gym environments: API, spaces, determinism, config errors, rendering."""

from __future__ import annotations

import warnings

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import pytest
import shapely
from gymnasium.utils.env_checker import check_env
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import rs_gym  # noqa: F401  (registers the environments)
from envs.base import REWARD_TERMS
from envs.following import FollowingEnv
from envs.intersection import IntersectionEnv
from envs.scenarios import FOLLOWING_SCENARIOS, INTERSECTION_SCENARIOS, ScenarioSpec
from envs.spaces import FEATURES
from rs_gym.shadowing import risk_shadowing

INTERSECTION = "rs_gym/intersection-v0"
FOLLOWING = "rs_gym/following-v0"
CASES = [(INTERSECTION, name) for name in INTERSECTION_SCENARIOS] + [
    (FOLLOWING, name) for name in FOLLOWING_SCENARIOS
]
IDS = [f"{env_id.split('/')[1]}:{name}" for env_id, name in CASES]
INFO_KEYS = {"time", "speed", "acceleration", "jerk", "crashed", "goal_reached", "rewards"}


def make(env_id: str, **config: object) -> gym.Env:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*", category=DeprecationWarning)
        return gym.make(env_id, config=config)


def rollout(env: gym.Env, seed: int, steps: int = 40) -> tuple[np.ndarray, list[float]]:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    observations, rewards = [obs], []
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), rewards


def test_registered_ids() -> None:
    assert INTERSECTION in gym.registry and FOLLOWING in gym.registry
    assert isinstance(make(INTERSECTION).unwrapped, IntersectionEnv)
    assert isinstance(make(FOLLOWING).unwrapped, FollowingEnv)


@pytest.mark.parametrize(("env_id", "scenario"), CASES, ids=IDS)
def test_gymnasium_check_env(env_id: str, scenario: str) -> None:
    env = make(env_id, scenario=scenario, randomize=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


@pytest.mark.parametrize(("env_id", "scenario"), CASES, ids=IDS)
def test_sb3_check_env(env_id: str, scenario: str) -> None:
    env = make(env_id, scenario=scenario, observation_flatten=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env.unwrapped, warn=True)
    # The 2-D default (one row per agent, what the shadowing wrapper blanks) only draws
    # SB3's recommendation to flatten, nothing else.
    env = make(env_id, scenario=scenario)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*unconventional shape.*")
        sb3_check_env(env.unwrapped, warn=True)


def test_check_env_with_rgb_render_mode() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        env = gym.make(INTERSECTION, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


@pytest.mark.parametrize(("env_id", "scenario"), CASES, ids=IDS)
def test_random_episode_stays_in_spaces(env_id: str, scenario: str) -> None:
    env = make(env_id, scenario=scenario, randomize=True)
    obs, info = env.reset(seed=3)
    env.action_space.seed(3)
    assert env.observation_space.contains(obs)
    assert info["agent_ids"] == env.unwrapped.scenario.agent_ids
    assert obs.shape == (len(info["agent_ids"]), len(FEATURES))
    np.testing.assert_array_equal(obs[:, 0], 1.0)
    done, steps = False, 0
    while not done:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        steps += 1
        assert env.observation_space.contains(obs), obs
        assert np.isfinite(reward)
        assert INFO_KEYS <= set(info) and set(info["rewards"]) == set(REWARD_TERMS)
        assert info["speed"] >= 0.0
        done = terminated or truncated
    expected_max = round(
        env.unwrapped.config["duration"] * env.unwrapped.config["policy_frequency"]
    )
    assert steps <= expected_max
    assert terminated == (info["crashed"] or info["goal_reached"])


def test_seeded_action_space_survives_reset() -> None:
    env = make(INTERSECTION)
    env.action_space.seed(5)
    env.reset(seed=0)
    first = [env.action_space.sample() for _ in range(3)]
    env.action_space.seed(5)
    env.reset(seed=0)
    assert np.array_equal(first, [env.action_space.sample() for _ in range(3)])


def test_all_zero_rows_are_valid() -> None:
    env = make(INTERSECTION)
    obs, _ = env.reset(seed=0)
    obs[1:] = 0.0
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize(("env_id", "scenario"), CASES, ids=IDS)
def test_same_seed_same_trajectory(env_id: str, scenario: str) -> None:
    obs_a, rew_a = rollout(make(env_id, scenario=scenario, randomize=True), seed=11)
    obs_b, rew_b = rollout(make(env_id, scenario=scenario, randomize=True), seed=11)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert rew_a == rew_b


@pytest.mark.parametrize(("env_id", "scenario"), CASES, ids=IDS)
def test_randomize_changes_the_start(env_id: str, scenario: str) -> None:
    env = make(env_id, scenario=scenario, randomize=True)
    obs_1, _ = env.reset(seed=1)
    obs_2, _ = env.reset(seed=2)
    assert not np.array_equal(obs_1, obs_2)
    nominal = make(env_id, scenario=scenario)
    first, _ = nominal.reset(seed=1)
    second, _ = nominal.reset(seed=2)
    np.testing.assert_array_equal(first, second)


def test_agents_are_the_filter_input() -> None:
    env = make(INTERSECTION, scenario="truck_obstruction")
    env.reset(seed=0)
    ego, others = env.unwrapped.agents()
    assert ego.id == "ego" and [a.id for a in others] == ["car", "truck"]
    truck = others[1]
    assert (truck.length, truck.width, truck.kind) == (12.0, 2.5, "truck")
    assert (others[0].length, others[0].width, others[0].kind) == (4.5, 1.8, "car")
    paths = [a.path for a in (ego, *others)]
    for _ in range(15):
        env.step(np.zeros(1, dtype=np.float32))
    ego, others = env.unwrapped.agents()
    assert [a.path for a in (ego, *others)] == paths  # sampled once per reset
    for agent, vehicle in zip((ego, *others), env.unwrapped.road.vehicles, strict=True):
        assert agent.speed == pytest.approx(vehicle.speed)
        assert np.linalg.norm(agent.position - vehicle.position) < 0.1
    # curved routes are sampled finely
    steps = np.diff(truck.path.stations)
    curved = steps[steps < 50.0]
    assert len(curved) > 30 and np.all(curved <= 0.5 + 1e-9)


@pytest.mark.parametrize("name", list(INTERSECTION_SCENARIOS))
def test_the_truck_shadows_the_car_while_the_ego_keeps_its_speed(name: str) -> None:
    env = make(INTERSECTION, scenario=name)
    env.reset(seed=0)
    result = risk_shadowing(*env.unwrapped.agents())
    assert result.blocked_by["car"] == "truck"
    for _ in range(40):  # 4 s
        assert "car" in risk_shadowing(*env.unwrapped.agents()).filtered
        env.step(np.zeros(1, dtype=np.float32))


def test_truck_obstruction_keeps_the_truck_once_the_car_slowed() -> None:
    env = make(INTERSECTION, scenario="truck_obstruction")
    env.reset(seed=0)
    kept_truck = filtered_car = 0
    for _ in range(60):
        result = risk_shadowing(*env.unwrapped.agents())
        filtered_car += "car" in result.filtered
        kept_truck += "truck" in result.relevant
        env.step(np.zeros(1, dtype=np.float32))
    assert filtered_car == 60  # filtered until the ego has crossed
    assert kept_truck > 20


@pytest.mark.parametrize(("scenario", "expect_filtered"), [("strong_brake", True),
                                                          ("similar_speeds", False)])  # fmt: skip
def test_following_filters_front_only_when_the_middle_car_brakes(
    scenario: str, expect_filtered: bool
) -> None:
    env = make(FOLLOWING, scenario=scenario)
    env.reset(seed=0)
    brake = env.unwrapped.acceleration_to_action(-3.0)
    filtered_while_braking, filtered_ever = False, False
    for _ in range(60):
        result = risk_shadowing(*env.unwrapped.agents())
        middle = env.unwrapped.road.scripted[0]
        filtered_ever |= "front" in result.filtered
        filtered_while_braking |= "front" in result.filtered and middle.applied_acceleration < -5
        _, _, terminated, _, _ = env.step(brake if scenario == "strong_brake" else 0 * brake)
        assert not terminated
    assert filtered_while_braking == expect_filtered
    assert filtered_ever == expect_filtered


def test_action_maps_to_acceleration() -> None:
    env = make(INTERSECTION, acceleration_range=(-6.0, 3.0))
    env.reset(seed=0)
    unwrapped = env.unwrapped
    assert unwrapped.action_to_acceleration([0.0]) == 0.0
    assert unwrapped.action_to_acceleration([1.0]) == 3.0
    assert unwrapped.action_to_acceleration([-1.0]) == -6.0
    assert unwrapped.action_to_acceleration([-0.5]) == -3.0
    np.testing.assert_allclose(unwrapped.acceleration_to_action(-3.0), [-0.5])
    assert unwrapped.acceleration_to_action(2.0).dtype == np.float32
    _, _, _, _, info = env.step(np.array([1.0], dtype=np.float32))
    assert info["acceleration"] == pytest.approx(3.0)
    assert info["jerk"] == pytest.approx(30.0)  # from 0 to 3 m/s^2 within 0.1 s
    _, _, _, _, info = env.step(np.array([1.0], dtype=np.float32))
    assert info["jerk"] == pytest.approx(0.0, abs=1e-9)


def test_speed_never_negative() -> None:
    env = make(INTERSECTION)
    env.reset(seed=0)
    for _ in range(30):
        _, _, _, _, info = env.step(np.array([-1.0], dtype=np.float32))
        assert info["speed"] >= 0.0
    assert info["speed"] == 0.0 and info["acceleration"] == 0.0
    assert env.unwrapped.road.ego.s == pytest.approx(env.unwrapped.road.ego.s)


def test_rewards_are_the_weighted_terms() -> None:
    weights = {"progress_reward": 2.0, "collision_reward": -3.0, "arrival_reward": 0.5,
               "comfort_reward": -0.1}  # fmt: skip
    env = make(INTERSECTION, **weights)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([0.5], dtype=np.float32))
    terms = info["rewards"]
    assert reward == pytest.approx(sum(weights[k] * terms[k] for k in REWARD_TERMS))
    assert 0.0 < terms["progress_reward"] < 0.1
    assert 0.0 < terms["comfort_reward"] <= 1.0


def test_collision_terminates() -> None:
    env = make(FOLLOWING, scenario="strong_brake")  # the middle car brakes, the ego does not
    env.reset(seed=0)
    for _ in range(100):
        _, reward, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        if terminated or truncated:
            break
    assert terminated and info["crashed"] and not info["goal_reached"]
    assert info["rewards"]["collision_reward"] == 1.0
    assert reward < 0.0


def test_goal_terminates() -> None:
    env = make(FOLLOWING, scenario="similar_speeds")
    env.reset(seed=0)
    for _ in range(400):
        _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        if terminated or truncated:
            break
    assert terminated and info["goal_reached"] and not info["crashed"]
    assert info["rewards"]["arrival_reward"] == 1.0


def test_time_limit_truncates() -> None:
    env = make(INTERSECTION, duration=1.0)
    env.reset(seed=0)
    for step in range(1, 11):
        _, _, terminated, truncated, info = env.step(np.array([-1.0], dtype=np.float32))
        assert truncated == (step == 10)
        assert not terminated
    assert info["time"] == pytest.approx(1.0)


def test_user_scenario_spec_without_subclassing() -> None:
    spec = {
        "name": "two_cars",
        "goal": 200.0,
        "ego": {"id": "ego", "route": ["a", "b"], "start": 20.0, "speed": 10.0},
        "others": [
            {"id": "lead", "route": ["a", "b"], "start": 60.0, "speed": 10.0,
             "events": [{"time": 1.0, "acceleration": -2.0, "until_speed": 5.0}]},
        ],
    }  # fmt: skip
    env = make(FOLLOWING, scenario=spec)
    obs, info = env.reset(seed=0)
    assert info["agent_ids"] == ("ego", "lead") and obs.shape == (2, len(FEATURES))
    assert isinstance(env.unwrapped.scenario, ScenarioSpec)
    for _ in range(40):  # the event runs from 1 s to 3.5 s
        env.step(np.zeros(1, dtype=np.float32))
    assert env.unwrapped.road.scripted[0].speed == pytest.approx(5.0)
    assert env.unwrapped.road.scripted[0].desired_speed == 5.0
    # reconfigure through reset options
    obs, info = env.reset(seed=0, options={"config": {"scenario": "similar_speeds"}})
    assert info["agent_ids"] == ("ego", "middle", "front")


BAD_CONFIGS = {
    "unknown key": ({"scenaro": "crossing"}, "unknown config keys.*valid:.*scenario"),
    "unknown scenario": ({"scenario": "trukc"}, "unknown scenario 'trukc'; valid: truck_obs"),
    "scenario type": ({"scenario": 3}, "must be a scenario name"),
    "unknown route node": (
        {"scenario": {"name": "x", "goal": 100.0, "others": [],
                      "ego": {"id": "ego", "route": ["o0", "zz"], "start": 1.0, "speed": 1.0}}},
        "no lane from 'o0' to 'zz'",
    ),
    "unknown spec field": (
        {"scenario": {"name": "x", "goal": 100.0, "others": [], "colour": "red",
                      "ego": {"id": "ego", "route": ["o0", "ir0"], "start": 1.0, "speed": 1.0}}},
        "unknown fields",
    ),
    "duplicate ids": (
        {"scenario": {"name": "x", "goal": 100.0,
                      "ego": {"id": "ego", "route": ["o0", "ir0"], "start": 1.0, "speed": 1.0},
                      "others": [{"id": "ego", "route": ["o1", "ir1"], "start": 1.0,
                                  "speed": 1.0}]}},
        "duplicate agent ids",
    ),
    "negative speed": (
        {"scenario": {"name": "x", "goal": 100.0, "others": [],
                      "ego": {"id": "ego", "route": ["o0", "ir0"], "start": 1.0, "speed": -1.0}}},
        "speed must be >= 0",
    ),
    "unknown kind": (
        {"scenario": {"name": "x", "goal": 100.0,
                      "ego": {"id": "ego", "route": ["o0", "ir0"], "start": 1.0, "speed": 1.0},
                      "others": [{"id": "bus", "route": ["o1", "ir1"], "start": 1.0,
                                  "speed": 1.0, "kind": "bus"}]}},
        "unknown kind 'bus'; valid: car, truck",
    ),
    "goal behind start": (
        {"scenario": {"name": "x", "goal": 0.0, "others": [],
                      "ego": {"id": "ego", "route": ["o0", "ir0"], "start": 1.0, "speed": 1.0}}},
        "goal",
    ),
    "frequencies": ({"policy_frequency": 7}, "must divide simulation_frequency"),
    "policy too slow": ({"policy_frequency": 1}, "policy_frequency must be >= 5"),
    "acceleration range": ({"acceleration_range": (1.0, 3.0)}, "a_min < 0 < a_max"),
    "not a number": ({"duration": "long"}, "duration must be a positive finite number"),
    "not a bool": ({"randomize": "yes"}, "randomize must be a bool"),
}  # fmt: skip


@pytest.mark.parametrize("kind", list(BAD_CONFIGS))
def test_bad_config_raises(kind: str) -> None:
    config, message = BAD_CONFIGS[kind]
    with pytest.raises(ValueError, match=message):
        make(INTERSECTION, **config)


def test_bad_config_in_reset_options_raises() -> None:
    env = make(INTERSECTION)
    with pytest.raises(ValueError, match="unknown scenario"):
        env.reset(options={"config": {"scenario": "nope"}})


def test_no_highway_env_class_is_mutated() -> None:
    watched = [
        (IDMVehicle, "DISTANCE_WANTED"), (IDMVehicle, "COMFORT_ACC_MAX"),
        (IDMVehicle, "COMFORT_ACC_MIN"), (Vehicle, "LENGTH"), (Vehicle, "WIDTH"),
        (ControlledVehicle, "KP_A"),
    ]  # fmt: skip
    before = [getattr(cls, name) for cls, name in watched]
    metadata = dict(AbstractEnv.metadata)
    env = make(INTERSECTION, simulation_frequency=30, policy_frequency=10)
    rollout(env, seed=0, steps=5)
    assert [getattr(cls, name) for cls, name in watched] == before
    assert dict(AbstractEnv.metadata) == metadata
    assert IntersectionEnv.metadata["render_fps"] == 10
    assert env.unwrapped.metadata["render_fps"] == 10


def test_render_rgb_array_with_overlay() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        env = gym.make(INTERSECTION, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(1, dtype=np.float32))
    plain = env.render()
    assert plain.shape == (600, 600, 3) and plain.dtype == np.uint8
    assert plain.std() > 10  # not a blank (black) frame
    result = risk_shadowing(*env.unwrapped.agents())
    env.unwrapped.set_overlay(result.areas, result.filtered)
    drawn = env.render()
    changed = np.any(drawn != plain, axis=-1)
    assert changed.sum() > 500
    reddish = drawn[changed].astype(int)
    assert np.mean(reddish[:, 0] > reddish[:, 2]) > 0.5
    env.unwrapped.set_overlay(None)
    np.testing.assert_array_equal(env.render(), plain)
    with pytest.raises(ValueError, match="unknown agent ids"):
        env.unwrapped.set_overlay({"bus": shapely.box(0, 0, 1, 1)})
    env.close()


def test_render_human_mode_runs_headless() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        env = gym.make(FOLLOWING, render_mode="human")
    env.reset(seed=0)
    env.step(np.zeros(1, dtype=np.float32))
    assert env.render() is None
    env.close()


def test_overlay_before_first_render_and_cleared_on_reset() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        env = gym.make(FOLLOWING, render_mode="rgb_array")
    env.reset(seed=0)
    env.unwrapped.set_overlay({"front": shapely.box(100, -2, 140, 2)}, ["front"])
    frame = env.render()
    assert frame.shape == (200, 800, 3)
    assert env.unwrapped.viewer.overlay.filtered == {"front"}
    env.reset(seed=0)
    assert not env.unwrapped.viewer.overlay.areas
    env.close()


def test_shadowing_wrapper_accepts_the_env() -> None:
    wrappers = pytest.importorskip("rs_gym.wrappers")
    env = wrappers.RiskShadowingObservation(make(INTERSECTION))
    obs, info = env.reset(seed=0)
    assert "car" in info["filtered"]
    for agent_id in info["filtered"]:
        assert not obs[info["agent_ids"].index(agent_id)].any()
    assert obs[0, 0] == 1.0
    assert env.observation_space.contains(obs)
