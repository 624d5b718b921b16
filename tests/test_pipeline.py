"""rs_gym.pipeline: the decision (filter + planner + checks) on plain Agents, no env."""

from __future__ import annotations

import dataclasses

import pytest

from rs_gym import Agent, PlannerConfig, ShadowingConfig
from rs_gym.behaviour import BehaviourModel
from rs_gym.examples import straight_path, truck_example
from rs_gym.pipeline import Decision, PipelineConfig, ShadowedPlanner


def test_the_paper_preset_is_exactly_the_papers_system() -> None:
    paper = PipelineConfig.paper()
    assert paper.planner == PlannerConfig()
    assert paper.filter == ShadowingConfig(rear_end="follower")  # issue 31
    assert PipelineConfig.paper(rear_end="both").filter == ShadowingConfig(rear_end="both")
    assert not paper.filter.expiring_shadows
    assert (paper.plan_check, paper.stop_check, paper.behaviour) == (False, False, None)
    assert PipelineConfig.paper(shadowing=False).filter is None
    assert dataclasses.replace(PipelineConfig.paper(shadowing=False), filter=paper.filter) == paper


def test_the_default_preset_goes_beyond_the_paper_in_named_fields() -> None:
    default = PipelineConfig.default()
    assert default == PipelineConfig()
    assert default.filter == ShadowingConfig()  # rear_end="follower"
    assert (default.planner.speed_margin, default.planner.return_deceleration) == (3.0, 1.0)
    # issue 30: a car seen braking to a stand is predicted to stop; no follower is assumed to
    assert default.planner.braking_stops and not default.planner.followers_yield
    assert default.plan_check and default.stop_check
    assert default.behaviour == BehaviourModel(
        pull_away=2.0,
        pull_away_speed=3.0,
        queued_only=True,
        stopped=0.5,
        queue_gap=10.0,
        keep_acceleration=True,
        keep_speed=12.0,
        keep_min=0.2,
    )
    assert PipelineConfig.default(shadowing=False).filter is None


def test_a_decision_names_the_filtered_agents_and_why() -> None:
    ego, others = truck_example()
    decision = ShadowedPlanner(PipelineConfig.paper()).decide(ego, others)
    assert isinstance(decision, Decision)
    assert decision.filtered == ("car",) and decision.reasons == {"car": "shadowed"}
    assert decision.result is not None and decision.result.blocked_by["car"] == "truck"
    assert decision.plan.agent_ids == ("truck",)
    assert decision.acceleration == decision.plan.acceleration


def test_the_baseline_plans_with_everyone() -> None:
    ego, others = truck_example()
    decision = ShadowedPlanner(PipelineConfig.paper(shadowing=False)).decide(ego, others)
    assert decision.result is None and decision.filtered == () and decision.checks == ()
    assert decision.plan.agent_ids == ("car", "truck")


def test_v_max_per_decision_overrides_the_planners() -> None:
    road = straight_path((0.0, 0.0), (500.0, 0.0))
    ego = Agent("ego", road, s=0.0, speed=8.0)
    pipeline = ShadowedPlanner(PipelineConfig.paper())
    assert pipeline.decide(ego, [], v_max=8.0).acceleration == 0.0  # at its desired speed
    assert pipeline.decide(ego, []).acceleration > 0.0  # PlannerConfig().v_max = 12


def test_plan_check_adds_agents_the_plan_would_meet() -> None:
    # The ego stands 10 m before a crossing; a car will pass the crossing in 3 s. Standing,
    # the ego's reachability area is its footprint, so the car is filtered; but the planner,
    # not seeing it, would pull away into the car's way.
    ego = Agent("ego", straight_path((0.0, -60.0), (0.0, 60.0)), s=50.0, speed=0.0)
    car = Agent("car", straight_path((-60.0, 0.0), (60.0, 0.0)), s=30.0, speed=10.0)
    unchecked = dataclasses.replace(PipelineConfig(), plan_check=False, stop_check=False)
    paper = ShadowedPlanner(unchecked).decide(ego, [car], v_max=10.0)
    assert paper.result.filtered == ("car",) and paper.filtered == ("car",)
    assert paper.plan.acceleration > 0.0
    checked = ShadowedPlanner().decide(ego, [car], v_max=10.0)
    assert checked.result.filtered == ("car",)  # the paper's filter alone
    assert checked.checks and "car" in checked.checks[0].relevant
    assert checked.filtered == () and checked.reasons == {}
    assert checked.plan.agent_ids == ("car",)


def _van_car_truck() -> tuple[Agent, list[Agent]]:
    """The ego must stop behind a van standing just beyond a road; on that road a car is held
    up by a slow truck (2 m/s) crossing ahead of it, which leaves the car's way in about 4 s."""
    lane = straight_path((30.0, -40.0), (30.0, 100.0))
    ego = Agent("ego", lane, s=30.0, speed=5.0)
    van = Agent("van", lane, s=46.0, speed=0.0)
    car = Agent("car", straight_path((-60.0, 0.0), (120.0, 0.0)), s=30.0, speed=10.0)
    truck = Agent(
        "truck", straight_path((0.0, 20.0), (0.0, -200.0)), s=20.0, speed=2.0, length=12.0
    )
    return ego, [van, car, truck]


