"""Bad input to the rs-gym environments: every kind gives a ValueError that names the field.

Actions, config keys (through ``configure``/``gym.make``, through ``reset(options=...)`` and
through highway-env's direct ``env.unwrapped.config[key] = value`` writes), reset seeds and
custom scenario specs.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import rs_gym  # noqa: F401  (registers the environments)
from envs.base import EPISODE_KEYS
from envs.following import FollowingEnv
from envs.intersection import IntersectionEnv
from envs.scenarios import AgentSpec, ScenarioSpec
from envs.vehicles import MAX_SPEED

INTERSECTION = "rs_gym/intersection-v0"
FOLLOWING = "rs_gym/following-v0"
SOLO = {  # the ego alone on the straight road (no other agents)
    "name": "solo",
    "goal": 300.0,
    "ego": {"id": "ego", "route": ["a", "b"], "start": 50.0, "speed": 10.0},
    "others": [],
}


def make(env_id: str = INTERSECTION, **config: Any) -> gym.Env:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*", category=DeprecationWarning)
        return gym.make(env_id, config=config)


# -- actions ---------------------------------------------------------------------------------

BAD_ACTIONS = {
    "nan": np.array([np.nan], dtype=np.float32),
    "inf": np.array([np.inf], dtype=np.float32),
    "-inf": np.array([-np.inf]),
    "nan scalar": float("nan"),
    "three values": np.zeros(3, dtype=np.float32),
    "2x2": np.zeros((2, 2), dtype=np.float32),
    "1x1": np.zeros((1, 1), dtype=np.float32),
    "None": None,
    "empty list": [],
    "empty array": np.zeros(0, dtype=np.float32),
    "string": "accelerate",
    "string in a list": ["0.5"],
    "bool": True,
    "complex": np.array([0.5 + 1j]),
    "object": [object()],
    "dict": {"acceleration": 1.0},
}
ENVS = {
    "intersection": (INTERSECTION, {}),
    "following": (FOLLOWING, {}),
    "no other agents": (FOLLOWING, {"scenario": SOLO}),
}


@pytest.mark.parametrize("env_name", list(ENVS))
@pytest.mark.parametrize("kind", list(BAD_ACTIONS))
def test_bad_action_raises(env_name: str, kind: str) -> None:
    env_id, config = ENVS[env_name]
    env = make(env_id, **config)
    env.reset(seed=0)
    before = env.unwrapped.road.ego.speed, env.unwrapped.time
    with pytest.raises(ValueError, match="action"):
        env.step(BAD_ACTIONS[kind])
    # nothing was simulated, and the env still works
    assert (env.unwrapped.road.ego.speed, env.unwrapped.time) == before
    obs, reward, *_ = env.step(np.zeros(1, dtype=np.float32))
    assert np.all(np.isfinite(obs)) and math.isfinite(reward)


@pytest.mark.parametrize(
    "action",
    [0.5, np.float32(0.5), np.float64(0.5), np.array(0.5), [0.5], (0.5,), np.array([0.5]), 0],
    ids=["float", "np.float32", "np.float64", "0-d array", "list", "tuple", "float64 (1,)", "int"],
)
def test_scalar_and_shape_1_actions_work(action: Any) -> None:
    env = make(FOLLOWING)
    env.reset(seed=0)
    _, _, _, _, info = env.step(action)
    expected = 0.0 if action == 0 else 1.5  # 0.5 * a_max (3 m/s^2)
    assert info["acceleration"] == pytest.approx(expected)


def test_out_of_range_action_is_clipped_with_one_warning_per_episode() -> None:
    env = make(FOLLOWING)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="outside the action space.*clipped"):
        _, _, _, _, info = env.step(np.array([5.0], dtype=np.float32))
    assert info["acceleration"] == pytest.approx(3.0)  # a_max, as for +1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.step(np.array([-7.0], dtype=np.float32))  # already warned in this episode
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="clipped"):
        env.step(np.array([-7.0], dtype=np.float32))
    # the helper clips the same way (documented), and rejects what step() rejects
    assert env.unwrapped.action_to_acceleration([2.0]) == 3.0
    with pytest.raises(ValueError, match="action must be finite"):
        env.unwrapped.action_to_acceleration([np.nan])


# -- config keys -----------------------------------------------------------------------------

# Every key of RouteEnv.default_config() with bad values (test_every_config_key_is_covered
# keeps this table complete).
BAD_VALUES: dict[str, list[Any]] = {
    "scenario": [3, None, "trukc"],
    "randomize": ["yes", 1, None],
    "others_yield_to_ego": ["no", 0],
    "simulation_frequency": [15, 0, -20, 20.0, True, "20", None],
    "policy_frequency": [7, 0, 1, 10.0, "10", None],
    "duration": [0.0, -1.0, math.nan, math.inf, "long", None, True],
    "acceleration_range": [(1.0, 3.0), (-6.0, -1.0), (math.nan, 3.0), (-6.0,), "fast", None],
    "observation_center": [(math.nan, 0.0), (0.0, math.inf), "middle", (0.0,), None, ("0", "0")],
    "observation_position_scale": [0.0, -120.0, math.nan, "120"],
    "observation_speed_scale": [0.0, math.inf, None],
    "observation_flatten": ["no", 1],
    "progress_reward": [math.nan, math.inf, "1", None],
    "collision_reward": [math.nan, "-5"],
    "arrival_reward": [math.inf, [1.0]],
    "comfort_reward": [math.nan, None],
    "comfort_acceleration_scale": [0.0, -3.0, math.nan],
    "comfort_jerk_scale": [0.0, "10"],
    "view_center": [(math.nan, 0.0), "centre", (0.0, 0.0, 0.0)],
    "screen_width": [0, -600, 600.5, "600", None, True],
    "screen_height": [0, -1, 200.0],
    "centering_position": [None, (0.5,), (math.nan, 0.5), "centre"],
    "scaling": [0.0, -4.5, math.nan, "4.5"],
    "render_agent": ["yes", None],
    "offscreen_rendering": ["yes", 1],
    "manual_control": [True, "no"],
    "real_time_rendering": ["no", 1],
    "neighbour_vehicles_connected_lanes": ["yes", 1],
}
CONFIG_CASES = [
    (key, value) for key, values in BAD_VALUES.items() for value in values
]  # fmt: skip
CONFIG_IDS = [f"{key}={value!r}" for key, value in CONFIG_CASES]


def test_every_config_key_is_covered() -> None:
    for cls in (IntersectionEnv, FollowingEnv):
        assert set(cls.default_config()) == set(BAD_VALUES)


def _message_names(message: str, key: str) -> bool:
    return key in message or (key == "scenario" and "unknown scenario" in message)


@pytest.mark.parametrize(("key", "value"), CONFIG_CASES, ids=CONFIG_IDS)
def test_bad_config_value_raises_naming_the_key(key: str, value: Any) -> None:
    with pytest.raises(ValueError) as excinfo:
        make(INTERSECTION, **{key: value})
    assert _message_names(str(excinfo.value), key), str(excinfo.value)


@pytest.mark.parametrize(("key", "value"), CONFIG_CASES, ids=CONFIG_IDS)
def test_bad_config_value_written_directly_raises_at_reset(key: str, value: Any) -> None:
    # highway-env's convention: env.unwrapped.config[key] = value, then reset()
    env = make(FOLLOWING)
    env.unwrapped.config[key] = value
    with pytest.raises(ValueError) as excinfo:
        env.reset(seed=0)
    assert _message_names(str(excinfo.value), key), str(excinfo.value)


@pytest.mark.parametrize(
    ("key", "value"),
    [("duration", math.nan), ("simulation_frequency", 15), ("observation_center", (math.nan, 0))],
)
def test_bad_config_value_written_during_an_episode_raises_at_step(key: str, value: Any) -> None:
    env = make(FOLLOWING)
    env.reset(seed=0)
    env.unwrapped.config[key] = value
    with pytest.raises(ValueError, match=key):
        env.step(np.zeros(1, dtype=np.float32))


@pytest.mark.parametrize(
    ("key", "value"),
    [("scenaro", "crossing"), ("observation", {"type": "Kinematics"}),
     ("action", {"type": "ContinuousAction"}), ("other_vehicles_type", "IDMVehicle"),
     ("show_trajectories", True)],
)  # fmt: skip
def test_unknown_and_stock_only_keys_raise(key: str, value: Any) -> None:
    with pytest.raises(ValueError, match=key):
        make(INTERSECTION, **{key: value})
    env = make(INTERSECTION)
    env.unwrapped.config[key] = value
    with pytest.raises(ValueError, match=key):
        env.reset()


def test_deleted_config_key_raises_at_reset() -> None:
    env = make(INTERSECTION)
    del env.unwrapped.config["duration"]
    with pytest.raises(ValueError, match="duration"):
        env.reset()


def test_bad_config_in_reset_options_names_the_key() -> None:
    env = make(INTERSECTION)
    with pytest.raises(ValueError, match="screen_width"):
        env.reset(options={"config": {"screen_width": 0}})


def test_episode_keys_are_config_keys() -> None:
    assert set(EPISODE_KEYS) <= set(IntersectionEnv.default_config())


# -- reset seeds -----------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [-1, -(2**40), 1.5, "7", True], ids=repr)
def test_bad_seed_raises(seed: Any) -> None:
    env = make(FOLLOWING)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=seed)


def test_numpy_integer_seed_works() -> None:
    env = make(FOLLOWING, randomize=True)
    obs_np, _ = env.reset(seed=np.int64(3))
    obs_int, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs_np, obs_int)


# -- custom scenario specs -------------------------------------------------------------------


def _spec(**others: dict[str, Any]) -> dict[str, Any]:
    """A following-road spec: the ego at 50 m, plus the given others (id -> fields)."""
    return {
        "name": "custom",
        "goal": 300.0,
        "ego": {"id": "ego", "route": ["a", "b"], "start": 50.0, "speed": 10.0},
        "others": [{"id": k, "route": ["a", "b"], **v} for k, v in others.items()],
    }


def test_agent_overlapping_the_ego_raises_at_reset_naming_both() -> None:
    spec = _spec(lead={"start": 53.0, "speed": 10.0})  # 3 m apart, 4.5 m long
    with pytest.raises(ValueError, match=r"'ego'.*'lead'.*overlap at reset"):
        make(FOLLOWING, scenario=spec)


def test_two_others_overlapping_raise_naming_both() -> None:
    spec = _spec(lead={"start": 100.0, "speed": 10.0}, second={"start": 96.0, "speed": 9.0})
    with pytest.raises(ValueError, match=r"'lead'.*'second'.*overlap"):
        make(FOLLOWING, scenario=spec)


def test_overlap_in_the_intersection_raises() -> None:
    spec = {
        "name": "crash",
        "goal": 141.0,
        "ego": {"id": "ego", "route": ["o0", "ir0", "il2", "o2"], "start": 111.0, "speed": 5.0},
        "others": [{"id": "car", "route": ["o1", "ir1", "il3", "o3"], "start": 111.0,
                    "speed": 5.0}],
    }  # fmt: skip
    with pytest.raises(ValueError, match=r"'ego'.*'car'.*overlap"):
        make(INTERSECTION, scenario=spec)


def test_randomized_overlap_raises_at_the_reset_that_draws_it() -> None:
    # 6 m apart nominally (1.5 m clear), starts randomized by up to 3 m each
    spec = _spec(lead={"start": 56.0, "speed": 10.0, "start_range": 3.0})
    spec["ego"]["start_range"] = 3.0
    env = make(FOLLOWING, scenario=spec)  # the nominal scene is valid
    # (randomize only now: gym.make's first reset is unseeded, it could draw an overlap)
    env.unwrapped.config["randomize"] = True
    errors = []
    for seed in range(40):
        try:
            env.reset(seed=seed)
        except ValueError as exc:
            errors.append(str(exc))
    assert errors and all("'ego'" in e and "'lead'" in e and "start_range" in e for e in errors)


def test_a_failed_reset_leaves_no_half_built_episode() -> None:
    env = make(FOLLOWING)
    env.reset(seed=0)
    env.unwrapped.config["scenario"] = _spec(lead={"start": 53.0, "speed": 10.0})
    with pytest.raises(ValueError, match="overlap"):
        env.reset(seed=0)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(1, dtype=np.float32))
    env.unwrapped.config["scenario"] = "similar_speeds"
    _, info = env.reset(seed=0)
    assert info["agent_ids"] == ("ego", "middle", "front")


def test_touching_but_not_overlapping_is_fine() -> None:
    make(FOLLOWING, scenario=_spec(lead={"start": 54.6, "speed": 10.0})).reset(seed=0)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"start": 1500.0}, r"'lead'.*start.*beyond the end of its route"),
        ({"start": 990.0, "start_range": 20.0}, r"'lead'.*start.*start_range"),
        ({"speed": MAX_SPEED + 1}, r"'lead'.*speed .* exceeds the bound of 40"),
        ({"speed": 39.0, "speed_range": 2.0}, r"'lead'.*speed .*speed_range"),
        ({"desired_speed": 45.0}, r"'lead'.*desired_speed .* exceeds"),
        (
            {"events": [{"time": 1.0, "acceleration": 2.0, "until_speed": 50.0}]},
            r"'lead'.*events\[0\]\.until_speed .* exceeds",
        ),
        ({"events": [5]}, r"'lead'.*events\[0\] must be a ScriptedEvent or a mapping"),
        ({"events": [{"time": 1.0, "acc": 2.0}]}, r"'lead'.*events\[0\] needs exactly"),
        ({"events": {"time": 1.0, "acceleration": 2.0, "until_speed": 5.0}}, r"'lead'.*events"),
        ({"events": "brake"}, r"'lead'.*events must be a list"),
    ],
    ids=["start", "start+range", "speed", "speed+range", "desired", "event speed", "events=[5]",
         "event fields", "events mapping", "events string"],
)  # fmt: skip
def test_bad_agent_field_raises_naming_agent_and_field(
    fields: dict[str, Any], message: str
) -> None:
    spec = _spec(lead={"start": 80.0, "speed": 10.0, **fields})
    with pytest.raises(ValueError, match=message):
        make(FOLLOWING, scenario=spec)
    env = make(FOLLOWING)  # the same through a direct config write
    env.unwrapped.config["scenario"] = spec
    with pytest.raises(ValueError, match=message):
        env.reset()


def test_ego_start_beyond_route_and_too_fast_raise() -> None:
    spec = _spec()
    spec["ego"] = {**spec["ego"], "speed": 41.0}
    with pytest.raises(ValueError, match=r"'ego'.*speed"):
        make(FOLLOWING, scenario=spec)
    spec = {
        "name": "far",
        "goal": 1200.0,
        "ego": {"id": "ego", "route": ["a", "b"], "start": 1100.0, "speed": 10.0},
        "others": [],
    }
    with pytest.raises(ValueError, match=r"'ego'.*start.*beyond the end"):
        make(FOLLOWING, scenario=spec)


def test_spec_objects_are_checked_too() -> None:
    spec = ScenarioSpec(
        name="objects",
        ego=AgentSpec("ego", ("a", "b"), start=50.0, speed=10.0),
        others=(AgentSpec("lead", ("a", "b"), start=52.0, speed=10.0),),
        goal=300.0,
    )
    with pytest.raises(ValueError, match=r"'ego'.*'lead'.*overlap"):
        make(FOLLOWING, scenario=spec)


def test_negative_start_before_the_map_is_allowed() -> None:
    # documented: a start before the route's first node stands on its straight extension
    env = make(FOLLOWING, scenario=_spec(lead={"start": -20.0, "speed": 5.0}))
    env.reset(seed=0)
    assert env.unwrapped.road.scripted[0].position[0] == pytest.approx(-20.0)


@pytest.mark.parametrize("events", [[5], 5, "brake", [{"time": 1.0}]])
def test_agent_spec_events_that_are_not_events_are_named(events: object) -> None:
    from envs.scenarios import AgentSpec

    with pytest.raises(ValueError, match=r"AgentSpec 'car': events"):
        AgentSpec("car", ("a", "b"), 0.0, 1.0, events=events)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("speed", "5", "speed must be a number, got '5'"),
        ("speed", True, "speed must be a number, got True"),
        ("start", -1e6, "more than 200 m before the beginning of its route"),
    ],
)
def test_scenario_numbers_are_numbers_and_starts_lie_on_the_route(
    field: str, value: object, message: str
) -> None:
    import dataclasses

    import gymnasium as gym

    import envs.scenarios as scenarios

    base = scenarios.INTERSECTION_SCENARIOS["truck_obstruction"]
    with pytest.raises(ValueError, match=message):
        spec = dataclasses.replace(base, ego=dataclasses.replace(base.ego, **{field: value}))
        gym.make("rs_gym/intersection-v0", config={"scenario": spec}).reset(seed=0)
