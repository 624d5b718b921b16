"""Gymnasium's and highway-env's env tests on the wrapped envs (issue 33).

The same checks as ``tests/test_highway_conventions.py`` (adapted from HighwayEnv's
``tests/envs/test_gym.py``) and Gymnasium's wrapper contract (the spec rebuilds the stack,
pickling and deep copies continue identically), run on every rs-gym id wrapped with
:class:`rs_gym.wrappers.RiskShadowingObservation` (both egos) and on every stock id wrapped
with :func:`envs.stock.wrap`. Assertions are unchanged from the bare-env tests; where one does
not apply it is said.
"""

from __future__ import annotations

import copy
import pickle
import warnings
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rs_gym  # noqa: F401  (registers the environments)
from envs.stock import wrap
from rs_gym.wrappers import RiskShadowingObservation

RS_IDS = ["rs_gym/intersection-v0", "rs_gym/following-v0", "rs_gym/intersection-dense-v0"]
STOCK_IDS = ["intersection-v0", "intersection-v1", "roundabout-v0", "merge-v0"]  # highway-v0:
# the same adapter, 0.4 s per step with its hypotheses (tests/test_stock_contracts.py has it)


def _factories() -> dict[str, Callable[[], gym.Env]]:
    found: dict[str, Callable[[], gym.Env]] = {}
    for env_id in RS_IDS:
        for ego in ("auto", "constant_speed"):
            found[f"{env_id}+{ego}"] = lambda env_id=env_id, ego=ego: RiskShadowingObservation(
                gym.make(env_id), ego_behaviour=ego
            )
    for env_id in STOCK_IDS:
        found[f"stock:{env_id}"] = lambda env_id=env_id: wrap(env_id)
    return found


FACTORIES = _factories()
pytestmark = [
    pytest.mark.filterwarnings("ignore:.*out of date.*:DeprecationWarning"),
    pytest.mark.parametrize("name", list(FACTORIES)),
]


def make(name: str) -> gym.Env:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        return FACTORIES[name]()


def test_checker(name: str) -> None:
    """gymnasium's checker with no warnings but the expected ones.

    Expected: "different from the unwrapped version" (it is a wrapper); on stock envs,
    highway-env's unbounded ``Box`` (infinite bounds), which the bare stock env has too.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = make(name)
        check_env(env, skip_render_check=True)
        env.close()
    for warning in caught:
        message = str(warning.message)
        expected = "is different from the unwrapped version" in message
        if name.startswith("stock:"):
            expected |= "infinity" in message
        assert expected or "out of date" in message, message


def test_step_stays_in_the_space(name: str) -> None:
    env = make(name)
    obs, _ = env.reset(seed=0)
    env.action_space.seed(0)
    assert env.observation_space.contains(obs)
    for _ in range(25):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert np.isfinite(reward)
        assert set(info["filtered"]) <= {k for k in info["agent_ids"] if k is not None}
        if terminated or truncated:
            break
    env.close()


def test_the_spec_rebuilds_the_stack(name: str) -> None:
    env = make(name)
    rebuilt = gym.make(env.spec)
    assert type(rebuilt) is type(env) and rebuilt.spec == env.spec
    obs_a, _ = env.reset(seed=2)
    obs_b, _ = rebuilt.reset(seed=2)
    np.testing.assert_array_equal(obs_a, obs_b)


def test_pickle_and_deepcopy_continue_identically(name: str) -> None:
    env = make(name)
    env.reset(seed=3)
    env.action_space.seed(3)
    first = [env.action_space.sample() for _ in range(3)]
    later = [env.action_space.sample() for _ in range(4)]
    for a in first:
        env.step(a)
    clone = copy.deepcopy(env)
    restored = pickle.loads(pickle.dumps(env))
    expected = [env.step(a)[0] for a in later]
    for other in (clone, restored):
        np.testing.assert_array_equal(np.array([other.step(a)[0] for a in later]), expected)
