"""Risk shadowing on stock highway-env environments (envs.stock)."""

from __future__ import annotations

import dataclasses
import warnings
from typing import Any

import gymnasium as gym
import highway_env  # noqa: F401  (registers the stock ids)
import numpy as np
import pandas as pd
import pytest
from highway_env.vehicle.controller import ControlledVehicle

import rs_gym
from envs.stock import (
    EGO_ID,
    LANE_CHANGE_TAU,
    SINGLE_PATH_CONFIG,
    STEERING_FRACTIONS,
    STOCK_BEHAVIOUR,
    STOCK_CONFIG,
    StockScene,
    StockShadowingObservation,
    check_observation,
    ego_changes_lanes,
    ego_speed_model,
    ego_steering_range,
    lane_change_weight,
    steering_arc,
    wrap,
)
from rs_gym import Agent, ShadowingConfig
from rs_gym.behaviour import BehaviourModel
from rs_gym.examples import straight_path, truck_example
from rs_gym.multipath import risk_shadowing_hypotheses, risk_shadowing_multipath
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


def make(env_id: str, lane_changes: bool = True, **kwargs: Any) -> StockShadowingObservation:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        return wrap(RecordRaw(gym.make(env_id, **kwargs)), lane_changes=lane_changes)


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
    filtered = env.filtered_ids
    result = env.last_hypotheses if env.lane_changes else env.last_result
    assert result is not None and result.filtered == filtered
    assert info["filtered"] == [key for key in ids if key in filtered]
    for row, key in enumerate(ids):
        if key in filtered:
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
    obs, info = env.reset(seed=1)
    env.action_space.seed(1)  # after the reset: highway-env builds a new space at every reset
    filtered = 0
    for step in range(steps):
        obs, _, terminated, truncated, info = env.step(env.action_space.sample())
        check_step(env, obs, info)
        filtered += len(env.filtered_ids)  # the scene's, observed or not (highway-v0: 50)
        if terminated or truncated:
            obs, info = env.reset()
            env.action_space.seed(2 + step)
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
    with pytest.raises(ValueError, match="ego_speed_model"):  # fails closed: no ego bounds
        RiskShadowingObservation(env, agents=scene.agents, row_ids=scene.row_ids)
    wrapped = RiskShadowingObservation(
        env, agents=scene.agents, row_ids=scene.row_ids, ego_behaviour="constant_speed"
    )
    _, info = wrapped.reset(seed=3)
    ego, others = scene.agents()
    expected = rs_gym.risk_shadowing(ego, others).filtered
    assert set(info["filtered"]) == set(expected) & set(info["agent_ids"])


# -- lane-change and behaviour hypotheses ------------------------------------------------


@pytest.mark.parametrize("env_id", IDS)
def test_reset_and_step_without_hypotheses(env_id: str) -> None:
    env = make(env_id, lane_changes=False)
    obs, info = env.reset(seed=0)
    check_step(env, obs, info)
    # rs_gym.risk_shadowing lifts no stop under a behaviour model: the stops last
    assert env.last_hypotheses is None and env.config == SINGLE_PATH_CONFIG
    assert SINGLE_PATH_CONFIG == dataclasses.replace(STOCK_CONFIG, expiring_shadows=False)
    obs, _, _, _, info = env.step(env.action_space.sample())
    check_step(env, obs, info)
    ego, others = env.scene.agents()
    assert env.filtered_ids == rs_gym.risk_shadowing(ego, others, SINGLE_PATH_CONFIG).filtered


