"""envs.stock.wrap keeps Gymnasium's contracts: spec, pickle, deep copy, config (issue 33)."""

from __future__ import annotations

import copy
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rs_gym
from envs.stock import StockScene, wrap
from rs_gym.wrappers import RiskShadowingObservation

IDS = ["intersection-v0", "intersection-v1", "roundabout-v0", "highway-v0", "merge-v0"]

pytestmark = pytest.mark.filterwarnings("ignore:.*out of date.*:DeprecationWarning")


def actions(env: gym.Env, n: int, seed: int) -> list:
    env.action_space.seed(seed)
    return [env.action_space.sample() for _ in range(n)]


@pytest.mark.parametrize("env_id", IDS)
def test_the_spec_rebuilds_an_equal_env(env_id: str) -> None:
    env = wrap(env_id, lane_changes=env_id != "highway-v0")
    rebuilt = gym.make(env.spec)
    assert type(rebuilt) is type(env)
    assert rebuilt.spec == env.spec
    assert (rebuilt.lane_changes, rebuilt.ego_behaviour) == (env.lane_changes, env.ego_behaviour)
    for e in (env, rebuilt):
        e.reset(seed=3)
    for a in actions(env, 3, 0):
        o1, r1, t1, u1, i1 = env.step(a)
        o2, r2, t2, u2, i2 = rebuilt.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert (r1, t1, u1, i1["filtered"]) == (r2, t2, u2, i2["filtered"])
        if t1 or u1:
            break


@pytest.mark.parametrize("env_id", ["intersection-v0", "roundabout-v0", "merge-v0"])
def test_gymnasiums_checker_passes(env_id: str) -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinite.*")  # highway-env's unbounded Box
        warnings.filterwarnings("ignore", message=".*out of date.*")
        warnings.filterwarnings("ignore", message=".*different from the unwrapped.*")
        check_env(wrap(env_id), skip_render_check=True)


@pytest.mark.parametrize("env_id", IDS)
def test_a_wrapped_env_pickles_and_a_deep_copy_is_independent(env_id: str) -> None:
    env = wrap(env_id, lane_changes=env_id != "highway-v0")
    env.reset(seed=1)
    restored = pickle.loads(pickle.dumps(env))
    clone = copy.deepcopy(env)
    fresh = wrap(env_id, lane_changes=env_id != "highway-v0")
    fresh.reset(seed=1)
    mine, theirs = actions(env, 4, 1), actions(env, 4, 2)
    for a, b in zip(mine, theirs, strict=True):
        env.step(a)
        o_clone, *_, i_clone = clone.step(b)
        o_fresh, *_, i_fresh = fresh.step(b)
        o_restored, *_ = restored.step(b)
        np.testing.assert_array_equal(o_clone, o_fresh)  # the copy observes its own road
        np.testing.assert_array_equal(o_restored, o_fresh)
        assert i_clone["filtered"] == i_fresh["filtered"]
        assert i_clone["agent_ids"] == i_fresh["agent_ids"]


def test_a_dict_config_is_highway_envs() -> None:
    env = wrap("highway-v0", config={"duration": 7}, lane_changes=False)
    assert env.unwrapped.config["duration"] == 7
    assert isinstance(env.config, rs_gym.ShadowingConfig)
    with pytest.raises(ValueError, match="dict config is highway-env's"):
        wrap(gym.make("highway-v0"), config={"duration": 7})
    with pytest.raises(ValueError, match=r"must be a rs_gym\.ShadowingConfig"):
        wrap("highway-v0", config=7)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"env id or a gymnasium\.Env, got int 123"):
        wrap(123)  # type: ignore[arg-type]


def test_a_wrapper_with_custom_callables_refuses_to_be_rebuilt_from_its_spec() -> None:
    # agents= and row_ids= belong to one env instance: the spec cannot record them, and a
    # rebuild without them says what it lacks
    env = gym.make("roundabout-v0")
    scene = StockScene(env)
    wrapped = RiskShadowingObservation(
        env, agents=scene.agents, row_ids=scene.row_ids, ego_behaviour="constant_speed"
    )
    with pytest.raises(ValueError, match="pass agents= and row_ids= callables"):
        gym.make(wrapped.spec)
