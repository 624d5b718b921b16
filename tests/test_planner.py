"""Tests of the Risk Maps planner (rs_gym.planner) and its risk model (rs_gym.risk)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import FrozenInstanceError

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from rs_gym.agent import Agent
from rs_gym.behaviour import BehaviourModel
from rs_gym.examples import straight_path
from rs_gym.footprint import footprint_polygons
from rs_gym.path import Path
from rs_gym.planner import Plan, PlannerConfig, RiskMapsPlanner
from rs_gym.risk import rectangle_gap, survival_risk

DT = 0.1  # [s] closed-loop step: the planner is replanned this often
PLANNER = RiskMapsPlanner()
CFG = PLANNER.config
ROAD = Path([[0.0, 0.0], [2000.0, 0.0]])
EGO_ROAD = Path([[0.0, 0.0], [300.0, 0.0]])
CROSSING = Path([[50.0, -150.0], [50.0, 150.0]])  # crosses EGO_ROAD at x = 50


# --------------------------------------------------------------------------- helpers


def bare_gap(a: Agent, b: Agent) -> float:
    """Footprint distance of two agents now, computed with shapely (independent of risk.py)."""
    pa, pb = footprint_polygons(
        np.array([a.position, b.position]),
        np.array([a.path.direction(a.s), b.path.direction(b.s)]),
        np.array([a.length, b.length]),
        np.array([a.width, b.width]),
    )
    return float(shapely.distance(pa, pb))


def predicted_gap(ego: Agent, speeds: np.ndarray, other: Agent, times: np.ndarray) -> float:
    """Smallest bare footprint gap (shapely) between the ego on ``speeds`` and ``other``."""
    arc = ego.s + np.concatenate([[0.0], np.cumsum(0.5 * DT * (speeds[1:] + speeds[:-1]))])
    l_other = other.s + other.speed * times
    ego_poly = footprint_polygons(
        ego.path.position(arc), ego.path.direction(arc), ego.length, ego.width
    )
    other_poly = footprint_polygons(
        other.path.position(l_other), other.path.direction(l_other), other.length, other.width
    )
    return float(shapely.distance(ego_poly, other_poly).min())


def advance(agent: Agent, acceleration: float, dt: float = DT) -> Agent:
    """Integrate one step of a commanded acceleration (speed stays >= 0)."""
    speed = max(agent.speed + acceleration * dt, 0.0)
    s = agent.s + 0.5 * (agent.speed + speed) * dt
    return Agent(agent.id, agent.path, s, speed, agent.length, agent.width, agent.kind)


def advance_by(agent: Agent, t: float) -> Agent:
    """The agent ``t`` seconds later at constant speed."""
    return Agent(agent.id, agent.path, agent.s + agent.speed * t, agent.speed)


def closed_loop(
    ego: Agent, others_at: Callable[[float], Sequence[Agent]], steps: int
) -> tuple[np.ndarray, Agent]:
    """Replan every DT and apply the command; rows of (t, s, speed, acceleration, bare gap)."""
    acceleration = 0.0
    rows = []
    for k in range(steps):
        others = others_at(k * DT)
        plan = PLANNER.plan(ego, others, acceleration=acceleration)
        acceleration = plan.acceleration
        gap = min((bare_gap(ego, o) for o in others), default=math.inf)
        rows.append((k * DT, ego.s, ego.speed, acceleration, gap))
        ego = advance(ego, acceleration)
    return np.array(rows), ego


def crossing_car(seconds_to_conflict: float, speed: float, t: float = 0.0, **kw: float) -> Agent:
    """A car on CROSSING whose centre reaches the conflict point after ``seconds_to_conflict``."""
    return Agent("car", CROSSING, 150.0 - speed * (seconds_to_conflict - t), speed, **kw)


# --------------------------------------------------------------------------- risk model


@st.composite
def rectangles(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, float, float]:
    xy = np.array([draw(st.floats(-15, 15)), draw(st.floats(-15, 15))])
    angle = draw(st.sampled_from([0.0, math.pi / 2, math.pi / 4]) | st.floats(-math.pi, math.pi))
    length = draw(st.sampled_from([4.5, 12.0]) | st.floats(0.5, 15))
    width = draw(st.sampled_from([1.8, 2.5]) | st.floats(0.5, 3))
    return xy, np.array([math.cos(angle), math.sin(angle)]), length, width


@settings(max_examples=300, deadline=None)
@given(rectangles(), rectangles())
def test_rectangle_gap_is_the_exact_footprint_distance(a: tuple, b: tuple) -> None:
    expected = shapely.distance(*footprint_polygons(*map(np.array, zip(a, b, strict=True))))
    assert rectangle_gap(*a, *b) == pytest.approx(expected, abs=1e-9)
    assert rectangle_gap(*b, *a) == pytest.approx(expected, abs=1e-9)


def test_rectangle_gap_detects_crossing_rectangles_without_corner_inside() -> None:
    # A plus sign: no corner of either rectangle lies inside the other, yet they overlap.
    assert rectangle_gap([0, 0], [1, 0], 12.0, 1.0, [0, 0], [0, 1], 12.0, 1.0) == 0.0


def test_survival_risk_probabilities_never_exceed_one() -> None:
    rates = np.full((1, 2, 80), 1e6)  # two certain events from the first step
    severity = np.ones((1, 2, 80))
    agent_risk, curve_risk, no_event = survival_risk(
        rates, severity, np.zeros((1, 80)), np.ones((1, 80)), escape_rate=0.0, dt=0.1
    )
    assert agent_risk.sum() == pytest.approx(1.0)
    assert agent_risk[0, 0] == pytest.approx(0.5)
    assert curve_risk[0] == 0.0
    assert no_event.shape == (1, 80) and no_event.max() < 1e-9


def test_survival_risk_escape_discounts_but_is_not_an_event() -> None:
    rates = np.full((1, 1, 80), 0.01)
    severity = np.ones((1, 1, 80))
    curve = np.zeros((1, 80))
    plain, _, no_event = survival_risk(rates, severity, curve, curve, escape_rate=0.0, dt=0.1)
    discounted, _, same = survival_risk(rates, severity, curve, curve, escape_rate=1.0, dt=0.1)
    assert plain[0, 0] == pytest.approx(1.0 - math.exp(-0.08))
    assert 0.0 < discounted[0, 0] < plain[0, 0]
    assert np.array_equal(no_event, same)
    assert no_event[0, -1] == pytest.approx(math.exp(-0.08))


# --------------------------------------------------------------------------- candidates


def test_candidate_grid_spans_hard_braking_to_moderate_acceleration() -> None:
    plan = PLANNER.plan(Agent("ego", ROAD, 0.0, 8.0), [])
    assert plan.profiles.shape == (CFG.n_candidates, len(CFG.times)) == plan.profiles.shape
    assert CFG.n_candidates >= 15
    assert plan.candidates[0].tolist() == [0.0, 0.0]
    assert np.all(plan.profiles[0] == 8.0)
    assert plan.candidates[:, 0].min() <= -6.0 and plan.candidates[:, 0].max() >= 3.0
    assert np.all(plan.profiles >= 0.0) and np.all(plan.profiles <= CFG.v_max)
    assert np.all(plan.profiles[:, 0] == 8.0)
    assert CFG.horizon == pytest.approx(8.0) and 0.1 <= CFG.dt <= 0.2


def test_ego_above_the_desired_speed_slows_back_gently() -> None:
    plan = PLANNER.plan(Agent("ego", ROAD, 0.0, CFG.v_max + 3.0), [])
    assert np.all(plan.profiles[:, 0] == CFG.v_max + 3.0)  # no jump down
    assert plan.profiles.max() == CFG.v_max + 3.0
    rows, ego = closed_loop(Agent("ego", ROAD, 0.0, CFG.v_max + 3.0), lambda t: [], 100)
    assert rows[:, 3].max() <= 0.0 and rows[:, 3].min() >= -1.0 - 1e-9
    assert CFG.v_max <= ego.speed < CFG.v_max + 0.5


def test_speed_margin_lets_candidates_exceed_v_max_but_keep_speed_still_wins() -> None:
    planner = RiskMapsPlanner(PlannerConfig(speed_margin=3.0))
    plan = planner.plan(Agent("ego", ROAD, 0.0, CFG.v_max), [])
    assert plan.profiles.max() == CFG.v_max + 3.0
    assert plan.index == 0 and plan.acceleration == 0.0  # speed above v_max earns nothing
    faster = plan.profiles[:, -1] > CFG.v_max
    assert np.all(plan.utility[faster] <= plan.utility[0] + 1e-9)


def test_return_deceleration_brings_fast_candidates_back_to_v_max() -> None:
    cfg = PlannerConfig(speed_margin=3.0, return_deceleration=1.0)
    planner = RiskMapsPlanner(cfg)
    plain = RiskMapsPlanner(PlannerConfig(speed_margin=3.0)).profiles(CFG.v_max)
    profiles = planner.profiles(CFG.v_max)
    np.testing.assert_array_equal(profiles[0], plain[0])  # "keep speed" keeps it
    times, (a_h, t_h) = planner.times, planner.candidates.T
    for k in np.nonzero(a_h > 0.0)[0]:
        hold = times <= t_h[k] + 1e-9
        np.testing.assert_allclose(profiles[k, hold], plain[k, hold])  # the hold is unchanged
        peak = plain[k, hold][-1]
        expected = np.maximum(peak - 1.0 * np.maximum(times - t_h[k], 0.0), cfg.v_max)
        np.testing.assert_allclose(profiles[k, ~hold], expected[~hold])
    slower = a_h < 0.0
    np.testing.assert_array_equal(profiles[slower], plain[slower])  # below v_max: unchanged
    assert profiles.min() >= 0.0 and profiles.max() <= cfg.v_max + 3.0
    assert planner.plan(Agent("ego", ROAD, 0.0, CFG.v_max), []).index == 0


def test_speeding_up_to_pass_first_is_one_candidate_with_return_deceleration() -> None:
    # A car will cross 25 m ahead just as the ego, at 8 m/s, gets there. Held to v_max = 8 it
    # can only brake; with a margin alone the speed gained would be kept (and its overspeed
    # paid) to the horizon, so it still brakes; with a return to v_max, "accelerate, pass
    # first, come back to 8 m/s" is one candidate and wins (the paper's Fig. 5 baseline).
    ego = Agent("ego", Path([[0.0, -45.0], [0.0, 200.0]]), 20.0, 8.0)
    car = Agent("car", Path([[-60.0, 0.0], [200.0, 0.0]]), 6.0, 14.0)
    for cfg in (PlannerConfig(v_max=8.0), PlannerConfig(v_max=8.0, speed_margin=3.0)):
        assert RiskMapsPlanner(cfg).plan(ego, [car]).acceleration < 0.0
    cfg = PlannerConfig(v_max=8.0, speed_margin=3.0, return_deceleration=1.0)
    plan = RiskMapsPlanner(cfg).plan(ego, [car])
    assert plan.acceleration > 0.0
    assert plan.speeds.max() > 8.0 and plan.speeds[-1] == pytest.approx(8.0)


# --------------------------------------------------------------------------- free road


def test_free_road_accelerates_gently_up_to_the_desired_speed() -> None:
    rows, ego = closed_loop(Agent("ego", ROAD, 0.0, 6.0), lambda t: [], 150)
    accel, speed = rows[:, 3], rows[:, 2]
    assert accel[0] > 0.0
    assert accel.max() <= 2.0 + 1e-9  # gentle
    assert np.all(np.diff(speed) >= 0.0)  # no oscillation on the way up
    assert ego.speed == pytest.approx(CFG.v_max)
    assert np.all(speed <= CFG.v_max + 1e-12)


def test_free_road_at_the_desired_speed_keeps_it_exactly() -> None:
    rows, ego = closed_loop(Agent("ego", ROAD, 0.0, CFG.v_max), lambda t: [], 60)
    assert np.all(rows[:, 3] == 0.0)
    assert ego.speed == CFG.v_max
    plan = PLANNER.plan(ego, [])
    assert plan.index == 0
    assert plan.cost[0] < np.delete(plan.cost, np.nonzero(plan.profiles[:, -1] == CFG.v_max)).min()


def test_jerk_counts_the_step_from_the_current_acceleration() -> None:
    ego = Agent("ego", ROAD, 0.0, CFG.v_max)
    smooth = PLANNER.plan(ego, [], acceleration=0.0)
    jerky = PLANNER.plan(ego, [], acceleration=2.0)
    assert smooth.comfort[0] == 0.0
    assert jerky.comfort[0] == pytest.approx(CFG.jerk_weight * 2.0**2 / CFG.dt)


# --------------------------------------------------------------------------- stopped car


@pytest.mark.parametrize("distance", [40.0, 60.0, 90.0])
def test_stopped_car_ahead_stops_before_it_comfortably(distance: float) -> None:
    car = Agent("car", ROAD, distance, 0.0)
    rows, ego = closed_loop(Agent("ego", ROAD, 0.0, CFG.v_max), lambda t: [car], 200)
    assert rows[0, 3] < 0.0  # brakes from the start
    assert ego.speed == 0.0
    assert rows[:, 4].min() > 1.0  # no contact, a clear gap left
    assert rows[:, 3].min() >= -3.0 - 1e-9  # comfortable braking when seen in time


def test_command_never_asks_for_a_negative_speed() -> None:
    ego = Agent("ego", ROAD, 0.0, 0.3)
    car = Agent("car", ROAD, 5.5, 0.0)  # 1 m bumper gap
    plan = PLANNER.plan(ego, [car])
    assert plan.acceleration < 0.0 and ego.speed + plan.acceleration * CFG.dt >= 0.0
    brake_only = RiskMapsPlanner(PlannerConfig(accelerations=(-6.0,), hold_times=(1.0,)))
    plan = brake_only.plan(ego, [car])
    assert plan.index == 1 and plan.speeds[1] == 0.0
    assert plan.acceleration == pytest.approx(-ego.speed / CFG.dt)  # not -6: stop, no reverse


@pytest.mark.parametrize("gap", [0.2, 0.5, 1.0])
def test_standing_close_to_a_stopped_car_never_drives_into_it(gap: float) -> None:
    # However certain the model finds contact at such a gap, driving on only makes it worse.
    plan = PLANNER.plan(Agent("ego", ROAD, 0.0, 0.0), [Agent("car", ROAD, 4.5 + gap, 0.0)])
    assert plan.acceleration == 0.0


def test_stopped_car_too_close_to_stop_comfortably_brakes_hard_without_contact() -> None:
    car = Agent("car", ROAD, 20.0, 0.0)  # 15.5 m bumper gap at 12 m/s: needs ~5 m/s^2
    rows, ego = closed_loop(Agent("ego", ROAD, 0.0, CFG.v_max), lambda t: [car], 60)
    assert rows[0, 3] <= -4.0
    assert ego.speed == 0.0
    assert rows[:, 4].min() > 0.5


# --------------------------------------------------------------------------- crossing agent


@pytest.mark.parametrize(("seconds", "speed"), [(4.2, 12.0), (4.2, 15.0), (4.5, 8.0)])
def test_crossing_agent_on_collision_course_is_avoided(seconds: float, speed: float) -> None:
    ego = Agent("ego", EGO_ROAD, 0.0, CFG.v_max)  # reaches the conflict point after ~4.2 s
    car = crossing_car(seconds, speed)
    plan = PLANNER.plan(ego, [car])
    keep = predicted_gap(ego, plan.profiles[0], car, plan.times)
    chosen = predicted_gap(ego, plan.speeds, car, plan.times)
    assert keep == 0.0  # keeping speed would collide
    assert plan.index != 0 and chosen > keep + 2.0
    assert plan.risk[plan.index] < 0.01 * plan.risk[0]
    rows, _ = closed_loop(ego, lambda t: [crossing_car(seconds, speed, t)], 80)
    assert rows[:, 4].min() > 2.0  # it really lets the car pass, with room


@pytest.mark.parametrize(
    "car",
    [
        crossing_car(15.0, 12.0),  # reaches the conflict long after the ego
        crossing_car(-3.0, 12.0),  # already gone
        Agent("car", Path([[50.0, 40.0], [50.0, 300.0]]), 0.0, 12.0),  # driving away from it
        Agent("car", Path([[300.0, 30.0], [-300.0, 30.0]]), 0.0, 15.0),  # a parallel road
        Agent("car", Path([[300.0, 4.0], [-300.0, 4.0]]), 100.0, 12.0),  # oncoming lane
    ],
    ids=["late", "gone", "away", "parallel-road", "oncoming-lane"],
)
def test_agent_far_from_any_conflict_changes_nothing(car: Agent) -> None:
    ego = Agent("ego", EGO_ROAD, 0.0, CFG.v_max)
    rows, _ = closed_loop(ego, lambda t: [advance_by(car, t)], 40)
    assert np.all(rows[:, 3] == 0.0)
    assert PLANNER.plan(ego, [car]).index == 0


def test_per_agent_risk_explains_the_reaction() -> None:
    ego = Agent("ego", EGO_ROAD, 0.0, CFG.v_max)
    threat = crossing_car(4.2, 12.0)
    bystander = Agent("bystander", Path([[300.0, 30.0], [-300.0, 30.0]]), 0.0, 15.0)
    plan = PLANNER.plan(ego, [bystander, threat])
    assert plan.agent_ids == ("bystander", "car")
    assert plan.agent_risk[0, 1] > 100.0 and plan.agent_risk[0, 0] < 1e-6
    assert plan.min_gap[0, 1] == 0.0 and plan.min_gap[0, 0] > 20.0
    assert plan.index != 0


def test_footprint_shape_matters_a_truck_is_not_a_car() -> None:
    ego = Agent("ego", EGO_ROAD, 0.0, CFG.v_max)
    car = crossing_car(2.0, 6.0)  # its centre passes 2.2 s before the ego arrives
    truck = crossing_car(2.0, 6.0, length=12.0, width=2.5)  # same centre, 12 m long
    assert PLANNER.plan(ego, [car]).index == 0
    truck_plan = PLANNER.plan(ego, [truck])
    assert truck_plan.index != 0 and truck_plan.acceleration < 0.0


# --------------------------------------------------------------------------- curve


def curve_path(radius: float, straight: float = 60.0) -> Path:
    theta = np.linspace(0.0, math.pi / 2, 80)
    arc = np.stack([straight + radius * np.sin(theta), radius * (1.0 - np.cos(theta))], axis=1)
    exit_ = arc[-1] + [0.0, 100.0]
    return Path(np.vstack([[[0.0, 0.0]], arc, [exit_]]))


@pytest.mark.parametrize("radius", [10.0, 20.0])
def test_sharp_curve_ahead_slows_below_its_comfortable_speed(radius: float) -> None:
    path = curve_path(radius)
    comfortable = math.sqrt(CFG.lateral_acceleration_max * radius)
    rows, ego = closed_loop(Agent("ego", path, 0.0, CFG.v_max), lambda t: [], 120)
    s, speed = rows[:, 1], rows[:, 2]
    assert ego.s > 60.0 + radius * math.pi / 2  # it drove through the curve
    in_curve = (s > 60.0 + 2.0) & (s < 60.0 + radius * math.pi / 2 - 2.0)
    assert in_curve.any() and speed[in_curve].max() < comfortable
    lateral = speed**2 * np.abs(path.curvature(s))
    assert lateral.max() <= CFG.lateral_acceleration_max
    assert rows[:, 3].min() >= -3.0 - 1e-9  # slowed in time, comfortably


def test_straight_road_has_no_curve_risk() -> None:
    plan = PLANNER.plan(Agent("ego", ROAD, 0.0, CFG.v_max), [])
    assert plan.curve_risk.max() < 0.01  # negligible next to any cost difference


# --------------------------------------------------------------------------- goal


def test_no_utility_beyond_the_end_of_the_route() -> None:
    short = Path([[0.0, 0.0], [50.0, 0.0]])
    plan = PLANNER.plan(Agent("ego", short, 20.0, CFG.v_max), [])
    assert plan.utility.max() == pytest.approx(30.0, rel=1e-3)
    assert plan.index == 0 and plan.acceleration == 0.0  # reaching the goal, no need to rush
    past = PLANNER.plan(Agent("ego", short, 60.0, 5.0), [])
    assert np.all(past.utility == 0.0)
    assert past.acceleration == 0.0


# --------------------------------------------------------------------------- bookkeeping


def random_scene(seed: int, n: int) -> tuple[Agent, list[Agent]]:
    rng = np.random.default_rng(seed)
    ego = Agent("ego", EGO_ROAD, 0.0, float(rng.uniform(0.0, CFG.v_max)))
    others = []
    for k in range(n):
        angle = rng.uniform(0.0, math.pi)
        centre = np.array([rng.uniform(20.0, 100.0), 0.0])
        direction = np.array([math.cos(angle), math.sin(angle)])
        path = Path([centre - 150.0 * direction, centre + 150.0 * direction])
        length, width = (12.0, 2.5) if k % 3 == 0 else (4.5, 1.8)
        others.append(
            Agent(f"a{k}", path, rng.uniform(100.0, 160.0), rng.uniform(0.0, 15.0), length, width)
        )
    return ego, others


@pytest.mark.parametrize("seed", range(5))
def test_cost_bookkeeping(seed: int) -> None:
    ego, others = random_scene(seed, 6)
    plan = PLANNER.plan(ego, others, acceleration=0.3)
    n = CFG.n_candidates
    for name in ("risk", "utility", "comfort", "cost", "curve_risk"):
        assert getattr(plan, name).shape == (n,), name
    assert plan.agent_risk.shape == plan.min_gap.shape == (n, len(others))
    assert plan.agent_ids == tuple(a.id for a in others)
    assert np.array_equal(plan.cost, plan.risk - plan.utility + plan.comfort)
    assert np.allclose(plan.risk, plan.agent_risk.sum(axis=1) + plan.curve_risk)
    assert plan.index == int(np.argmin(plan.cost))
    assert np.array_equal(plan.speeds, plan.profiles[plan.index])
    assert plan.acceleration == pytest.approx((plan.speeds[1] - plan.speeds[0]) / CFG.dt)
    assert np.all(plan.risk >= 0.0) and np.all(plan.comfort >= 0.0)
    assert np.all(np.isfinite(plan.cost))
    distance = 0.5 * CFG.dt * (plan.profiles[:, 1:] + plan.profiles[:, :-1]).sum(axis=1)
    assert np.all(plan.utility <= distance + 1e-9)  # expected progress: no credit after a crash
    free = PLANNER.plan(ego, [])
    assert free.utility[0] == pytest.approx(ego.speed * CFG.horizon, rel=1e-4)
    with pytest.raises(FrozenInstanceError):
        plan.index = 3  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        plan.cost[0] = 0.0
    assert isinstance(plan, Plan) and "Plan(index=" in repr(plan)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.permutations(list(range(7))))
def test_result_does_not_depend_on_the_order_of_others(seed: int, order: list[int]) -> None:
    ego, others = random_scene(seed, 7)
    shuffled = [others[k] for k in order]
    a = PLANNER.plan(ego, others)
    b = PLANNER.plan(ego, shuffled)
    assert a.index == b.index and a.acceleration == b.acceleration
    assert np.array_equal(a.cost, b.cost)
    assert np.array_equal(a.agent_risk[:, order], b.agent_risk)
    assert np.array_equal(a.min_gap[:, order], b.min_gap)
    assert b.agent_ids == tuple(o.id for o in shuffled)


def test_planner_holds_no_state_between_calls() -> None:
    ego, others = random_scene(1, 5)
    first = PLANNER.plan(ego, others)
    PLANNER.plan(*random_scene(2, 9))
    again = PLANNER.plan(ego, others)
    assert np.array_equal(first.cost, again.cost)


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"horizon": -8.0}, "PlannerConfig.horizon"),
        ({"horizon": 8.05}, "multiple"),
        ({"dt": float("nan")}, "PlannerConfig.dt"),
        ({"v_max": 0.0}, "PlannerConfig.v_max"),
        ({"accelerations": ()}, "PlannerConfig.accelerations is empty"),
        ({"hold_times": []}, "PlannerConfig.hold_times is empty"),
        ({"accelerations": (-1.0, 0.0)}, "must not contain 0"),
        ({"accelerations": (-1.0, float("inf"))}, "PlannerConfig.accelerations[1]"),
        ({"hold_times": (1.0, -2.0)}, "PlannerConfig.hold_times[1]"),
        ({"accelerations": "fast"}, "sequence"),
        ({"jerk_weight": -1.0}, "PlannerConfig.jerk_weight"),
        ({"collision_beta": float("nan")}, "PlannerConfig.collision_beta"),
        ({"severity_base": "big"}, "PlannerConfig.severity_base"),
        ({"d_min": float("inf")}, "PlannerConfig.d_min"),
        ({"escape_rate": -0.1}, "PlannerConfig.escape_rate"),
    ],
)
def test_bad_config_raises_naming_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        PlannerConfig(**kwargs)


def test_bad_state_raises() -> None:
    ego = Agent("ego", ROAD, 0.0, 10.0)
    with pytest.raises(ValueError, match="speed"):
        Agent("ego", ROAD, 0.0, float("nan"))
    with pytest.raises(ValueError, match="acceleration"):
        PLANNER.plan(ego, [], acceleration=float("nan"))
    with pytest.raises(ValueError, match="acceleration"):
        PLANNER.plan(ego, [], acceleration=None)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="ego's id"):
        PLANNER.plan(ego, [Agent("ego", ROAD, 50.0, 1.0)])
    with pytest.raises(ValueError, match="duplicate"):
        PLANNER.plan(ego, [Agent("a", ROAD, 50.0, 1.0), Agent("a", ROAD, 80.0, 1.0)])
    with pytest.raises(ValueError, match="sequence"):
        PLANNER.plan(ego, Agent("a", ROAD, 50.0, 1.0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="config"):
        RiskMapsPlanner({"v_max": 10.0})  # type: ignore[arg-type]


def test_custom_config_is_used() -> None:
    slow = RiskMapsPlanner(PlannerConfig(v_max=5.0, horizon=4.0, dt=0.2))
    plan = slow.plan(Agent("ego", ROAD, 0.0, 5.0), [])
    assert plan.profiles.shape[1] == 21
    assert plan.profiles.max() == 5.0 and plan.acceleration == 0.0


# --- followers brake for the ego (PlannerConfig.followers_yield) --------------------------------


def test_followers_are_the_agents_behind_the_ego_in_its_lane() -> None:
    from rs_gym.planner import followers

    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=100.0, speed=5.0)
    others = [
        Agent("behind", road, s=80.0, speed=8.0),
        Agent("ahead", road, s=120.0, speed=8.0),
        Agent("next_lane", straight_path((0.0, 3.5), (300.0, 3.5)), s=80.0, speed=8.0),
        Agent("oncoming", straight_path((300.0, 0.5), (0.0, 0.5)), s=220.0, speed=8.0),
        Agent("crossing", straight_path((90.0, -50.0), (90.0, 50.0)), s=50.0, speed=8.0),
    ]
    assert followers(ego, others).tolist() == [True, False, False, False, False]


@pytest.mark.parametrize("behind", [6.0, 10.0, 15.0, 20.0, 30.0])
@pytest.mark.parametrize("gap_ahead", [0.3, 0.5, 1.0])
def test_a_follower_never_pushes_the_ego_into_the_car_ahead(
    behind: float, gap_ahead: float
) -> None:
    # The ego stands just behind a stopped car; a car comes up from behind at 8 m/s.
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=100.0, speed=0.0)
    ahead = Agent("ahead", road, s=100.0 + 4.5 + gap_ahead, speed=0.0)
    follower = Agent("follower", road, s=100.0 - behind, speed=8.0)
    config = PlannerConfig(v_max=10.0, speed_margin=3.0, return_deceleration=1.0)
    yielding = RiskMapsPlanner(dataclasses.replace(config, followers_yield=True))
    plan = yielding.plan(ego, [ahead, follower])
    assert plan.acceleration <= 0.0
    assert np.all(plan.speeds == 0.0)
    assert np.all(plan.agent_risk[:, 1] == 0.0)  # the follower adds no risk
    assert plan.min_gap[plan.index, 1] == pytest.approx(behind - 4.5)


def test_the_constant_speed_follower_made_the_paper_planner_creep_forward() -> None:
    # The failure followers_yield removes (issue: boxed in, the ego crept into the car ahead).
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=100.0, speed=0.0)
    ahead = Agent("ahead", road, s=105.0, speed=0.0)
    follower = Agent("follower", road, s=90.0, speed=8.0)
    assert RiskMapsPlanner(PlannerConfig(v_max=10.0)).plan(ego, [ahead, follower]).acceleration > 0


def test_followers_yield_must_be_a_bool() -> None:
    with pytest.raises(ValueError, match="followers_yield"):
        PlannerConfig(followers_yield=1)  # type: ignore[arg-type]


# --- an agent seen braking to a stand is predicted to stop (PlannerConfig.braking_stops) --------


def _default_planner(**changes: object) -> tuple[RiskMapsPlanner, BehaviourModel]:
    from rs_gym.pipeline import PipelineConfig

    config = PipelineConfig.default()
    planner = dataclasses.replace(config.planner, v_max=8.0, **changes)  # type: ignore[arg-type]
    assert config.behaviour is not None
    return RiskMapsPlanner(planner), config.behaviour


def _braking_crosser(stop_y: float) -> Agent:
    """A car driving north across the ego's road (x = 100), braking at 2 m/s^2 from 6 m/s so
    that its front bumper stops at ``y = stop_y``."""
    cross = straight_path((100.0, -100.0), (100.0, 100.0))
    return Agent("car", cross, s=100.0 + stop_y - 9.0 - 2.25, speed=6.0, acceleration=-2.0)


def test_stopping_rows_drop_constant_speed_of_agents_braking_to_a_stand_only() -> None:
    from rs_gym.planner import stopping_rows

    road = straight_path((0.0, 0.0), (300.0, 0.0))
    model = BehaviourModel(keep_acceleration=True, brake=3.0)
    agents = [
        Agent("stops", road, s=10.0, speed=6.0, acceleration=-2.0),  # stands after 3 s
        Agent("slows", road, s=40.0, speed=10.0, acceleration=-0.5),  # 20 s: beyond 8 s
        Agent("steady", road, s=70.0, speed=6.0),  # only the model's brake interval
        Agent("speeds", road, s=90.0, speed=3.0, acceleration=1.0),
    ]
    rows = model.rows(agents)
    kept = stopping_rows(rows, agents, 8.0)
    by_agent = [kept.acceleration[kept.owner == k].tolist() for k in range(len(agents))]
    assert by_agent == [[-2.0, -3.0], [0.0, -0.5, -3.0], [0.0, -3.0], [0.0, 1.0, -3.0]]
    calm = [Agent("a", road, s=10.0, speed=6.0)]
    calm_rows = model.rows(calm)
    assert stopping_rows(calm_rows, calm, 8.0) is calm_rows  # nobody braking: unchanged


@pytest.mark.parametrize("stop_y", [-12.0, -8.0])
@pytest.mark.parametrize(("ego_s", "ego_v"), [(80.0, 5.0), (85.0, 3.0)])
def test_a_car_braking_to_a_stop_before_the_ego_s_way_does_not_hold_it_up(
    stop_y: float, ego_s: float, ego_v: float
) -> None:
    # The deadlock of issue 30: a crossing car yields (brakes to stop short of the ego's
    # lane); at constant speed it would cross, so the paper's prediction made the ego wait.
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=ego_s, speed=ego_v)
    car = _braking_crosser(stop_y)
    planner, model = _default_planner()
    assert planner.plan(ego, [car], behaviour=model).acceleration > 0.0
    planner, model = _default_planner(braking_stops=False)
    assert planner.plan(ego, [car], behaviour=model).acceleration < 0.0


@pytest.mark.parametrize(("ego_s", "ego_v"), [(80.0, 5.0), (85.0, 3.0)])
def test_a_car_braking_to_a_stop_inside_the_ego_s_way_still_holds_it_up(
    ego_s: float, ego_v: float
) -> None:
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=ego_s, speed=ego_v)
    planner, model = _default_planner()
    assert planner.plan(ego, [_braking_crosser(0.0)], behaviour=model).acceleration < 0.0


def test_braking_stops_needs_a_behaviour_model_and_a_bool() -> None:
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=85.0, speed=3.0)
    car = _braking_crosser(-12.0)
    on = RiskMapsPlanner(PlannerConfig(v_max=8.0, braking_stops=True)).plan(ego, [car])
    off = RiskMapsPlanner(PlannerConfig(v_max=8.0)).plan(ego, [car])
    assert on.acceleration == off.acceleration  # constant speed: nothing to drop
    with pytest.raises(ValueError, match="braking_stops"):
        PlannerConfig(braking_stops=1)  # type: ignore[arg-type]


def test_a_follower_that_does_not_brake_is_not_assumed_to_yield() -> None:
    # Strict crowded traffic: the follower does not react to the ego; assumed to yield
    # (followers_yield, the default before issue 30) it ran into the ego in 4 of 4 episodes.
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=100.0, speed=4.0)
    follower = Agent("follower", road, s=88.0, speed=8.0)
    planner, model = _default_planner()
    pushed = planner.plan(ego, [follower], behaviour=model)
    assert pushed.agent_risk[0, 0] > 10.0 and pushed.acceleration > 0.0  # keeping 4 m/s is risky
    braking = dataclasses.replace(follower, acceleration=-3.0)  # it shows it yields
    plan = planner.plan(ego, [braking], behaviour=model)
    assert plan.agent_risk[0, 0] < 0.01 * pushed.agent_risk[0, 0]


@pytest.mark.parametrize("behind", [10.0, 15.0, 20.0])
def test_a_braking_follower_does_not_push_the_default_ego_into_the_car_ahead(
    behind: float,
) -> None:
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=100.0, speed=0.0)
    ahead = Agent("ahead", road, s=100.0 + 4.5 + 0.5, speed=0.0)
    # braking hard enough to stop 2 m behind the ego
    gap = behind - 4.5 - 2.0
    follower = Agent("follower", road, s=100.0 - behind, speed=8.0, acceleration=-64.0 / (2 * gap))
    planner, model = _default_planner()
    plan = planner.plan(ego, [ahead, follower], behaviour=model)
    assert plan.acceleration <= 0.0 and np.all(plan.speeds == 0.0)


@pytest.mark.xfail(
    strict=True,
    reason="issue 30: a follower closing at 8 m/s without braking pushes the default ego (no"
    " longer followers_yield) into the stopped car 0.5 m ahead, as it did the paper's planner",
)
def test_a_follower_that_does_not_brake_pushes_the_boxed_in_ego_into_the_car_ahead() -> None:
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=100.0, speed=0.0)
    ahead = Agent("ahead", road, s=100.0 + 4.5 + 0.5, speed=0.0)
    follower = Agent("follower", road, s=85.0, speed=8.0)
    planner, model = _default_planner()
    assert planner.plan(ego, [ahead, follower], behaviour=model).acceleration <= 0.0