def test_highway_vehicle_gets_a_path_into_each_adjacent_lane() -> None:
    env = make("highway-v0")
    env.reset(seed=0)
    road = env.unwrapped.road
    _, others = env.scene.hypotheses()
    objects = env.scene.objects()
    middle = next(
        h for h in others if len(road.network.side_lanes(objects[h[0].id].lane_index)) == 2
    )
    vehicle = objects[middle[0].id]
    assert len(middle) == 3  # its lane, the lane to its left and the one to its right
    assert {h.id for h in middle} == {middle[0].id}
    assert env.scene.id_of(vehicle) == middle[0].id
    for hypothesis, side in zip(
        middle[1:], road.network.side_lanes(vehicle.lane_index), strict=True
    ):
        np.testing.assert_allclose(hypothesis.position, vehicle.position, atol=1e-6)
        lane = road.network.get_lane(side)
        scale = max(hypothesis.speed, 5.0) * LANE_CHANGE_TAU
        path = hypothesis.path
        start_lat = lane.local_coordinates(path.position(0.0))[1]
        half = lane.local_coordinates(path.position(2.0 * scale))[1]
        end = lane.local_coordinates(path.position(6.0 * scale + 20.0))[1]
        assert abs(start_lat) == pytest.approx(lane.width_at(0.0), abs=0.1)  # starts in its lane
        assert abs(end) < 1e-6  # ... ends on the neighbouring lane's centre line
        # a smooth shift: after two time constants 59 % done (highway-env: about 0.6 s)
        assert abs(half) == pytest.approx(abs(start_lat) * (1 - lane_change_weight(2.0)), abs=0.05)


def test_merging_vehicle_may_change_lanes_from_a_later_lane_of_its_path() -> None:
    # merge-v0's merging lane ('j','k') -> sine ('k','b') -> ('b','c',2) has no neighbour
    # until ('b','c',2), where the vehicle must change into ('b','c',1) before the obstacle
    env = make("merge-v0")
    env.reset(seed=0)
    road = env.unwrapped.road
    objects = env.scene.objects()
    _, others = env.scene.hypotheses()
    merging = next(h for h in others if objects[h[0].id].lane_index[:2] == ("j", "k"))
    vehicle = objects[merging[0].id]
    assert env.scene.lanes_of(vehicle)[-1] == ("b", "c", 2)
    assert len(merging) == 2  # its lane, and the change from ('b','c',2) into ('b','c',1)
    main, change = merging
    np.testing.assert_allclose(change.position, main.position, atol=1e-6)
    start = road.network.get_lane(("b", "c", 2)).position(0.0, 0.0)
    s_start = float(change.path.project(start))
    # the same path up to the start of ('b','c',2) ...
    for s in np.linspace(0.0, s_start, 7):
        np.testing.assert_allclose(
            change.path.position(s), main.path.position(main.s + s), atol=1e-6
        )
    # ... then a shift onto ('b','c',1), which it follows on into ('c','d',1)
    target = road.network.get_lane(("b", "c", 1))
    assert abs(target.local_coordinates(change.path.position(s_start + 60.0))[1]) < 1e-6
    after = road.network.get_lane(("c", "d", 1))
    assert abs(after.local_coordinates(change.path.position(s_start + 100.0))[1]) < 1e-6
    # a forbidden lane is never changed into: no vehicle gets a path into the merging lane
    for hypotheses in others:
        for h in hypotheses[1:]:
            lane = road.network.get_lane(("b", "c", 2))
            s_lane = float(h.path.project(lane.position(40.0, 0.0)))
            _, lateral = lane.local_coordinates(h.path.position(s_lane))
            assert abs(lateral) > 1.0 or hypotheses is merging


def test_lane_change_weight_is_smooth() -> None:
    x = np.linspace(-1.0, 8.0, 91)
    w = lane_change_weight(x)
    assert w[0] == 0.0 and np.all(np.diff(w) >= 0.0) and w[-1] > 0.99
    assert lane_change_weight(np.array([1e-3]))[0] < 1e-6  # no lateral speed at the start


def test_vehicle_changing_lanes_shifts_from_where_it_is() -> None:
    env = make("highway-v0")
    env.reset(seed=0)
    road = env.unwrapped.road
    vehicle = road.vehicles[1]
    _from, _to, lane = vehicle.lane_index
    vehicle.target_lane_index = (_from, _to, lane - 1 if lane > 0 else lane + 1)
    _, others = env.scene.hypotheses()
    main = next(h for h in others if h[0].id == env.scene.id_of(vehicle))[0]
    np.testing.assert_allclose(main.position, vehicle.position, atol=1e-6)
    target = road.network.get_lane(vehicle.target_lane_index)
    assert abs(target.local_coordinates(main.path.position(main.s + 60.0))[1]) < 1e-6


