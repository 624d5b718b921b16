"""The hand-written agents and the episode runner."""

from __future__ import annotations

import dataclasses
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
    assert record.steps[0].reasons["car"] == "shadowed"  # the truck hides the car
    metrics = record.metrics()
    assert 0.0 < metrics.shadowed_fraction + metrics.out_of_reach_fraction <= 1.0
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


def test_stop_check_sees_an_agent_whose_blocker_leaves_before_the_horizon() -> None:
    from rs_gym.examples import straight_path

    # The ego must stop behind a van standing just beyond a road; on that road a car is held
    # up by a slow truck crossing ahead of it, which leaves the car's way in about 4 s. The
    # paper's filter ends the car's area at the truck; the stop check sees that the stopped
    # ego will still stand in the car's way when the truck has gone.
    lane = straight_path((30.0, -40.0), (30.0, 100.0))
    ego = rs_gym.Agent("ego", lane, s=30.0, speed=5.0)
    van = rs_gym.Agent("van", lane, s=46.0, speed=0.0)
    car = rs_gym.Agent("car", straight_path((-60.0, 0.0), (120.0, 0.0)), s=30.0, speed=10.0)
    truck = rs_gym.Agent(
        "truck", straight_path((0.0, 20.0), (0.0, -200.0)), s=20.0, speed=2.0, length=12.0
    )
    scene = _Scene(ego, [van, car, truck])
    paper = RiskMapsPolicy(scene, plan_check=False)  # type: ignore[arg-type]
    paper.predict(None)
    assert paper.last_filtered == ("car", "truck")
    assert paper.last_plan.speeds[-1] == 0.0  # it stops behind the van
    checked = RiskMapsPolicy(scene)  # type: ignore[arg-type]
    checked.predict(None)
    assert checked.last_result.filtered == ("car", "truck")  # the paper's filter alone
    stop_check = checked.last_checks[-1]
    assert stop_check.config.expiring_shadows and stop_check.cleared["car"][0] == "truck"
    assert stop_check.config.horizon == 2 * checked.shadowing_config.horizon
    assert checked.last_filtered == ("truck",)
    assert "car" in checked.last_plan.agent_ids
    assert checked.last_plan.acceleration < paper.last_plan.acceleration  # stops earlier


def _queue_scene(van_ahead: bool) -> _Scene:
    from rs_gym.examples import straight_path

    # A car stands 8 m before the crossing the ego reaches in 2.5 s. With a van just turning
    # away in front of it, it is queued: it waits for the van and will pull away.
    ego = rs_gym.Agent("ego", straight_path((0.0, -60.0), (0.0, 60.0)), s=40.0, speed=8.0)
    car = rs_gym.Agent("car", straight_path((-60.0, 0.0), (60.0, 0.0)), s=52.0, speed=0.0)
    van = rs_gym.Agent("van", straight_path((-3.0, 0.0), (-3.0, -100.0)), s=2.0, speed=5.0)
    return _Scene(ego, [car, van] if van_ahead else [car])


@pytest.mark.parametrize("shadowing", [False, True])
def test_a_queued_agent_may_pull_away(shadowing: bool) -> None:
    scene = _queue_scene(van_ahead=True)
    paper = RiskMapsPolicy(scene, shadowing, start_speed=None)  # type: ignore[arg-type]
    paper.predict(None)
    assert paper.last_plan.acceleration >= 0.0  # at constant speed the car stays: harmless
    cautious = RiskMapsPolicy(scene, shadowing)  # type: ignore[arg-type]
    cautious.predict(None)
    assert "car" not in cautious.last_filtered
    assert "car@start" in cautious.last_plan.agent_ids
    assert "van@start" not in cautious.last_plan.agent_ids  # it moves
    assert cautious.last_plan.acceleration < 0.0


def test_an_agent_standing_with_a_free_way_keeps_the_constant_speed_prediction() -> None:
    policy = RiskMapsPolicy(_queue_scene(van_ahead=False), shadowing=False)  # type: ignore[arg-type]
    policy.predict(None)
    assert policy.last_plan.agent_ids == ("car",)
    assert policy.last_plan.acceleration >= 0.0


