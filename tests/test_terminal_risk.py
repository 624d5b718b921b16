"""The planner's terminal standing risk (``PlannerConfig.terminal_horizon``, rs_gym.planner).

A plan that ends standing leaves the ego where it stopped after the horizon too. The terminal
standing risk judges that spot against the agents that will pass it after the horizon, so
"stop before the conflict area" beats "stop inside it" when the crossing agent is still
beyond the horizon.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rs_gym.agent import Agent
from rs_gym.behaviour import BehaviourModel
from rs_gym.path import Path
from rs_gym.planner import PlannerConfig, RiskMapsPlanner
from rs_gym.risk import rectangle_gap

DT = 0.1  # [s] closed-loop step
EGO_ROAD = Path([[0.0, 0.0], [300.0, 0.0]])
CROSSING = Path([[50.0, -300.0], [50.0, 300.0]])  # crosses EGO_ROAD at x = 50
ON = RiskMapsPlanner(PlannerConfig(terminal_horizon=8.0))  # opt-in (off by default)
OFF = RiskMapsPlanner()


def crossing_car(distance: float, speed: float = 10.0) -> Agent:
    """A car on CROSSING whose centre is ``distance`` metres before the conflict point."""
    return Agent("car", CROSSING, 300.0 - distance, speed)


def standing(s: float) -> Agent:
    return Agent("ego", EGO_ROAD, s, 0.0)


def test_it_is_off_by_default_and_documented_in_seconds() -> None:
    off = PlannerConfig()
    assert (off.terminal_horizon, off.terminal_dt, off.terminal_speed) == (0.0, 1.0, 1.0)
    assert off.terminal_times.size == 0
    cfg = ON.config
    assert cfg.terminal_times[0] == cfg.horizon
    assert cfg.terminal_times[-1] == pytest.approx(cfg.horizon + cfg.terminal_horizon)


def test_standing_inside_the_way_of_a_car_beyond_the_horizon_is_risky() -> None:
    # The car arrives after 12 s: beyond the 8 s horizon, within the terminal 16 s.
    car = crossing_car(120.0)
    inside = ON.plan(standing(50.0), [car])
    before = ON.plan(standing(44.0), [car])  # front bumper 3.85 m before the car's side
    assert OFF.plan(standing(50.0), [car]).risk[0] < 0.01  # the horizon alone sees ~nothing
    assert inside.terminal_risk[0] > ON.config.severity_base * 0.3  # near-certain, discounted
    assert before.terminal_risk[0] < 1.0
    # a plan that leaves the spot fast enough carries no terminal risk
    moving = inside.profiles[:, -1] >= ON.config.terminal_speed
    assert moving.any() and np.all(inside.terminal_risk[moving] == 0.0)


def test_it_is_part_of_the_agent_risk_and_of_the_cost() -> None:
    plan = ON.plan(standing(50.0), [crossing_car(120.0)])
    assert np.allclose(plan.risk, plan.agent_risk.sum(axis=1) + plan.curve_risk)
    off = OFF.plan(standing(50.0), [crossing_car(120.0)])
    assert np.allclose(plan.risk - plan.terminal_risk, off.risk)
    assert np.array_equal(off.terminal_risk, np.zeros(len(off.cost)))


def test_a_scene_that_no_longer_changes_adds_nothing() -> None:
    # standing 2 m behind a standing car: what the horizon costs, no more
    ahead = Agent("car", EGO_ROAD, 50.0 + 4.5 + 2.0, 0.0)
    plan = ON.plan(standing(50.0), [ahead])
    assert np.all(plan.terminal_risk == 0.0)
    assert np.array_equal(plan.cost, OFF.plan(standing(50.0), [ahead]).cost)


def test_an_agent_that_has_passed_adds_nothing() -> None:
    gone = Agent("car", CROSSING, 300.0 + 20.0, 10.0)  # 20 m past the conflict, driving away
    assert np.all(ON.plan(standing(50.0), [gone]).terminal_risk == 0.0)


def test_a_creeping_plan_is_judged_at_its_final_speed() -> None:
    # 0.5 m/s (below terminal_speed) does not clear the crossing lane within 8 s
    ego = Agent("ego", EGO_ROAD, 49.0, 0.5)
    plan = ON.plan(ego, [crossing_car(120.0)])
    assert plan.terminal_risk[0] > 50.0  # candidate 0 keeps 0.5 m/s


def test_behaviour_hypotheses_are_continued_beyond_the_horizon() -> None:
    # A car that has just pulled away (1 m/s, 2 m/s^2) 150 m before the conflict: at constant
    # speed it drives 16 m in 16 s; keeping its acceleration up to 12 m/s it drives 66 m within
    # the horizon and reaches the ego's spot after about 15 s.
    car = Agent("car", CROSSING, 300.0 - 150.0, 1.0, acceleration=2.0)
    ego = standing(50.0)
    model = BehaviourModel(keep_acceleration=True, keep_speed=12.0)
    assert ON.plan(ego, [car]).terminal_risk[0] < 1.0
    assert ON.plan(ego, [car], behaviour=model).terminal_risk[0] > 100.0


def run_closed_loop(planner: RiskMapsPlanner, seconds: float) -> tuple[list[Agent], float]:
    """The ego drives toward a crossing lane just behind which a car is parked; a car crosses.

    Returns the ego at every step and the smallest footprint gap to the crossing car.
    """
    ego = Agent("ego", EGO_ROAD, 0.0, 10.0)
    parked = Agent("parked", EGO_ROAD, 57.0, 0.0)  # its rear 3.85 m past the crossing lane
    acceleration, closest, egos = 0.0, math.inf, []
    for k in range(round(seconds / DT)):
        car = crossing_car(170.0 - 10.0 * k * DT)  # at the conflict point after 17 s
        plan = planner.plan(ego, [parked, car], acceleration=acceleration)
        acceleration = plan.acceleration
        gap = rectangle_gap(
            ego.position,
            ego.path.direction(ego.s),
            ego.length,
            ego.width,
            car.position,
            car.path.direction(car.s),
            car.length,
            car.width,
        )
        closest = min(closest, float(gap))
        egos.append(ego)
        speed = max(ego.speed + acceleration * DT, 0.0)
        ego = dataclasses.replace(ego, s=ego.s + 0.5 * (ego.speed + speed) * DT, speed=speed)
    return egos, closest


def test_the_ego_stops_before_the_conflict_area_not_inside_it() -> None:
    # The way ahead is blocked by a car parked just beyond a crossing lane, and the crossing
    # car is still beyond the horizon when the ego stops (it arrives after 17 s). Without the
    # terminal risk the ego creeps into the crossing lane and is hit there; with it the ego
    # stops before the lane (by 11 s), and the crossing car passes.
    lane_edge = 50.0 - 0.9  # the crossing car's near side [m]
    egos, closest = run_closed_loop(ON, 25.0)
    stopped = egos[round(12.0 / DT)]
    assert stopped.speed < 0.1 and stopped.s + 0.5 * stopped.length < lane_edge - 0.5
    assert max(e.s for e in egos) + 0.5 * stopped.length < lane_edge
    assert closest > 0.5
    paper, touched = run_closed_loop(OFF, 25.0)
    assert paper[round(12.0 / DT)].s + 0.5 * stopped.length > lane_edge
    assert touched < 0.1


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"terminal_horizon": -1.0}, "terminal_horizon"),
        ({"terminal_horizon": 2.5}, "terminal_horizon"),
        ({"terminal_dt": 0.0}, "terminal_dt"),
        ({"terminal_speed": math.nan}, "terminal_speed"),
    ],
)
def test_bad_terminal_settings_raise_naming_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        PlannerConfig(**kwargs)
