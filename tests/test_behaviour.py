"""Behaviour models beyond constant velocity (rs_gym.behaviour) in the filter."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rs_gym import Agent, ShadowingConfig, risk_shadowing, risk_shadowing_multipath
from rs_gym.behaviour import BehaviourModel, Hypothesis, hypothesis_arclength
from rs_gym.examples import grid_paths, random_scene, straight_path, truck_example
from rs_gym.multipath import risk_shadowing_hypotheses

PATHS = grid_paths(blocks=1, spacing=60.0)
PULL = BehaviourModel(pull_away=2.0, pull_away_speed=3.0)
FULL = BehaviourModel(pull_away=2.0, pull_away_speed=3.0, brake=4.0, speed_up=1.0, speed_gain=4.0)


def test_hypotheses_sample_the_interval_at_its_ends() -> None:
    road = straight_path((0.0, 0.0), (100.0, 0.0))
    standing = Agent("a", road, s=0.0, speed=0.2)
    moving = Agent("b", road, s=0.0, speed=9.0)
    assert FULL.hypotheses(standing) == (Hypothesis(0.0, 0.2), Hypothesis(2.0, 3.0))
    assert FULL.hypotheses(moving) == (
        Hypothesis(0.0, 9.0),
        Hypothesis(-4.0, 0.0),
        Hypothesis(1.0, 13.0),
    )
    assert BehaviourModel().hypotheses(moving) == (Hypothesis(0.0, 9.0),)
    assert BehaviourModel().is_constant_speed and not PULL.is_constant_speed


def test_top_speed_caps_every_speed_up() -> None:
    road = straight_path((0.0, 0.0), (100.0, 0.0))
    capped = dataclasses.replace(FULL, top_speed=10.0, keep_acceleration=True, keep_speed=12.0)
    assert capped.hypotheses(Agent("b", road, s=0.0, speed=9.0))[-1] == Hypothesis(1.0, 10.0)
    # at its top speed an agent has no speed-up, and brakes as before
    assert capped.hypotheses(Agent("c", road, s=0.0, speed=10.0)) == (
        Hypothesis(0.0, 10.0),
        Hypothesis(-4.0, 0.0),
    )
    standing = Agent("a", road, s=0.0, speed=0.2)
    assert dataclasses.replace(FULL, top_speed=2.5).hypotheses(standing)[-1] == Hypothesis(2.0, 2.5)
    assert dataclasses.replace(FULL, top_speed=0.0).hypotheses(standing) == (Hypothesis(0.0, 0.2),)
    pulling = Agent("d", road, s=0.0, speed=9.0, acceleration=2.0)
    assert capped.hypotheses(pulling)[1] == Hypothesis(2.0, 10.0)  # the kept acceleration too
    assert FULL.top_speed is None  # the default: no cap


def test_constant_acceleration_motions_stop_at_their_cap() -> None:
    t = np.arange(0.0, 8.01, 1.0)
    arc = hypothesis_arclength([0.0, 0.0, 5.0], [0.0, 10.0, 5.0], [2.0, -4.0, 0.0], [3.0, 0, 5], t)
    # pull away: 2 m/s^2 to 3 m/s (1.5 s, 2.25 m), then 3 m/s
    np.testing.assert_allclose(arc[0], [0, 1, 3.75, 6.75, 9.75, 12.75, 15.75, 18.75, 21.75])
    # brake from 10 m/s at 4 m/s^2: stands after 2.5 s and 12.5 m
    np.testing.assert_allclose(arc[1], [0, 8, 12, 12.5, 12.5, 12.5, 12.5, 12.5, 12.5])
    assert np.array_equal(arc[2], 5.0 + 5.0 * t)  # constant speed, exactly


def _without_config(result: object) -> object:
    return dataclasses.replace(result, config=None)  # type: ignore[type-var]


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 12),
    rule=st.sampled_from(["follower", "both"]),
)
def test_a_zero_interval_is_exactly_the_papers_filter(seed: int, n: int, rule: str) -> None:
    ego, others = random_scene(n, np.random.default_rng(seed), paths=PATHS)
    paper = risk_shadowing(ego, others, ShadowingConfig(rear_end=rule))
    zero = risk_shadowing(ego, others, ShadowingConfig(rear_end=rule, behaviour=BehaviourModel()))
    assert _without_config(zero) == _without_config(paper)


def _queue(truck_speed: float) -> tuple[Agent, list[Agent]]:
    # A truck rolls slowly (or stands) on a road the ego is about to cross; a car stands
    # queued 1 m behind it.
    road = straight_path((-100.0, 0.0), (100.0, 0.0))
    ego = Agent("ego", straight_path((10.0, -60.0), (10.0, 60.0)), s=45.0, speed=8.0)
    truck = Agent("truck", road, s=98.0, speed=truck_speed, length=12.0, width=2.5)
    car = Agent("car", road, s=98.0 - 6.0 - 2.25 - 1.0, speed=0.0)
    return ego, [car, truck]


def test_a_queued_car_that_may_pull_away_is_shadowed_by_the_truck_it_waits_for() -> None:
    ego, others = _queue(truck_speed=1.5)
    paper = risk_shadowing(ego, others)
    assert paper.reason["car"] == "out_of_reach"  # constant speed: it stays where it is
    result = risk_shadowing(ego, others, ShadowingConfig(behaviour=PULL))
    assert result.reason == {"car": "shadowed", "truck": "relevant"}
    assert result.blocked_by["car"] == "truck"
    lo, hi = result.reachability["car"]
    point = result.collision_points["car"][0]
    assert point.other == "truck" and lo < hi == point.l  # it pulls away into the truck's back


def test_a_blocker_that_may_speed_away_casts_no_shadow() -> None:
    ego, others = _queue(truck_speed=1.5)
    result = risk_shadowing(ego, others, ShadowingConfig(behaviour=FULL))
    # The truck may speed up by 4 m/s: then the car pulling away to 3 m/s never reaches it,
    # so the truck does not surely stay in its way, and the car may reach the ego.
    assert result.reason["car"] == "relevant"
    assert result.blocked_by["car"] is None


def test_a_queue_that_pulls_away_together_is_no_shadow() -> None:
    ego, others = _queue(truck_speed=0.0)
    # Both stand; each may pull away at 2 m/s^2 to 3 m/s. If both do, the car follows the
    # truck 1 m behind and never hits it: the truck does not surely block it.
    result = risk_shadowing(ego, others, ShadowingConfig(behaviour=PULL))
    assert result.reason["car"] == "relevant"
    assert risk_shadowing(ego, others).reason["car"] == "out_of_reach"


def test_an_agent_is_kept_if_any_hypothesis_reaches_the_ego() -> None:
    # A car 60 m before a crossing at 5 m/s: at constant speed it gets 40 m in the horizon,
    # not to the ego's road. If it speeds up by 4 m/s at 1 m/s^2, it gets 64 m: across.
    ego = Agent("ego", straight_path((0.0, -100.0), (0.0, 100.0)), s=60.0, speed=10.0)
    car = Agent("car", straight_path((-100.0, -2.0), (100.0, -2.0)), s=40.0, speed=5.0)
    assert risk_shadowing(ego, [car]).reason == {"car": "out_of_reach"}
    faster = BehaviourModel(speed_up=1.0, speed_gain=4.0)
    result = risk_shadowing(ego, [car], ShadowingConfig(behaviour=faster))
    assert result.relevant == ("car",)
    assert result.reachability["car"][1] == pytest.approx(104.0)


KEEP = BehaviourModel(keep_acceleration=True, keep_speed=12.0, keep_min=0.2)


def test_an_observed_acceleration_is_kept_as_a_hypothesis() -> None:
    road = straight_path((0.0, 0.0), (100.0, 0.0))
    pulling = Agent("a", road, s=0.0, speed=1.0, acceleration=2.0)
    braking = Agent("b", road, s=0.0, speed=9.0, acceleration=-3.0)
    steady = Agent("c", road, s=0.0, speed=9.0, acceleration=0.1)
    fast = Agent("d", road, s=0.0, speed=13.0, acceleration=1.0)
    assert KEEP.hypotheses(pulling) == (Hypothesis(0.0, 1.0), Hypothesis(2.0, 12.0))
    assert KEEP.hypotheses(braking) == (Hypothesis(0.0, 9.0), Hypothesis(-3.0, 0.0))
    assert KEEP.hypotheses(steady) == (Hypothesis(0.0, 9.0),)  # below keep_min: steady
    assert KEEP.hypotheses(fast) == (Hypothesis(0.0, 13.0),)  # already above keep_speed
    assert BehaviourModel().hypotheses(pulling) == (Hypothesis(0.0, 1.0),)  # ignored
    assert not KEEP.is_constant_speed


def test_a_car_pulling_away_from_its_hold_line_is_not_out_of_reach() -> None:
    # The dense-traffic collision (left turn, seed 1052): a car at its hold line, 9 m before
    # the ego's way, has started to move (1 m/s, 2 m/s^2). At constant speed it gets 4 m in
    # the 4 s horizon, not to the ego's way; keeping its acceleration it gets 20 m, across.
    ego = Agent("ego", straight_path((0.0, -60.0), (0.0, 60.0)), s=50.0, speed=2.0)
    car = Agent("car", straight_path((-60.0, 0.0), (60.0, 0.0)), s=48.0, speed=1.0)
    pulling = dataclasses.replace(car, acceleration=2.0)
    assert risk_shadowing(ego, [pulling], ShadowingConfig(horizon=4.0)).reason == {
        "car": "out_of_reach"
    }
    config = ShadowingConfig(horizon=4.0, behaviour=KEEP)
    assert risk_shadowing(ego, [car], config).reason == {"car": "out_of_reach"}  # it stands
    assert risk_shadowing(ego, [pulling], config).relevant == ("car",)


def test_an_agent_acceleration_must_be_finite() -> None:
    road = straight_path((0.0, 0.0), (100.0, 0.0))
    with pytest.raises(ValueError, match="acceleration"):
        Agent("a", road, s=0.0, speed=1.0, acceleration=float("nan"))


def test_the_cost_is_polynomial_in_queued_agents() -> None:
    # Ten queued cars on one road: the multipath enumeration needed 2^10 joint hypotheses
    # (and refused); per-agent hypotheses need pairs x 2 x 2 encounters.
    road = straight_path((-200.0, 0.0), (100.0, 0.0))
    ego = Agent("ego", straight_path((10.0, -60.0), (10.0, 60.0)), s=45.0, speed=8.0)
    truck = Agent("truck", road, s=198.0, speed=1.5, length=12.0, width=2.5)
    queue = [Agent(f"q{k}", road, s=188.0 - 6.0 * k, speed=0.0) for k in range(10)]
    with pytest.raises(ValueError, match="exceed max_combinations"):
        risk_shadowing_multipath(ego, [*([a, dataclasses.replace(a, speed=3.0)] for a in queue)])
    result = risk_shadowing(ego, [*queue, truck], ShadowingConfig(behaviour=PULL))
    assert set(result.filtered) == {f"q{k}" for k in range(10)}
    assert result.blocked_by["q0"] == "truck"  # the first waits for the rolling truck


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("pull_away", -1.0),
        ("brake", float("nan")),
        ("speed_up", "1"),
        ("stopped", float("inf")),
        ("keep_speed", -1.0),
        ("keep_acceleration", 1),
        ("top_speed", -1.0),
        ("top_speed", float("nan")),
    ],
)
def test_bad_behaviour_settings_name_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=rf"BehaviourModel\.{field}"):
        BehaviourModel(**{field: value})


def test_behaviour_settings_that_contradict_each_other() -> None:
    with pytest.raises(ValueError, match="pull_away_speed"):
        BehaviourModel(pull_away=2.0, pull_away_speed=0.3)
    with pytest.raises(ValueError, match="speed_gain"):
        BehaviourModel(speed_up=1.0, speed_gain=0.0)
    # only the hypotheses filter combines them (tests/test_multipath.py): risk_shadowing
    # refuses the pair at the call, its wrapper at construction
    combined = ShadowingConfig(behaviour=PULL, expiring_shadows=True)
    ego, others = truck_example()
    with pytest.raises(ValueError, match="does not combine"):
        risk_shadowing(ego, others, combined)
    with pytest.raises(ValueError, match=r"ShadowingConfig\.behaviour"):
        ShadowingConfig(behaviour={"pull_away": 2.0})  # type: ignore[arg-type]


# --- in the planner ------------------------------------------------------------------------


def test_a_zero_interval_is_the_papers_planner() -> None:
    from rs_gym import RiskMapsPlanner

    planner = RiskMapsPlanner()
    for seed in range(20):
        ego, others = random_scene(2 + seed % 6, np.random.default_rng(seed), paths=PATHS)
        paper = planner.plan(ego, others)
        zero = planner.plan(ego, others, behaviour=BehaviourModel())
        # The same numbers up to rounding (the uncertainty stretch is summed in another order).
        np.testing.assert_allclose(zero.cost, paper.cost, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(zero.agent_risk, paper.agent_risk, rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(zero.min_gap, paper.min_gap, rtol=1e-12, atol=1e-12)
        assert zero.index == paper.index


def test_the_planner_brakes_for_a_car_that_may_pull_away_and_counts_it_once() -> None:
    from rs_gym import PlannerConfig, RiskMapsPlanner

    # A car stands 8 m before the crossing the ego reaches in 2.5 s.
    ego = Agent("ego", straight_path((0.0, -60.0), (0.0, 60.0)), s=40.0, speed=8.0)
    car = Agent("car", straight_path((-60.0, 0.0), (60.0, 0.0)), s=52.0, speed=0.0)
    planner = RiskMapsPlanner(PlannerConfig(v_max=8.0))
    assert planner.plan(ego, [car]).acceleration == 0.0  # it stays: nothing to do
    plan = planner.plan(ego, [car], behaviour=PULL)
    assert plan.acceleration < 0.0
    assert plan.agent_ids == ("car",) and plan.agent_risk.shape == (len(plan.cost), 1)


# -- a speed-up for reach only (BehaviourModel.speed_up_blocks) -------------------------------


def _held_car() -> tuple[Agent, list[Agent]]:
    """A car held up by a slow truck crossing its way; the ego waits beyond both."""
    lane = straight_path((30.0, -40.0), (30.0, 100.0))
    ego = Agent("ego", lane, s=30.0, speed=5.0)
    car = Agent("car", straight_path((-60.0, 0.0), (120.0, 0.0)), s=30.0, speed=10.0)
    truck = Agent(
        "truck", straight_path((0.0, 20.0), (0.0, -200.0)), s=20.0, speed=2.0, length=12.0
    )
    return ego, [car, truck]


def test_the_speed_up_rows_are_marked_reach_only() -> None:
    model = BehaviourModel(speed_up=1.0, speed_gain=2.0, speed_up_blocks=False)
    ego, others = _held_car()
    rows = model.rows([ego, *others], fixed=1)
    speed_up = rows.acceleration == 1.0
    assert speed_up.sum() == 2  # the car's and the truck's
    np.testing.assert_array_equal(rows.blocking, ~speed_up)
    part = rows.restrict([0, 2])
    np.testing.assert_array_equal(part.blocking, part.acceleration != 1.0)
    assert BehaviourModel(speed_up=1.0).rows([ego, *others], fixed=1).blocks is None


@pytest.mark.parametrize("hypotheses", [False, True])
def test_a_reach_only_speed_up_keeps_the_blocker_s_shadow(hypotheses: bool) -> None:
    """The truck may speed up out of the car's way: with its speed-up blocking too, it no
    longer surely holds the car (kept); reach-only, its shadow stays (the car is filtered,
    shadowed by the truck), in the one-path filter and the multi-path one alike."""
    ego, others = _held_car()
    found = {}
    for blocks in (True, False):
        model = BehaviourModel(speed_up=1.0, speed_gain=2.0, speed_up_blocks=blocks)
        config = ShadowingConfig(behaviour=model)
        if hypotheses:
            found[blocks] = risk_shadowing_hypotheses(ego, others, config).filtered
        else:
            found[blocks] = risk_shadowing(ego, others, config).filtered
    assert "car" not in found[True]
    assert "car" in found[False]


def test_speed_up_blocks_must_be_a_bool() -> None:
    with pytest.raises(ValueError, match=r"BehaviourModel\.speed_up_blocks"):
        BehaviourModel(speed_up_blocks=0)  # type: ignore[arg-type]


# -- a pull-away for reach only for every standing agent (BehaviourModel.free_pull_away) -----


FREE = BehaviourModel(pull_away=2.0, pull_away_speed=3.0, queued_only=True, free_pull_away=2.0)


def test_a_free_pull_away_is_a_reach_only_row_of_the_standing_agents_not_queued() -> None:
    ego, others = _queue(truck_speed=0.0)  # the car is queued behind the standing truck
    rows = FREE.rows([ego, *others], fixed=1)
    assert rows.ids[1:] == ("car\x1f1", "car\x1f2", "truck\x1f3", "truck\x1f4")
    np.testing.assert_array_equal(rows.acceleration, [0.0, 0.0, 2.0, 0.0, 2.0])
    np.testing.assert_array_equal(rows.cap, [8.0, 0.0, 3.0, 0.0, 3.0])
    # the queued car's pull-away blocks as before; the free one of the truck counts for reach
    np.testing.assert_array_equal(rows.blocking, [True, True, True, True, False])
    moving = Agent("m", others[0].path, s=0.0, speed=5.0)
    assert FREE.hypotheses(moving) == (Hypothesis(0.0, 5.0),)
    assert not BehaviourModel(free_pull_away=1.0).is_constant_speed


@pytest.mark.parametrize("hypotheses", [False, True])
def test_a_free_pull_away_keeps_a_waiting_agent_and_its_shadow(hypotheses: bool) -> None:
    """The truck stands 6 m before the ego's way with a free road ahead: standing, it is out
    of reach; pulling away it reaches the ego, so it is kept. As a blocker it is judged
    standing, so the car queued behind it stays shadowed."""
    ego, others = _queue(truck_speed=0.0)
    found = {}
    for free in (0.0, 2.0):
        config = ShadowingConfig(behaviour=dataclasses.replace(FREE, free_pull_away=free))
        if hypotheses:
            found[free] = dict(risk_shadowing_hypotheses(ego, others, config).reason)
        else:
            found[free] = dict(risk_shadowing(ego, others, config).reason)
    assert found[0.0] == {"car": "shadowed", "truck": "out_of_reach"}
    assert found[2.0] == {"car": "shadowed", "truck": "relevant"}


def test_bad_free_pull_away_raises_naming_the_field() -> None:
    with pytest.raises(ValueError, match=r"BehaviourModel\.free_pull_away"):
        BehaviourModel(free_pull_away=-1.0)
    with pytest.raises(ValueError, match=r"BehaviourModel\.pull_away_speed"):
        BehaviourModel(free_pull_away=1.0, pull_away_speed=0.2)
