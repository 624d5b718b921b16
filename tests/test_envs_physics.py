"""Physics of the scenarios: the scripted agents' behaviour and the ego's route following."""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest
import shapely

import rs_gym  # noqa: F401
from envs.scenarios import (
    FOLLOWING_SCENARIOS,
    INTERSECTION_SCENARIOS,
    SOUTH_NORTH,
    AgentSpec,
    ScenarioSpec,
)
from rs_gym.footprint import footprint_polygons

INTERSECTION = "rs_gym/intersection-v0"
FOLLOWING = "rs_gym/following-v0"
RESETS = 50


def make(env_id: str, **config: object) -> gym.Env:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*", category=DeprecationWarning)
        return gym.make(env_id, config=config)


def parked_far_back(spec: ScenarioSpec) -> ScenarioSpec:
    """The scenario with the ego standing still 100 m before the intersection (or the road)."""
    ego = dataclasses.replace(spec.ego, start=0.0, speed=0.0, start_range=0.0, speed_range=0.0)
    return dataclasses.replace(spec, ego=ego)


def footprints(env: gym.Env) -> dict[str, shapely.Polygon]:
    ego, others = env.unwrapped.agents()
    agents = [ego, *others]
    xy = np.array([v.position for v in env.unwrapped.road.vehicles])
    heading = np.array([v.heading for v in env.unwrapped.road.vehicles])
    direction = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    polygons = footprint_polygons(
        xy, direction, [a.length for a in agents], [a.width for a in agents]
    )
    return {a.id: p for a, p in zip(agents, polygons, strict=True)}


def run_parked(env: gym.Env, seed: int) -> dict[str, list[float]]:
    """Run one episode with the ego braking (parked); return per-step scripted stats."""
    env.reset(seed=seed)
    brake = np.array([-1.0], dtype=np.float32)
    record: dict[str, list[float]] = {"gap": []}
    scripted = env.unwrapped.road.scripted
    for vehicle in scripted:
        record[vehicle.agent_id] = [vehicle.speed]
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(brake)
        done = terminated or truncated
        polygons = footprints(env)
        ids = [v.agent_id for v in scripted]
        gaps = [
            shapely.distance(polygons[a], polygons[b])
            for k, a in enumerate(ids)
            for b in ids[k + 1 :]
        ]
        record["gap"].append(min(gaps) if gaps else np.inf)
        for vehicle in scripted:
            record[vehicle.agent_id].append(vehicle.speed)
            assert not vehicle.crashed, (seed, vehicle.agent_id)
    assert not terminated  # the parked ego is never hit
    return record


def test_truck_obstruction_car_waits_for_the_truck() -> None:
    spec = parked_far_back(INTERSECTION_SCENARIOS["truck_obstruction"])
    env = make(INTERSECTION, scenario=spec, randomize=True)
    starts = set()
    for seed in range(RESETS):
        record = run_parked(env, seed)
        car = np.array(record["car"])
        starts.add(round(car[0], 6))
        assert car.min() < 0.5 * car[0], seed  # it really slows down for the truck
        assert min(record["gap"]) > 0.5, seed  # and never touches it
    assert len(starts) == RESETS  # randomized


@pytest.mark.slow
@pytest.mark.parametrize(
    ("env_id", "name"),
    [(INTERSECTION, n) for n in INTERSECTION_SCENARIOS]
    + [(FOLLOWING, n) for n in FOLLOWING_SCENARIOS],
)
def test_no_scripted_collisions(env_id: str, name: str) -> None:
    builtins = INTERSECTION_SCENARIOS if env_id == INTERSECTION else FOLLOWING_SCENARIOS
    env = make(env_id, scenario=parked_far_back(builtins[name]), randomize=True)
    for seed in range(RESETS):
        record = run_parked(env, seed)
        assert min(record["gap"]) > 0.5, (name, seed)


@pytest.mark.parametrize("name", list(INTERSECTION_SCENARIOS))
def test_the_ego_can_keep_its_speed_and_cross_first(name: str) -> None:
    env = make(INTERSECTION, scenario=name, randomize=True)
    for seed in range(RESETS):
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
            done = terminated or truncated
        assert info["goal_reached"] and not info["crashed"], seed


