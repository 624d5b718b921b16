"""The dense intersection (envs.dense, envs.traffic.FlowRoad): flows, safety, ego, spaces."""

from __future__ import annotations

import copy
import pickle
import time
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import rs_gym  # noqa: F401  (registers the environments)
from envs.dense import (
    DENSE_SCENARIOS,
    EGO_ROUTES,
    FLOW_PRESETS,
    DenseIntersectionEnv,
    background_road,
)
from envs.interactions import pair_geometry
from envs.spaces import FEATURES
from envs.traffic import FlowRoad, flow_tables
from policies.evaluation import cli as evaluate
from policies.evaluation.rollout import EpisodeSpec, make_env
from rs_gym.registration import ENV_IDS, SHORT_NAMES
from rs_gym.wrappers import RiskShadowingObservation

DENSE = "rs_gym/intersection-dense-v0"
DT = 0.05  # [s] the default simulation step (20 Hz)


def make(**config: Any) -> gym.Env:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*", category=DeprecationWarning)
        return gym.make(DENSE, config=config)


def lane_follower(env: gym.Env) -> np.ndarray:
    """An ego that follows the vehicle ahead on its own route and ignores crossing traffic."""
    road: FlowRoad = env.unwrapped.road
    tables, ego, e = road.tables, road.ego, road._ego_cls
    gap, v_lead = np.inf, 0.0
    for k, other in enumerate(road.background):
        c = road._cls[k]
        mapped = other.s - tables.sh_off[e, c, 0]
        half = other.LENGTH / 2
        if (
            ego.s < mapped
            and tables.sh_lo[e, c, 0] - half <= mapped <= tables.sh_hi[e, c, 0] + half
        ):
            g = mapped - ego.s - (other.LENGTH + ego.LENGTH) / 2
            if g < gap:
                gap, v_lead = g, other.speed
    v = ego.speed
    a = 2.0 * (1.0 - (v / 8.0) ** 4)
    if np.isfinite(gap):
        s_star = 2.0 + 1.2 * v + v * (v - v_lead) / (2.0 * np.sqrt(6.0))
        a -= 2.0 * (s_star / max(gap, 0.01)) ** 2
    return env.unwrapped.acceleration_to_action(a)


def run(env: gym.Env, seed: int, policy: Any = None) -> dict[str, Any]:
    env.reset(seed=seed)
    while True:
        action = np.zeros(1, dtype=np.float32) if policy is None else policy(env)
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return info


# -- registration and the API ------------------------------------------------------------


def test_registered_with_a_short_name() -> None:
    assert DENSE in gym.registry and DENSE in ENV_IDS
    assert SHORT_NAMES["dense"] == DENSE
    assert SHORT_NAMES["intersection"] == "rs_gym/intersection-v0"  # not shadowed
    assert isinstance(make().unwrapped, DenseIntersectionEnv)