def test_ego_keeps_one_path_and_objects_one() -> None:
    env = make("merge-v0")
    env.reset(seed=0)
    ego, others = env.scene.hypotheses()
    assert ego.id == EGO_ID and isinstance(ego, Agent)
    assert [len(h) for h in others if h[0].kind == "obstacle"] == [1]
    assert max(len(h) for h in others) > 1
    assert [h[0].id for h in others] == [a.id for a in env.scene.agents()[1]]


def test_ego_lane_change_hypotheses() -> None:
    env = make("highway-v0")
    env.reset(seed=0)
    egos, others = env.scene.hypotheses(ego_lane_changes=True)
    ego, _ = env.scene.hypotheses()
    assert isinstance(egos, tuple) and isinstance(ego, Agent)
    assert egos[0] == ego and {e.id for e in egos} == {EGO_ID}
    vehicle = env.scene.ego_vehicle
    network = env.unwrapped.road.network
    sides = [s for s in network.side_lanes(vehicle.target_lane_index)]
    assert len(egos) == 1 + len(sides) > 1
    for agent, side in zip(egos[1:], sides, strict=True):
        lane = network.get_lane(side)
        assert abs(lane.local_coordinates(agent.path.position(agent.s + 60.0))[1]) < 1e-6
    # the ego's lanes only widen the ego's area: the filter keeps at least as much
    plain = risk_shadowing_hypotheses(ego, others, STOCK_CONFIG)
    wide = risk_shadowing_hypotheses(egos, others, STOCK_CONFIG)
    assert set(wide.filtered) <= set(plain.filtered)
    assert len(wide.paths[EGO_ID]) == len(egos)


def test_ego_changing_lanes_shifts_from_where_it_is() -> None:
    env = make("highway-v0")
    env.reset(seed=0)
    vehicle = env.scene.ego_vehicle
    _from, _to, lane = vehicle.lane_index
    vehicle.target_lane_index = (_from, _to, lane - 1 if lane > 0 else lane + 1)
    ego, _ = env.scene.hypotheses()
    assert isinstance(ego, Agent)
    np.testing.assert_allclose(ego.position, vehicle.position, atol=1e-6)
    target = env.unwrapped.road.network.get_lane(vehicle.target_lane_index)
    assert abs(target.local_coordinates(ego.path.position(ego.s + 60.0))[1]) < 1e-6


@pytest.mark.parametrize(
    ("env_id", "expected"),
    [
        ("intersection-v0", False),
        ("intersection-v1", True),
        ("roundabout-v0", True),
        ("highway-v0", True),
        ("merge-v0", True),
    ],
)
def test_ego_lane_changes_follow_the_action_type(env_id: str, expected: bool) -> None:
    env = make(env_id)
    assert ego_changes_lanes(env) is expected
    assert env.ego_lane_changes is expected
    obs, info = env.reset(seed=1)
    check_step(env, obs, info)
    ego_paths = env.last_hypotheses.paths[EGO_ID]
    assert len(ego_paths) >= 1 and (expected or len(ego_paths) == 1)
    assert make(env_id, lane_changes=False).ego_lane_changes is False


@pytest.mark.parametrize("steering", [0.0, 0.4, -1.0])
def test_steering_arc_is_what_highway_envs_bicycle_drives(steering: float) -> None:
    from highway_env.vehicle.kinematics import Vehicle

    vehicle = Vehicle(None, [3.0, -2.0], heading=0.7, speed=8.0)
    arc = steering_arc(
        vehicle.position, vehicle.heading, steering, 60.0, vehicle_length=vehicle.LENGTH
    )
    dt = 1.0 / 300.0  # highway-env's own integration (Euler), finer than its 15 Hz
    for k in range(1, 301):
        vehicle.act({"acceleration": 0.0, "steering": steering})
        vehicle.step(dt)
        if k % 30 == 0:  # the exact circle, within Euler's first-order error (1-3 cm)
            np.testing.assert_allclose(arc.position(8.0 * k * dt), vehicle.position, atol=0.05)