def test_stop_check_sees_an_agent_whose_blocker_leaves_before_the_horizon() -> None:
    # The paper's filter ends the car's area at the truck; the stop check sees that the
    # stopped ego will still stand in the car's way when the truck has gone.
    ego, others = _van_car_truck()
    config = PipelineConfig()
    unchecked = dataclasses.replace(config, stop_check=False)
    paper = ShadowedPlanner(unchecked).decide(ego, others, v_max=10.0)
    assert paper.filtered == ("car", "truck")
    assert paper.plan.speeds[-1] == 0.0  # it stops behind the van
    checked = ShadowedPlanner(config).decide(ego, others, v_max=10.0)
    assert checked.result.filtered == ("car", "truck")
    stop_check = checked.checks[-1]
    assert stop_check.config.expiring_shadows and stop_check.cleared["car"][0] == "truck"
    assert stop_check.config.horizon == config.stop_horizon_factor * config.filter.horizon
    assert checked.filtered == ("truck",)
    assert "car" in checked.plan.agent_ids
    assert checked.plan.acceleration < paper.plan.acceleration  # stops earlier


def test_the_filter_s_speed_up_keeps_a_slow_agent_that_may_reach_the_ego() -> None:
    # A car at 3 m/s, 29 m before the ego's way: at constant speed it stops short of the
    # ego's area within the horizon, speeding up by 2 m/s (1 m/s^2) it reaches it.
    ego = Agent("ego", straight_path((0.0, -60.0), (0.0, 100.0)), s=20.0, speed=10.0)
    car = Agent("car", straight_path((-60.0, 0.0), (120.0, 0.0)), s=29.0, speed=3.0)
    config = dataclasses.replace(PipelineConfig(), plan_check=False, stop_check=False)
    assert config.filter_speed_up == 1.0 and config.filter_speed_gain == 2.0
    model = config.filter_behaviour
    assert model.speed_up == 1.0 and model.speed_gain == 2.0 and not model.speed_up_blocks
    assert config.behaviour.speed_up == 0.0  # the planner's model is unchanged
    decision = ShadowedPlanner(config).decide(ego, [car], v_max=10.0)
    assert decision.result.reason["car"] == "relevant" and decision.filtered == ()
    off = dataclasses.replace(config, filter_speed_up=0.0, filter_pull_away=0.0)
    assert off.filter_behaviour is off.behaviour
    assert ShadowedPlanner(off).decide(ego, [car], v_max=10.0).filtered == ("car",)