def test_moving_agents_get_no_pull_away_hypothesis() -> None:
    from rs_gym.examples import straight_path

    ego = rs_gym.Agent("ego", straight_path((0.0, -60.0), (0.0, 60.0)), s=40.0, speed=8.0)
    car = rs_gym.Agent("car", straight_path((-60.0, 0.0), (60.0, 0.0)), s=20.0, speed=1.0)
    policy = RiskMapsPolicy(_Scene(ego, [car]), shadowing=False)  # type: ignore[arg-type]
    policy.predict(None)
    assert policy.last_plan.agent_ids == ("car",)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "3"])
def test_start_speed_must_be_a_positive_speed(bad: object) -> None:
    with pytest.raises(ValueError, match="start_speed"):
        RiskMapsPolicy(make(), start_speed=bad)  # type: ignore[arg-type]


def test_the_scenario_speed_is_a_target_the_planner_may_exceed_and_return_to() -> None:
    from policies.risk_maps import RETURN_DECELERATION, SPEED_MARGIN

    policy = RiskMapsPolicy(make())
    policy.predict(None)
    config = policy.planner.config
    assert config.v_max == policy.env.unwrapped.ego_desired_speed
    assert (config.speed_margin, config.return_deceleration) == (SPEED_MARGIN, RETURN_DECELERATION)
    own = rs_gym.PlannerConfig(speed_margin=0.0)
    assert RiskMapsPolicy(make(), planner_config=own).planner.config.speed_margin == 0.0


def test_only_the_agent_behind_in_a_queue_is_queued() -> None:
    from rs_gym.examples import straight_path

    # Two cars stand one behind the other: the one behind waits for the one in front, which
    # has a free way ahead (it may wait for a reason the ego cannot see).
    road = straight_path((-60.0, 0.0), (60.0, 0.0))
    ego = rs_gym.Agent("ego", straight_path((0.0, -60.0), (0.0, 60.0)), s=40.0, speed=8.0)
    front = rs_gym.Agent("front", road, s=52.0, speed=0.0)
    behind = rs_gym.Agent("behind", road, s=46.5, speed=0.0)
    policy = RiskMapsPolicy(_Scene(ego, [front, behind]), shadowing=False)  # type: ignore[arg-type]
    policy.predict(None)
    assert policy.last_plan.agent_ids == ("front", "behind", "behind@start")


@pytest.mark.parametrize("shadowing", [False, True])
def test_the_paper_preset_is_the_paper_system(shadowing: bool) -> None:
    from policies.rollout import POLICIES

    env = make()
    env.reset(seed=0)
    policy = RiskMapsPolicy.paper(env, shadowing=shadowing)
    name = "risk-maps-shadowing-paper" if shadowing else "risk-maps-paper"
    assert policy.preset == "paper" and policy.name == name
    assert name in POLICIES and make_policy(name, env).name == name
    # The filter with the paper's rear-end rule and constant velocity, called once.
    assert policy.shadowing_config == rs_gym.ShadowingConfig(rear_end="both")
    assert not policy.plan_check and policy.start_speed is None
    policy.predict(None)
    assert policy.last_checks == ()
    if shadowing:
        assert policy.last_filtered == policy.last_result.filtered
        assert not any(key.endswith("@start") for key in policy.last_plan.agent_ids)
    # The planner: PlannerConfig() but for the scenario's desired speed.
    config = policy.planner.config
    assert config.v_max == env.unwrapped.ego_desired_speed
    assert dataclasses.replace(config, v_max=rs_gym.PlannerConfig().v_max) == rs_gym.PlannerConfig()
    assert RiskMapsPolicy(env, shadowing).preset is None
    assert RiskMapsPolicy(env, shadowing).name == name.removesuffix("-paper")


def test_the_paper_preset_runs_an_episode() -> None:
    spec = EpisodeSpec("intersection", "truck_obstruction", "risk-maps-shadowing-paper", 0)
    record = run_episode(spec)
    assert record.policy == "risk-maps-shadowing-paper"
    assert record.steps[0].result.config.rear_end == "both"
    assert "car" in record.steps[0].filtered
    assert len(record.steps) > 10
    assert record.collided or record.goal_reached or record.series("time")[-1] >= 19.9