def test_ego_steering_follows_the_action_type() -> None:
    env = make("intersection-v1")
    assert ego_steering_range(env) == pytest.approx((-np.pi / 3, np.pi / 3))
    assert env.ego_steering == ego_steering_range(env)
    obs, info = env.reset(seed=1)
    check_step(env, obs, info)
    paths = env.last_hypotheses.paths[EGO_ID]
    assert len(paths) == 1 + len(STEERING_FRACTIONS)  # its lane, and the arcs
    ego = env.scene.ego_vehicle
    for arc in paths[1:]:
        np.testing.assert_allclose(arc.position, ego.position, atol=1e-9)
    # the middle arc runs straight on along the ego's heading
    straight = paths[1 + STEERING_FRACTIONS.index(0.0)]
    direction = straight.path.position(10.0) - straight.path.position(0.0)
    np.testing.assert_allclose(
        direction / 10.0, [np.cos(ego.heading), np.sin(ego.heading)], atol=1e-9
    )
    assert make("intersection-v1", lane_changes=False).ego_steering is None
    assert wrap("intersection-v1", ego_steering=False).ego_steering is None
    for env_id in ("intersection-v0", "highway-v0"):  # lane changes are not steering
        assert ego_steering_range(make(env_id)) is None and make(env_id).ego_steering is None


def test_ego_steering_is_refused_where_it_cannot_be() -> None:
    with pytest.raises(ValueError, match="does not set a steering angle"):
        wrap("intersection-v0", ego_steering=True)
    with pytest.raises(ValueError, match="ego_steering=True needs lane_changes=True"):
        wrap("intersection-v1", lane_changes=False, ego_behaviour=None, ego_steering=True)
    with pytest.raises(ValueError, match="ego_steering must be True, False or 'auto'"):
        wrap("intersection-v1", ego_steering="on")  # type: ignore[arg-type]


def test_ego_lane_changes_need_the_hypotheses_filter() -> None:
    with pytest.raises(ValueError, match="ego_lane_changes=True needs lane_changes=True"):
        wrap("highway-v0", lane_changes=False, ego_lane_changes=True)
    with pytest.raises(ValueError, match="ego_lane_changes must be True, False or 'auto'"):
        wrap("highway-v0", ego_lane_changes="yes")  # type: ignore[arg-type]
    assert wrap("highway-v0", ego_lane_changes=False).ego_lane_changes is False


def test_single_paths_equal_risk_shadowing() -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        env = gym.make("intersection-v0")
    scene = StockScene(env)
    env.reset(seed=5)
    env.action_space.seed(5)
    for _ in range(3):
        ego, others = scene.agents()
        for config in (
            ShadowingConfig(),
            ShadowingConfig(expiring_shadows=True),
            SINGLE_PATH_CONFIG,
        ):
            single = rs_gym.risk_shadowing(ego, others, config)
            multi = risk_shadowing_hypotheses(ego, others, config)
            assert multi.filtered == single.filtered
            assert multi.reason == dict(single.reason)
        # the default lifts stops: it only lengthens the areas of the lasting ones
        lifted = risk_shadowing_hypotheses(ego, others, STOCK_CONFIG)
        assert set(lifted.filtered) <= set(
            risk_shadowing_hypotheses(ego, others, SINGLE_PATH_CONFIG).filtered
        )
        env.step(env.action_space.sample())


def _swerving_car(car: Agent) -> Agent:
    return Agent("car", straight_path((-60.0, 0.0), (0.0, -16.0)), s=0.0, speed=car.speed)


@pytest.mark.parametrize("behaviour", [None, BehaviourModel(brake=4.0, speed_up=2.0)])
def test_hypotheses_never_filter_what_the_enumeration_keeps(
    behaviour: BehaviourModel | None,
) -> None:
    ego, (car, truck) = truck_example()
    x, y = truck.position
    away = Agent("truck", straight_path((x, y), (x, y + 100.0)), s=0.0, speed=8.0, length=12.0)
    config = ShadowingConfig(behaviour=behaviour)
    for others in (
        [car, truck],
        [[car, _swerving_car(car)], truck],
        [car, [truck, away]],
        [[car, _swerving_car(car)], [truck, away]],
    ):
        fast = risk_shadowing_hypotheses(ego, others, config)
        joint = risk_shadowing_multipath(ego, others, config)
        assert set(fast.filtered) <= set(joint.filtered)
        assert set(fast.relevant) | set(fast.filtered) == {"car", "truck"}
        for key in fast.relevant:
            assert fast.witness[key] < len(fast.paths[key])
    assert risk_shadowing_hypotheses(ego, [car, [truck, away]], config).reason["car"] == (
        "relevant"
    )


