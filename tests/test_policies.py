"""The hand-written agents and the episode runner."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import rs_gym
from policies import ConstantSpeedPolicy, RiskMapsPolicy
from policies.rollout import EpisodeSpec, make_policy, run_episode


def make(scenario: str = "truck_obstruction") -> gym.Env:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        return gym.make("rs_gym/intersection-v0", config={"scenario": scenario})


def test_risk_maps_policy_follows_the_predictor_protocol() -> None:
    env = make()
    obs, _ = env.reset(seed=0)
    for shadowing in (False, True):
        policy = RiskMapsPolicy(env, shadowing=shadowing)
        action, state = policy.predict(obs, episode_start=np.array([True]))
        assert state is None
        assert action.shape == (1,) and action.dtype == np.float32
        assert action in env.action_space
        assert policy.last_plan is not None
        assert (policy.last_result is not None) == shadowing
        expected = env.unwrapped.acceleration_to_action(policy.last_plan.acceleration)
        np.testing.assert_array_equal(action, expected)


def test_systems_differ_only_in_the_filter() -> None:
    env = make()
    env.reset(seed=0)
    baseline, shadowing = RiskMapsPolicy(env, shadowing=False), RiskMapsPolicy(env)
    assert baseline.planner.config == shadowing.planner.config
    baseline.predict(None)
    shadowing.predict(None)
    # The shadowing planner saw exactly the relevant agents; the baseline saw everyone.
    assert shadowing.last_plan.agent_ids == tuple(sorted(shadowing.last_result.relevant))
    assert set(baseline.last_plan.agent_ids) == {"car", "truck"}


def test_constant_speed_policy_commands_zero() -> None:
    env = make()
    env.reset(seed=0)
    action, _ = ConstantSpeedPolicy(env).predict(None)
    assert env.unwrapped.action_to_acceleration(action) == 0.0


def test_policies_reject_foreign_envs() -> None:
    with pytest.raises(ValueError, match="needs an rs-gym environment"):
        RiskMapsPolicy(gym.make("CartPole-v1"))


def test_unknown_policy_name() -> None:
    with pytest.raises(ValueError, match="unknown policy 'greedy'; valid: risk-maps"):
        make_policy("greedy", make())


def test_run_episode_records_the_whole_episode() -> None:
    record = run_episode(EpisodeSpec("intersection", "truck_obstruction", "risk-maps-shadowing", 0))
    times = record.series("time")
    assert times[0] == 0.0 and np.all(np.diff(times) > 0)
    assert record.collided or record.goal_reached or times[-1] >= 19.9
    assert record.steps[0].result is not None and "car" in record.steps[0].filtered
    metrics = record.metrics()
    assert 0.0 < metrics.filtered_fraction <= 1.0
    assert np.isfinite(metrics.min_gap)


def test_run_episode_is_deterministic() -> None:
    spec = EpisodeSpec("following", "strong_brake", "risk-maps", 4, randomize=True)
    a, b = run_episode(spec), run_episode(spec)
    np.testing.assert_array_equal(a.series("speed"), b.series("speed"))
    assert a.metrics() == b.metrics() or np.isnan(a.metrics().time_to_goal)


class _Scene:
    """A stand-in env holding one fixed scene (the policy only reads these members)."""

    def __init__(self, ego: rs_gym.Agent, others: list[rs_gym.Agent]) -> None:
        self.unwrapped = self
        self._scene = (ego, others)
        self.ego_acceleration = 0.0
        self.ego_desired_speed = 10.0

    def agents(self) -> tuple[rs_gym.Agent, list[rs_gym.Agent]]:
        return self._scene

    def acceleration_to_action(self, acceleration: float) -> np.ndarray:
        return np.array([acceleration], dtype=np.float32)


def test_plan_check_adds_agents_the_plan_would_meet() -> None:
    from rs_gym.examples import straight_path

    # The ego stands 10 m before a crossing; a car will pass the crossing in 3 s. Standing,
    # the ego's reachability area is its footprint, so the car is filtered; but the planner,
    # not seeing it, would pull away into the car's way.
    ego = rs_gym.Agent("ego", straight_path((0.0, -60.0), (0.0, 60.0)), s=50.0, speed=0.0)
    car = rs_gym.Agent("car", straight_path((-60.0, 0.0), (60.0, 0.0)), s=30.0, speed=10.0)
    scene = _Scene(ego, [car])
    paper = RiskMapsPolicy(scene, plan_check=False)  # type: ignore[arg-type]
    paper.predict(None)
    assert paper.last_result.filtered == ("car",) and paper.last_filtered == ("car",)
    assert paper.last_plan.acceleration > 0.0
    checked = RiskMapsPolicy(scene)  # type: ignore[arg-type]
    checked.predict(None)
    assert checked.last_result.filtered == ("car",)  # the paper's filter alone
    assert checked.last_checks and "car" in checked.last_checks[0].relevant
    assert checked.last_filtered == ()
    assert checked.last_plan.agent_ids == ("car",)