def test_gymnasium_check_env_without_warnings() -> None:
    env = make(randomize=True, warmup=10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_sb3_check_env_without_warnings() -> None:
    env = make(observation_flatten=True, warmup=10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env.unwrapped, warn=True)
    env = make(warmup=10.0)  # the 2-D rows: only SB3's advice to flatten
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*unconventional shape.*")
        sb3_check_env(env.unwrapped, warn=True)


def test_episodes_are_deterministic_given_the_seed() -> None:
    def rollout(seed: int) -> tuple[np.ndarray, list[tuple]]:
        env = make(randomize=True)
        obs, info = env.reset(seed=seed)
        env.action_space.seed(seed)
        observations, ids = [obs], [info["agent_ids"]]
        for _ in range(60):
            obs, _, terminated, truncated, info = env.step(env.action_space.sample())
            observations.append(obs)
            ids.append(info["agent_ids"])
            if terminated or truncated:
                break
        return np.array(observations), ids

    a, ids_a = rollout(7)
    b, ids_b = rollout(7)
    c, _ = rollout(8)
    assert np.array_equal(a, b) and ids_a == ids_b
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_copies_continue_identically() -> None:
    env = make()
    env.reset(seed=2)
    for _ in range(5):
        env.step(np.zeros(1, dtype=np.float32))
    twins = [copy.deepcopy(env.unwrapped), pickle.loads(pickle.dumps(env.unwrapped))]
    action = np.array([0.3], dtype=np.float32)
    reference = [env.unwrapped.step(action)[0] for _ in range(10)]
    for twin in twins:
        assert all(np.array_equal(twin.step(action)[0], ref) for ref in reference)


# -- the flows ---------------------------------------------------------------------------


def test_spawns_only_where_there_is_room() -> None:
    road = background_road({"flow_rate": (3600.0, 0.0, 0.0, 0.0)}, seed=1)
    waited = False
    for _ in range(int(200 / DT)):
        before = road.spawned
        road.act()
        road.step(DT)
        waited = waited or bool(road._backlog[0])
        if road.spawned > before:
            new = road.background[-1]
            rear = [v for v in road.background[:-1] if v.agent_id.startswith("s")]
            if rear:
                leader = rear[-1]
                gap = leader.s - new.s - (leader.LENGTH + new.LENGTH) / 2
                assert gap >= new.DISTANCE_WANTED - 1e-9, (new.agent_id, gap)
    assert waited and road.spawned > 20  # arrivals waited at the edge for room
    assert not road.background_collisions


def test_vehicles_are_removed_when_they_leave() -> None:
    road = background_road({"flow_rate": (600.0, 300.0, 0.0, 0.0)}, seed=2)
    for _ in range(int(150 / DT)):
        road.act()
        road.step(DT)
        for v in road.background:
            assert v.s - v.LENGTH / 2 <= v.track.length + 1.0
    assert road.left > 10
    assert road.spawned - road.left == len(road.background)
    assert road.vehicles == road.background  # no ego


def test_agent_counts_at_the_default_rate() -> None:
    env = make()
    counts = []
    for seed in range(6):
        _, info = env.reset(seed=seed)
        counts.append(info["agents_present"])
        for step in range(60):
            _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
            if step % 10 == 9:
                counts.append(info["agents_present"])
            if terminated or truncated:
                break
    counts = np.array(counts)
    assert 10 <= np.median(counts) <= 30, counts
    assert np.mean((counts >= 7) & (counts <= 35)) >= 0.8, counts


def test_flow_rate_presets_and_per_approach_rates() -> None:
    assert list(FLOW_PRESETS) == ["light", "medium", "heavy"]
    road = background_road({"flow_rate": (0.0, 0.0, 900.0, 0.0), "truck_share": 1.0}, seed=0)
    for _ in range(int(60 / DT)):
        road.act()
        road.step(DT)
    assert road.spawned > 0
    assert {v.agent_id[0] for v in road.background} == {"n"}
    assert {v.KIND for v in road.background} == {"truck"}


@pytest.mark.slow
def test_an_hour_of_the_densest_traffic_has_no_collision_and_keeps_moving() -> None:
    road = background_road({"flow_rate": "heavy"}, seed=0)
    minutes = []  # vehicles that left in each simulated minute
    start = time.perf_counter()
    for minute in range(60):
        left = road.left
        for _ in range(int(60 / DT)):
            road.act()
            road.step(DT)
        minutes.append(road.left - left)
        assert not road.background_collisions, (minute, road.background_collisions)
    wall = time.perf_counter() - start
    print(f"1 h of heavy traffic: {60 * 60 / DT / wall:.0f} frames/s, {wall:.1f} s")
    assert road.time == pytest.approx(3600.0)
    assert min(minutes[1:]) > 0, minutes  # the flow never stops (no gridlock)
    assert road.left >= 0.9 * road.spawned
    assert road.spawned > 0.9 * 4 * FLOW_PRESETS["heavy"] - road.dropped


def test_swept_corridors_see_the_trucks_swing() -> None:
    # A 12 m truck turning right from the south swings into the east approach's lane at its
    # stop line: the widened centre lines miss it, the swept footprints do not.
    tables = flow_tables()
    south_east = tables.paths[tables.route_of[tables.class_of(("o0", "ir0", "il3", "o3"))]]
    east_west = tables.paths[tables.route_of[tables.class_of(("o3", "ir3", "il1", "o1"))]]
    truck, car = (12.0, 2.5), (4.5, 1.8)
    assert pair_geometry(south_east, truck, east_west, car)[0].zones == ()
    (zone,) = pair_geometry(south_east, truck, east_west, car, swept=True)[0].zones
    assert zone.a_other < 100.0  # on the east approach, before its stop line
    t, c = (
        tables.class_of(("o0", "ir0", "il3", "o3"), "truck"),
        tables.class_of(("o3", "ir3", "il1", "o1")),
    )
    assert tables.conflict[t, c] and tables.hold[c] < zone.a_other


# -- the ego -----------------------------------------------------------------------------


@pytest.mark.parametrize("route", list(EGO_ROUTES))
def test_ego_routes_and_goals(route: str) -> None:
    env = make(ego_route=route, others_yield_to_ego=True, randomize=True)
    spec = DENSE_SCENARIOS[route]
    tables = flow_tables()
    c = tables.class_of(EGO_ROUTES[route])
    assert spec.goal > tables.box_end[c]  # the goal lies past the intersection
    _, info = env.reset(seed=0)
    assert env.unwrapped.road.ego.track.path is tables.paths[tables.route_of[c]]
    for seed in range(2):
        info = run(env, seed, lane_follower)
        assert info["goal_reached"] and not info["crashed"], (route, seed)


def test_others_yield_to_the_ego_only_when_asked() -> None:
    outcomes = {}
    for yielding in (False, True):
        env = make(others_yield_to_ego=yielding, randomize=True)
        outcomes[yielding] = [run(env, seed, lane_follower) for seed in range(6)]
    assert any(info["crashed"] for info in outcomes[False])  # the ego ignores crossers
    assert all(info["goal_reached"] and not info["crashed"] for info in outcomes[True])


def test_followers_keep_a_gap_to_a_stopping_ego() -> None:
    env = make(flow_rate=(900.0, 0.0, 0.0, 0.0), duration=30.0)
    info = run(env, 0, lambda e: np.array([-1.0], dtype=np.float32))  # the ego stops
    assert not info["crashed"] and info["background_collisions"] == 0
    behind = [v for v in env.unwrapped.road.background if v.s < env.unwrapped.road.ego.s]
    assert behind  # a queue formed behind it


# -- the observation ---------------------------------------------------------------------


def test_observation_rows_are_the_nearest_agents() -> None:
    env = make(flow_rate="heavy")
    obs, info = env.reset(seed=4)
    unwrapped = env.unwrapped
    assert obs.shape == (16, len(FEATURES)) and env.observation_space.contains(obs)
    assert env.observation_space.low.min() == -1.0 and env.observation_space.high.max() == 1.0
    for _ in range(20):
        obs, _, _, _, info = env.step(np.zeros(1, dtype=np.float32))
    ids = info["agent_ids"]
    assert len(ids) == 16 and ids[0] == "ego"
    ego, others = unwrapped.agents()
    assert len(others) == info["agents_present"] == len(unwrapped.road.background)
    present = [k for k, key in enumerate(ids) if key is not None]
    np.testing.assert_array_equal(obs[present, 0], 1.0)
    np.testing.assert_array_equal(obs[len(present) :], 0.0)
    by_id = {a.id: a for a in others}
    distance = [np.hypot(*(by_id[key].position - ego.position)) for key in ids[1 : len(present)]]
    assert distance == sorted(distance)
    if len(others) > 15:
        farther = sorted(np.hypot(*(a.position - ego.position)) for a in others)[15:]
        assert distance[-1] <= farther[0] + 1e-9


def test_observation_count_sets_the_rows() -> None:
    env = make(observation_count=4, observation_flatten=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (5 * len(FEATURES),) and len(info["agent_ids"]) == 5


def test_the_shadowing_wrapper_sees_every_agent() -> None:
    env = RiskShadowingObservation(make(flow_rate="heavy"))
    obs, info = env.reset(seed=1)
    for _ in range(10):
        obs, _, _, _, info = env.step(np.zeros(1, dtype=np.float32))
    result = env.last_result
    _, others = env.unwrapped.agents()
    assert set(result.reason) == {a.id for a in others}  # the filter saw all of them
    for k, key in enumerate(info["agent_ids"]):
        if key in info["filtered"]:
            np.testing.assert_array_equal(obs[k], 0.0)
    env.unwrapped.set_overlay(result.areas, result.filtered)  # every present id is valid


def test_render_rgb_array() -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*", category=DeprecationWarning)
        env = gym.make(DENSE, render_mode="rgb_array", config={"warmup": 20.0})
    env.reset(seed=0)
    env.step(np.zeros(1, dtype=np.float32))
    frame = env.render()
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    assert frame.std() > 5.0  # not a blank (black) frame
    env.close()


# -- bad input ---------------------------------------------------------------------------

BAD_VALUES: dict[str, list[Any]] = {
    "ego_route": ["up", 1, None],
    "flow_rate": ["jammed", -1.0, np.nan, 4000.0, (100.0, 100.0), (1, 2, 3, "4"), True, None],
    "truck_share": [-0.1, 1.5, np.nan, "some"],
    "turn_shares": [(1.0, 0.0), (0.0, 0.0, 0.0), (1.0, -1.0, 1.0), "straight", (np.inf, 1, 1)],
    "car_speed_range": [(0.0, 5.0), (9.0, 8.0), (5.0, 50.0), 8.0, (np.nan, 9.0)],
    "truck_speed_range": [(-1.0, 5.0), (6.0,), None],
    "warmup": [-1.0, np.inf, "40", None],
    "observation_count": [0, -3, 2.5, "15", True, 1000],
    "followers_respect_ego": [1, "yes", None],
}
CASES = [(key, value) for key, values in BAD_VALUES.items() for value in values]


@pytest.mark.parametrize(("key", "value"), CASES, ids=[f"{k}={v!r}" for k, v in CASES])
def test_bad_config_value_raises_naming_the_key(key: str, value: Any) -> None:
    with pytest.raises(ValueError, match=key):
        make(**{key: value})


def test_bad_config_written_directly_raises_at_reset() -> None:
    env = make(warmup=0.0)
    env.unwrapped.config["truck_share"] = 2.0
    with pytest.raises(ValueError, match="truck_share"):
        env.reset(seed=0)


def test_scenario_is_not_a_key_of_the_dense_env() -> None:
    with pytest.raises(ValueError, match="scenario"):
        make(scenario="crossing")
    assert "scenario" not in DenseIntersectionEnv.default_config()


def test_unknown_background_road_key_raises() -> None:
    with pytest.raises(ValueError, match="flow_rat"):
        background_road({"flow_rat": 300.0})


# -- evaluate.py -------------------------------------------------------------------------


def test_evaluate_cli_knows_the_dense_env() -> None:
    assert evaluate.parse_args(["--out", "/tmp/rs_gym_dense_cli"]).envs == [
        "intersection",
        "following",
    ]  # the default run is unchanged
    args = evaluate.parse_args(["--envs", "dense", "--out", "/tmp/rs_gym_dense_cli"])
    assert args.scenarios == list(EGO_ROUTES)
    specs = evaluate.episode_specs(args)
    assert {(s.env, s.scenario) for s in specs} == {("dense", r) for r in EGO_ROUTES}
    env = make_env(EpisodeSpec("dense", "left", "risk-maps", 0, randomize=True))
    assert env.unwrapped.config["ego_route"] == "left" and env.unwrapped.config["randomize"]