def test_hypotheses_reject_bad_input() -> None:
    ego, (car, truck) = truck_example()
    with pytest.raises(ValueError, match="must share its id"):
        risk_shadowing_hypotheses(ego, [[car, truck]])
    with pytest.raises(ValueError, match="duplicate agent id"):
        risk_shadowing_hypotheses(ego, [car, car])


def test_expiring_shadows_need_the_hypotheses_filter() -> None:
    assert STOCK_CONFIG.expiring_shadows  # the default
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        env = wrap(RecordRaw(gym.make("intersection-v0")))
    obs, info = env.reset(seed=0)
    check_step(env, obs, info)
    assert env.last_hypotheses is not None and env.last_hypotheses.config.expiring_shadows
    # one path per vehicle with expiring shadows: the base wrapper runs the hypotheses filter
    single = wrap("intersection-v0", STOCK_CONFIG, lane_changes=False, ego_behaviour=None)
    single.reset(seed=0)
    assert single.last_result is not None and single.last_result.config.expiring_shadows


def test_ego_speed_hypotheses_keep_what_a_pulling_away_ego_meets() -> None:
    ego = Agent("ego", straight_path((0.0, -10.0), (0.0, 100.0)), s=0.0, speed=0.0)
    car = Agent("car", straight_path((-40.0, 0.0), (100.0, 0.0)), s=0.0, speed=10.0)
    assert risk_shadowing_hypotheses(ego, [car], STOCK_CONFIG).reason["car"] == "out_of_reach"
    moving = risk_shadowing_hypotheses(ego, [car], STOCK_CONFIG, ego_behaviour=STOCK_BEHAVIOUR)
    assert moving.relevant == ("car",)
    assert moving.reachability["ego"][0][1] > 10.0  # the ego's area runs past the crossing


def test_wrapper_with_ego_speed_hypotheses() -> None:
    env = wrap("intersection-v0", ego_behaviour=STOCK_BEHAVIOUR)
    _, info = env.reset(seed=3)
    plain = wrap("intersection-v0", ego_behaviour=None)
    _, plain_info = plain.reset(seed=3)
    assert set(info["filtered"]) <= set(plain_info["filtered"])  # never filters more
    auto = wrap("intersection-v0")
    assert auto.ego_behaviour == ego_speed_model(auto)  # "auto": from the action type
    assert wrap("intersection-v0", lane_changes=False).ego_behaviour is None
    with pytest.raises(ValueError, match="lane_changes"):
        wrap("intersection-v0", lane_changes=False, ego_behaviour=STOCK_BEHAVIOUR)
    with pytest.raises(ValueError, match="ego_behaviour must be a BehaviourModel, None or 'auto'"):
        wrap("intersection-v0", ego_behaviour="stock")  # type: ignore[arg-type]


