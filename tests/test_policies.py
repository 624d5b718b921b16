"""The hand-written agents and the episode runner."""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest

import rs_gym
from policies import ConstantSpeedPolicy, RiskMapsPolicy
from policies.evaluation.rollout import EpisodeSpec, make_policy, run_episode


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
    assert baseline.config.planner == shadowing.config.planner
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
    assert record.steps[0].reasons["car"] == "shadowed"  # the truck hides the car
    metrics = record.metrics()
    assert 0.0 < metrics.shadowed_fraction + metrics.out_of_reach_fraction <= 1.0
    assert np.isfinite(metrics.min_gap)


def test_run_episode_is_deterministic() -> None:
    spec = EpisodeSpec("following", "strong_brake", "risk-maps", 4, randomize=True)
    a, b = run_episode(spec), run_episode(spec)
    np.testing.assert_array_equal(a.series("speed"), b.series("speed"))
    assert a.metrics() == b.metrics() or np.isnan(a.metrics().time_to_goal)


def test_the_scenario_speed_is_a_target_the_planner_may_exceed_and_return_to() -> None:
    env = make()
    env.reset(seed=0)
    policy = RiskMapsPolicy(env)
    policy.predict(None)
    assert policy.pipeline.planner.config.v_max == env.unwrapped.ego_desired_speed
    planner = policy.config.planner
    assert (planner.speed_margin, planner.return_deceleration) == (3.0, 1.0)
    own = rs_gym.PipelineConfig(planner=rs_gym.PlannerConfig(speed_margin=0.0))
    assert RiskMapsPolicy(env, config=own).config.planner.speed_margin == 0.0


def test_the_policy_is_the_pipeline_on_the_envs_agents() -> None:
    env = make()
    env.reset(seed=0)
    policy = RiskMapsPolicy(env)
    policy.predict(None)
    ego, others = env.unwrapped.agents()
    expected = rs_gym.ShadowedPlanner(rs_gym.PipelineConfig()).decide(
        ego,
        others,
        acceleration=env.unwrapped.ego_acceleration,
        v_max=env.unwrapped.ego_desired_speed,
    )
    assert policy.last_plan.acceleration == expected.plan.acceleration
    assert policy.last_filtered == expected.filtered
    assert policy.last_result == expected.result


def test_shadowing_needs_a_filter() -> None:
    with pytest.raises(ValueError, match=r"config\.filter"):
        RiskMapsPolicy(make(), True, rs_gym.PipelineConfig(filter=None))
    with pytest.raises(ValueError, match="PipelineConfig"):
        RiskMapsPolicy(make(), True, rs_gym.ShadowingConfig())  # type: ignore[arg-type]
    assert RiskMapsPolicy(make(), False).config.filter is None


@pytest.mark.parametrize("shadowing", [False, True])
def test_the_paper_preset_is_the_paper_system(shadowing: bool) -> None:
    from policies.evaluation.rollout import POLICIES

    env = make()
    env.reset(seed=0)
    policy = RiskMapsPolicy.paper(env, shadowing=shadowing)
    name = "risk-maps-shadowing-paper" if shadowing else "risk-maps-paper"
    assert policy.preset == "paper" and policy.name == name
    assert name in POLICIES and make_policy(name, env).name == name
    # The filter with the paper's rear-end rule and constant velocity, called once.
    assert policy.config == rs_gym.PipelineConfig.paper(shadowing)
    policy.predict(None)
    assert policy.last_checks == ()
    if shadowing:
        assert policy.last_filtered == policy.last_result.filtered
        assert not any(key.endswith("@start") for key in policy.last_plan.agent_ids)
    # The planner: PlannerConfig() but for the scenario's desired speed.
    config = policy.pipeline.planner.config
    assert config.v_max == env.unwrapped.ego_desired_speed
    assert dataclasses.replace(config, v_max=rs_gym.PlannerConfig().v_max) == rs_gym.PlannerConfig()
    assert RiskMapsPolicy(env, shadowing).preset is None
    assert RiskMapsPolicy(env, shadowing).name == name.removesuffix("-paper")


def test_the_paper_preset_runs_an_episode() -> None:
    spec = EpisodeSpec("intersection", "truck_obstruction", "risk-maps-shadowing-paper", 0)
    record = run_episode(spec)
    assert record.policy == "risk-maps-shadowing-paper"
    assert record.steps[0].result.config.rear_end == "follower"  # issue 31
    assert "car" in record.steps[0].filtered
    assert len(record.steps) > 10
    assert record.collided or record.goal_reached or record.series("time")[-1] >= 19.9


def test_a_vectorised_batch_is_refused_with_a_clear_error() -> None:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    env = make()
    policy = RiskMapsPolicy(env)
    vec = make_vec_env(lambda: make(), n_envs=2)
    with pytest.raises(ValueError, match="batch of 2 envs"):
        evaluate_policy(policy, vec, n_eval_episodes=2)
    single = make_vec_env(lambda: env, n_envs=1)
    rewards, _ = evaluate_policy(policy, single, n_eval_episodes=1)
    assert np.isfinite(rewards)