def test_strong_brake_reaches_the_scripted_deceleration() -> None:
    env = make(FOLLOWING, scenario="strong_brake")
    env.reset(seed=0)
    middle = env.unwrapped.road.scripted[0]
    brake_event = FOLLOWING_SCENARIOS["strong_brake"].others[0].events[0]
    accelerations, speeds = [], []
    for _ in range(100):
        env.step(env.unwrapped.acceleration_to_action(-6.0))
        accelerations.append(middle.applied_acceleration)
        speeds.append(middle.speed)
    assert min(accelerations) == pytest.approx(brake_event.acceleration)
    assert min(speeds) == pytest.approx(brake_event.until_speed, abs=0.05)
    assert speeds[-1] > 10.0  # and accelerates back (second event)


def test_similar_speeds_has_no_strong_braking() -> None:
    env = make(FOLLOWING, scenario="similar_speeds", randomize=True)
    for seed in range(5):
        env.reset(seed=seed)
        for _ in range(100):
            env.step(np.zeros(1, dtype=np.float32))
            assert min(v.applied_acceleration for v in env.unwrapped.road.scripted) > -1.0


ROUTE_CASES = {
    "left turn": ("o0", "ir0", "il1", "o1"),
    "right turn": ("o0", "ir0", "il3", "o3"),
    "straight": SOUTH_NORTH,
}


@pytest.mark.parametrize("speed", [3.0, 8.0, 12.0])
@pytest.mark.parametrize("route", list(ROUTE_CASES))
def test_ego_tracks_its_route_through_turns(route: str, speed: float) -> None:
    spec = ScenarioSpec(
        name="solo",
        ego=AgentSpec("ego", ROUTE_CASES[route], start=80.0, speed=speed),
        others=(),
        goal=150.0,
    )
    env = make(INTERSECTION, scenario=spec)
    env.reset(seed=0)
    env.action_space.seed(0)
    path = env.unwrapped.agents()[0].path
    worst = 0.0
    for step in range(200):
        action = env.action_space.sample() * 0.3 if step % 2 else np.zeros(1, np.float32)
        _, _, terminated, truncated, _ = env.step(action)
        position = env.unwrapped.road.ego.position
        offset = np.linalg.norm(position - path.position(path.project(position)))
        worst = max(worst, float(offset))
        if terminated or truncated:
            break
    assert env.unwrapped.road.ego.s > 120.0  # went through the turn
    assert worst < 0.5


def test_others_ignore_the_ego_by_default_and_yield_when_asked() -> None:
    # the ego stands on the crossing in the car's way
    base = INTERSECTION_SCENARIOS["crossing"]
    ego = dataclasses.replace(base.ego, start=base.ego.start + 36.0, speed=0.0)
    truck = dataclasses.replace(base.others[1], start=150.0)  # out of the way
    spec = dataclasses.replace(base, ego=ego, others=(base.others[0], truck))
    brake = np.array([-1.0], dtype=np.float32)
    outcomes = {}
    for yield_to_ego in (False, True):
        env = make(INTERSECTION, scenario=spec, others_yield_to_ego=yield_to_ego)
        env.reset(seed=0)
        crashed = False
        for _ in range(150):
            _, _, terminated, _, info = env.step(brake)
            crashed |= info["crashed"]
            if terminated:
                break
        outcomes[yield_to_ego] = crashed
    assert outcomes == {False: True, True: False}


def test_scripted_vehicles_stay_on_their_routes() -> None:
    env = make(INTERSECTION, scenario="turning", randomize=True)
    env.reset(seed=4)
    for _ in range(60):
        env.step(np.zeros(1, dtype=np.float32))
        _, others = env.unwrapped.agents()
        for agent, vehicle in zip(others, env.unwrapped.road.scripted, strict=True):
            np.testing.assert_allclose(agent.path.position(agent.s), vehicle.position, atol=1e-9)