@pytest.mark.parametrize("env_id", ["intersection-v0", "roundabout-v0", "highway-v0"])
def test_the_egos_speed_model_bounds_every_target_speed_sequence(env_id: str) -> None:
    """Whatever DiscreteMetaAction sequence a policy sends, from any decision on the ego's
    speed stays within the model's speed-up and braking and it covers no more ground than
    the speed-up hypothesis: highway-env's MDPVehicle, stepped as AbstractEnv._simulate does
    (the action at the first frame, Road.act and Road.step at every frame)."""
    from highway_env.road.road import Road, RoadNetwork

    from rs_gym.behaviour import hypothesis_arclength

    env = gym.make(env_id)
    model = ego_speed_model(env)
    action_type = env.unwrapped.action_type
    config = env.unwrapped.config
    frames = int(config["simulation_frequency"] // config["policy_frequency"])
    dt = 1.0 / config["simulation_frequency"]
    top = float(np.max(action_type.target_speeds))
    assert model.top_speed == top and model.speed_up == model.pull_away >= model.brake
    speed_up = model.hypotheses(Agent("ego", straight_path((0, 0), (1, 0)), s=0.0, speed=1.0))
    assert speed_up[-1].acceleration == model.speed_up  # the standing ego pulls away as fast
    rng = np.random.default_rng(0)
    road = Road(RoadNetwork.straight_road_network(lanes=1, length=1e5))
    tightest = np.inf
    for trial in range(24):
        start = 0.0 if trial < 4 else rng.uniform(0.0, top)
        vehicle = action_type.vehicle_class(road, [0.0, 0.0], heading=0.0, speed=start)
        road.vehicles = [vehicle]
        odometer, speeds, decisions = [0.0], [vehicle.speed], []
        for _ in range(10):
            decisions.append(len(odometer) - 1)
            p = (1.0, 0.0, 0.0) if trial % 4 == 0 else (0.6, 0.25, 0.15)
            vehicle.act(str(rng.choice(["FASTER", "IDLE", "SLOWER"], p=p)))
            for _ in range(frames):
                road.act()
                x = vehicle.position[0]
                road.step(dt)
                odometer.append(odometer[-1] + vehicle.position[0] - x)
                speeds.append(vehicle.speed)
        odometer_, speeds_ = np.array(odometer), np.array(speeds)
        for k in decisions:
            v, t = speeds_[k], dt * np.arange(len(odometer_) - k)
            ahead = hypothesis_arclength([0.0], [v], [model.speed_up], [top], t)[0]
            travelled = odometer_[k:] - odometer_[k]
            assert np.all(travelled <= ahead + 1e-9)
            assert np.all(speeds_[k:] <= np.minimum(v + model.speed_up * t, top) + 1e-9)
            assert np.all(speeds_[k:] >= v - model.brake * t - 1e-9)
            tightest = min(tightest, float(np.min(ahead[1:] - travelled[1:])))
    assert tightest < 0.5  # the bound is close: FASTER at every decision nearly reaches it


def test_the_egos_speed_model_follows_the_action_type() -> None:
    continuous = gym.make("intersection-v1")
    model = ego_speed_model(continuous)  # ContinuousAction: -5 to 5 m/s^2, MAX_SPEED 40 m/s
    assert (model.speed_up, model.brake, model.top_speed) == (5.0, 5.0, 40.0)
    action = dict(continuous.unwrapped.config["action"])
    action.update(acceleration_range=[-3.0, 2.0], speed_range=[0.0, 12.0])
    model = ego_speed_model(gym.make("intersection-v1", config={"action": action}))
    assert (model.speed_up, model.pull_away, model.brake, model.top_speed) == (2.0, 2.0, 3.0, 12.0)
    lateral_only = {"type": "DiscreteMetaAction", "longitudinal": False, "lateral": True}
    assert ego_speed_model(gym.make("highway-v0", config={"action": lateral_only})) is (
        STOCK_BEHAVIOUR
    )
    slow = {"type": "DiscreteMetaAction", "longitudinal": True, "target_speeds": [2.0, 4.0]}
    model = ego_speed_model(gym.make("highway-v0", config={"action": slow}))
    kp_a = ControlledVehicle.KP_A  # a standstill is nearest 2 m/s: FASTER sets 4 m/s
    assert (model.speed_up, model.brake, model.top_speed) == (4.0 * kp_a, 2.0 * kp_a, 4.0)


# -- Agent.acceleration: highway-env's applied longitudinal acceleration --------------------


def test_agents_carry_the_applied_acceleration() -> None:
    """Ego (MDPVehicle), IDMVehicles and every hypothesis copy: vehicle.action['acceleration']."""
    from highway_env.vehicle.behavior import IDMVehicle
    from highway_env.vehicle.controller import MDPVehicle

    env = make("intersection-v0")
    env.reset(seed=0)
    env.step(2)  # FASTER: the ego's speed controller accelerates
    objects = env.scene.objects()
    ego, others = env.scene.agents()
    assert isinstance(objects[EGO_ID], MDPVehicle)
    assert ego.acceleration == objects[EGO_ID].action["acceleration"]
    assert all(isinstance(objects[a.id], IDMVehicle) for a in others)
    for agent in others:
        assert agent.acceleration == float(objects[agent.id].action["acceleration"])
        assert np.isfinite(agent.acceleration)
        assert abs(agent.acceleration) <= IDMVehicle.ACC_MAX + 1e-9  # IDM clips its command
    assert any(a.acceleration != 0.0 for a in others)
    _, hypotheses = env.scene.hypotheses()
    by_id = {a.id: a.acceleration for a in others}
    for options in hypotheses:
        assert {o.acceleration for o in options} == {by_id[options[0].id]}


def test_applied_acceleration_is_what_moved_the_vehicle() -> None:
    """Vehicle.step integrates action['acceleration'] (after its clipping) into the speed."""
    from highway_env.vehicle.kinematics import Vehicle

    env = make("highway-v0")
    env.reset(seed=0)
    road = env.unwrapped.road
    plain = Vehicle(road, road.vehicles[1].position + np.array([0.0, 40.0]), speed=10.0)
    road.vehicles.append(plain)
    plain.act({"acceleration": 2.0, "steering": 0.0})
    plain.step(0.1)
    assert plain.speed == pytest.approx(10.2)
    agent = next(a for a in env.scene.agents()[1] if a.id == env.scene.id_of(plain))
    assert agent.acceleration == 2.0
    plain.crashed = True
    plain.step(0.1)  # highway-env brakes a crashed vehicle with -speed
    agent = next(a for a in env.scene.agents()[1] if a.id == env.scene.id_of(plain))
    assert agent.acceleration == pytest.approx(-10.2)


@pytest.mark.parametrize(
    "action",
    [
        None,
        "IDLE",
        {},
        {"steering": 0.1},
        {"acceleration": float("nan")},
        {"acceleration": float("inf")},
        {"acceleration": "fast"},
        {"acceleration": None},
    ],
    ids=["none", "string", "empty", "no-key", "nan", "inf", "text", "null"],
)
def test_missing_or_non_finite_acceleration_is_zero(action: Any) -> None:
    from envs.stock import applied_acceleration

    class Bare:
        pass

    vehicle = Bare()
    vehicle.action = action  # type: ignore[attr-defined]
    assert applied_acceleration(vehicle) == 0.0
    assert applied_acceleration(Bare()) == 0.0
    env = make("intersection-v0")
    env.reset(seed=0)
    env.unwrapped.road.vehicles[1].action = action
    _, others = env.scene.agents()  # Agent validation would raise on NaN/inf
    assert all(np.isfinite(a.acceleration) for a in others)


def test_stock_behaviour_ignores_the_acceleration() -> None:
    """STOCK_BEHAVIOUR has no keep_acceleration: the default filter is unchanged by the field."""
    import dataclasses

    assert not STOCK_BEHAVIOUR.keep_acceleration
    env = make("intersection-v0")
    env.reset(seed=3)
    for action in (2, 2, 0, 1):
        env.step(action)
        ego, others = env.scene.hypotheses()
        zeroed = [tuple(dataclasses.replace(o, acceleration=0.0) for o in opts) for opts in others]
        assert any(o.acceleration != 0.0 for opts in others for o in opts)
        filled = risk_shadowing_hypotheses(ego, others, STOCK_CONFIG)
        plain = risk_shadowing_hypotheses(ego, zeroed, STOCK_CONFIG)
        assert filled.filtered == plain.filtered
        assert filled.reason == plain.reason


def test_kept_acceleration_uses_the_filled_field() -> None:
    """With keep_acceleration an accelerating vehicle gets its observed acceleration."""
    env = make("intersection-v0")
    env.reset(seed=0)
    env.step(1)
    _, others = env.scene.agents()
    model = BehaviourModel(keep_acceleration=True)
    moving = [a for a in others if abs(a.acceleration) >= model.keep_min and a.speed > 0.0]
    assert moving
    for agent in moving:
        if agent.acceleration > 0.0 and agent.speed >= model.keep_speed:
            continue  # already at the kept acceleration's top speed
        accelerations = [h.acceleration for h in model.hypotheses(agent)]
        assert agent.acceleration in accelerations
