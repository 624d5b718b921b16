"""Risk shadowing on stock highway-env environments (envs.stock)."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import highway_env  # noqa: F401  (registers the stock ids)
import numpy as np
import pandas as pd
import pytest

import rs_gym
from envs.stock import EGO_ID, StockScene, StockShadowingObservation, check_observation, wrap
from rs_gym.wrappers import RiskShadowingObservation

# (env id, random steps of the rollout test): stock envs cost 10-180 ms a step.
STOCK_ENVS = [
    ("intersection-v0", 60),
    ("intersection-v1", 30),
    ("roundabout-v0", 60),
    ("highway-v0", 20),
    ("merge-v0", 60),
]
IDS = [env_id for env_id, _ in STOCK_ENVS]
CHECKED: list[bool] = []  # whether check_step could rebuild the rows (see expected_rows)


class RecordRaw(gym.Wrapper):
    """Keeps the raw observation of the inner env (before any blanking)."""

    def reset(self, **kwargs: Any) -> Any:
        obs, info = self.env.reset(**kwargs)
        self.raw = obs
        return obs, info

    def step(self, action: Any) -> Any:
        out = self.env.step(action)
        self.raw = out[0]
        return out


def make(env_id: str, **kwargs: Any) -> StockShadowingObservation:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        return wrap(RecordRaw(gym.make(env_id, **kwargs)))


def expected_rows(env: StockShadowingObservation, row_ids: list[str | None]) -> np.ndarray | None:
    """Rebuild the raw observation from the row ids (independently of StockScene.row_ids)."""
    obs_type = env.unwrapped.observation_type
    objects = env.scene.objects()
    if any(key is not None and key not in objects for key in row_ids):
        return None  # a row's vehicle left the road after the observation (intersection-v0)
    observer = obs_type.observer_vehicle
    origin = None if obs_type.absolute else observer
    records = [observer.to_dict()]
    records += [
        objects[key].to_dict(origin, observe_intentions=obs_type.observe_intentions)
        for key in row_ids[1:]
        if key is not None
    ]
    df = pd.DataFrame.from_records(records)[obs_type.features]
    if obs_type.normalize:
        df = obs_type.normalize_obs(df)
    rows = np.zeros((obs_type.vehicles_count, len(obs_type.features)))
    rows[: len(df)] = df.to_numpy()
    return rows.astype(np.float32)


def check_step(env: StockShadowingObservation, obs: np.ndarray, info: dict[str, Any]) -> None:
    ids = info["agent_ids"]
    raw = env.env.raw
    assert ids[0] == EGO_ID
    assert len(ids) == len(obs)
    present = [key for key in ids if key is not None]
    assert len(set(present)) == len(present)
    # the rows are the vehicles the ids name, in highway-env's order
    expected = expected_rows(env, ids)
    if expected is not None:  # nothing moved since the observation: the same numbers
        np.testing.assert_allclose(raw, expected, atol=1e-6)
    CHECKED.append(expected is not None)
    result = env.last_result
    assert result is not None
    assert info["filtered"] == [key for key in ids if key in result.filtered]
    for row, key in enumerate(ids):
        if key in result.filtered:
            assert not obs[row].any()
        else:
            np.testing.assert_array_equal(obs[row], raw[row])
    assert obs in env.observation_space


@pytest.mark.parametrize("env_id", IDS)
def test_reset_and_step_map_rows_to_vehicles(env_id: str) -> None:
    env = make(env_id)
    obs, info = env.reset(seed=0)
    check_step(env, obs, info)
    for _ in range(3):
        obs, _, terminated, truncated, info = env.step(env.action_space.sample())
        check_step(env, obs, info)
        if terminated or truncated:
            break


@pytest.mark.parametrize(("env_id", "steps"), STOCK_ENVS, ids=IDS)
def test_random_rollout_without_exceptions(env_id: str, steps: int) -> None:
    env = make(env_id)
    env.action_space.seed(1)
    obs, info = env.reset(seed=1)
    filtered = 0
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(env.action_space.sample())
        check_step(env, obs, info)
        filtered += len(info["filtered"])
        if terminated or truncated:
            obs, info = env.reset()
    assert filtered > 0  # the filter does something on every stock env
    assert sum(CHECKED[-steps:]) >= steps // 2  # the rows were rebuilt at most steps


def test_ids_are_stable_and_reproducible() -> None:
    env = make("intersection-v0")
    env.reset(seed=4)
    first = {key: id(obj) for key, obj in env.scene.objects().items()}
    env.step(env.action_space.sample())
    after = {key: id(obj) for key, obj in env.scene.objects().items()}
    for key in set(first) & set(after):
        assert first[key] == after[key]
    _, info = env.reset(seed=4)
    again = make("intersection-v0")
    _, info_again = again.reset(seed=4)
    assert info["agent_ids"] == info_again["agent_ids"]


def test_negative_speeds_are_clipped() -> None:
    env = make("highway-v0")
    env.reset(seed=0)
    vehicle = env.unwrapped.road.vehicles[1]
    vehicle.speed = -2.0
    key = env.scene.id_of(vehicle)
    _, others = env.scene.agents()
    assert next(a for a in others if a.id == key).speed == 0.0


def test_paths_without_route_and_during_lane_changes() -> None:
    env = make("highway-v0")
    env.reset(seed=0)
    road = env.unwrapped.road
    vehicle = road.vehicles[1]
    assert vehicle.route is None
    _from, _to, lane = vehicle.lane_index
    target = (_from, _to, lane - 1 if lane > 0 else lane + 1)
    vehicle.target_lane_index = target
    path = env.scene.path_of(vehicle)
    centre = road.network.get_lane(target).position(50.0, 0.0)
    np.testing.assert_allclose(path.position(path.project(centre)), centre, atol=1e-9)


def test_exhausted_route_and_junction_lanes() -> None:
    env = make("intersection-v0")
    env.reset(seed=2)
    vehicle = env.unwrapped.road.vehicles[1]
    vehicle.route = []
    assert env.scene.lanes_of(vehicle)[0] == tuple(vehicle.target_lane_index)
    ego, others = env.scene.agents()
    assert all(a.path.length > 100.0 for a in others)
    # the path never turns back onto an approach (no U-turn after the exit lane)
    for agent in [ego, *others]:
        heading = np.arctan2(agent.path.directions[:, 1], agent.path.directions[:, 0])
        turn = np.abs(np.angle(np.exp(1j * (heading[-1] - heading[0]))))
        assert turn < np.pi * 0.75


def test_merge_obstacle_is_a_standing_agent() -> None:
    env = make("merge-v0")
    env.reset(seed=0)
    _, others = env.scene.agents()
    obstacles = [a for a in others if a.kind == "obstacle"]
    assert [a.id for a in obstacles] == ["o1"]
    assert obstacles[0].speed == 0.0


@pytest.mark.parametrize(
    ("observation", "match"),
    [
        ({"type": "Kinematics", "order": "shuffled"}, r'\["order"\].*"sorted"'),
        ({"type": "OccupancyGrid"}, r'"type": "Kinematics"'),
    ],
    ids=["shuffled", "occupancy-grid"],
)
def test_refuses_unmappable_observations(observation: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make("highway-v0", config={"observation": observation})


def test_refuses_shuffled_after_a_reconfiguring_reset() -> None:
    env = make("merge-v0")
    config = {"observation": {"type": "Kinematics", "order": "shuffled"}}
    with pytest.raises(ValueError, match="shuffled"):
        env.reset(seed=0, options={"config": config})
    with pytest.raises(ValueError, match="shuffled"):
        check_observation(env)


def test_make_kwargs_need_an_id() -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        env = gym.make("merge-v0")
    with pytest.raises(ValueError, match="env id"):
        wrap(env, render_mode="rgb_array")


def test_callables_match_a_direct_filter_call() -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        env = gym.make("roundabout-v0")
    scene = StockScene(env)
    wrapped = RiskShadowingObservation(env, agents=scene.agents, row_ids=scene.row_ids)
    _, info = wrapped.reset(seed=3)
    ego, others = scene.agents()
    expected = rs_gym.risk_shadowing(ego, others).filtered
    assert set(info["filtered"]) == set(expected) & set(info["agent_ids"])