def test_a_blocker_s_speed_up_does_not_lift_its_shadow_unless_asked() -> None:
    # The scene of the stop-check test: the slow truck (2 m/s) may speed up under the filter's
    # hypothesis; by default that counts for the truck's own reach only, so it still holds up
    # the car; with filter_speed_up_blocks it no longer surely does, and the car is kept.
    ego, others = _van_car_truck()
    config = dataclasses.replace(PipelineConfig(), stop_check=False)
    shadowed = ShadowedPlanner(config).decide(ego, others, v_max=10.0)
    assert shadowed.filtered == ("car", "truck")
    assert shadowed.reasons["car"] == "shadowed" and shadowed.result.blocked_by["car"] == "truck"
    lifted = dataclasses.replace(config, filter_speed_up_blocks=True)
    kept = ShadowedPlanner(lifted).decide(ego, others, v_max=10.0)
    assert kept.filtered == ("truck",) and kept.checks == ()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"filter_speed_up": -1.0}, "PipelineConfig.filter_speed_up"),
        ({"filter_speed_up": float("nan")}, "PipelineConfig.filter_speed_up"),
        ({"filter_speed_gain": -2.0}, "PipelineConfig.filter_speed_gain"),
        ({"filter_speed_up": 1.0, "filter_speed_gain": 0.0}, "PipelineConfig.filter_speed_gain"),
        ({"filter_speed_up_blocks": 1}, "PipelineConfig.filter_speed_up_blocks"),
        ({"filter_pull_away": -2.0}, "PipelineConfig.filter_pull_away"),
        ({"filter_pull_away": float("inf")}, "PipelineConfig.filter_pull_away"),
    ],
)
def test_bad_filter_speed_up_raises_naming_the_field(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PipelineConfig(**kwargs)


def test_the_paper_preset_filters_at_constant_speed() -> None:
    paper = PipelineConfig.paper()
    assert paper.filter_speed_up == 0.0 and paper.filter_behaviour is None
    assert paper.filter_pull_away == 0.0


def test_the_filter_s_pull_away_is_the_filter_s_alone() -> None:
    config = PipelineConfig(filter_pull_away=2.0)
    assert config.filter_behaviour.free_pull_away == 2.0
    assert config.behaviour.free_pull_away == 0.0  # the planner's model is unchanged
    alone = PipelineConfig(filter_speed_up=0.0, filter_pull_away=1.5)
    assert alone.filter_behaviour == dataclasses.replace(alone.behaviour, free_pull_away=1.5)


def _queue(van_ahead: bool) -> tuple[Agent, list[Agent]]:
    # A car stands 8 m before the crossing the ego reaches in 2.5 s. With a van just turning
    # away in front of it, it is queued: it waits for the van and will pull away.
    ego = Agent("ego", straight_path((0.0, -60.0), (0.0, 60.0)), s=40.0, speed=8.0)
    car = Agent("car", straight_path((-60.0, 0.0), (60.0, 0.0)), s=52.0, speed=0.0)
    van = Agent("van", straight_path((-3.0, 0.0), (-3.0, -100.0)), s=2.0, speed=5.0)
    return ego, [car, van] if van_ahead else [car]


@pytest.mark.parametrize("shadowing", [False, True])
def test_a_queued_agent_may_pull_away(shadowing: bool) -> None:
    ego, others = _queue(van_ahead=True)
    plain = dataclasses.replace(PipelineConfig.default(shadowing), behaviour=None)
    assert ShadowedPlanner(plain).decide(ego, others, v_max=10.0).acceleration >= 0.0
    cautious = ShadowedPlanner(PipelineConfig.default(shadowing)).decide(ego, others, v_max=10.0)
    assert "car" not in cautious.filtered
    assert cautious.queued == {"car"}  # the van moves: it is not queued
    assert cautious.plan.agent_ids[0] == "car"  # one vehicle, counted once
    assert cautious.acceleration < 0.0


def test_an_agent_standing_with_a_free_way_keeps_the_constant_speed_prediction() -> None:
    ego, others = _queue(van_ahead=False)
    decision = ShadowedPlanner(PipelineConfig.default(False)).decide(ego, others, v_max=10.0)
    assert decision.plan.agent_ids == ("car",) and decision.queued == frozenset()
    assert decision.acceleration >= 0.0


def test_only_the_agent_behind_in_a_queue_is_queued() -> None:
    road = straight_path((-60.0, 0.0), (60.0, 0.0))
    ego = Agent("ego", straight_path((0.0, -60.0), (0.0, 60.0)), s=40.0, speed=8.0)
    front = Agent("front", road, s=52.0, speed=0.0)
    behind = Agent("behind", road, s=46.5, speed=0.0)
    decision = ShadowedPlanner(PipelineConfig.default(False)).decide(ego, [front, behind])
    assert decision.queued == {"behind"}
    assert decision.plan.agent_ids == ("front", "behind")


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"planner": None}, "planner"),
        ({"filter": "paper"}, "filter"),
        ({"behaviour": 3.0}, "behaviour"),
        ({"plan_check": 1}, "plan_check"),
        ({"max_plan_checks": 0}, "max_plan_checks"),
        ({"stop_horizon_factor": 1.5}, "stop_horizon_factor"),
        ({"speed_tolerance": float("nan")}, "speed_tolerance"),
        ({"stop_speed": -1.0}, "stop_speed"),
    ],
)
def test_bad_pipeline_settings_name_the_field(change: dict, field: str) -> None:
    with pytest.raises(ValueError, match=rf"PipelineConfig\.{field}"):
        PipelineConfig(**change)


def test_config_must_be_a_pipeline_config() -> None:
    with pytest.raises(ValueError, match="PipelineConfig"):
        ShadowedPlanner(ShadowingConfig())  # type: ignore[arg-type]


def test_the_behaviour_model_reaches_the_filter_and_the_planner() -> None:
    model = BehaviourModel(pull_away=2.0)
    config = PipelineConfig(behaviour=model)
    ego, others = _queue(van_ahead=True)
    decision = ShadowedPlanner(config).decide(ego, others, v_max=8.0)
    # the filter's: the pipeline's model plus its own speed-up and pull-away
    assert decision.result.config.behaviour == config.filter_behaviour
    assert config.filter_behaviour == dataclasses.replace(
        model, speed_up=1.0, speed_gain=2.0, speed_up_blocks=False, free_pull_away=2.0
    )
    assert "car" in decision.plan.agent_ids
    assert decision.acceleration < 0.0  # the car may pull away into the ego's way
    # The filter's own behaviour is replaced by the pipeline's (one model for both).
    other = PipelineConfig(
        filter=ShadowingConfig(behaviour=BehaviourModel(brake=1.0)),
        filter_speed_up=0.0,
        filter_pull_away=0.0,
    )
    assert ShadowedPlanner(other).decide(ego, others).result.config.behaviour == other.behaviour
