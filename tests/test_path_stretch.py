"""The speed-uncertainty stretch along the other agents' paths (``stretch_along_path``).

The planner lengthens every predicted footprint by ``2 * speed_uncertainty * speed * t``. One
straight rectangle along the heading sticks out of a curve; with ``stretch_along_path`` the
lengthened footprint is cut into pieces that follow the path. On a straight path both are the
same footprint.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from rs_gym.agent import Agent
from rs_gym.behaviour import BehaviourModel
from rs_gym.path import Path
from rs_gym.planner import PlannerConfig, RiskMapsPlanner

ROAD = Path([[0.0, 0.0], [500.0, 0.0]])
RADIUS = 12.0  # [m] the turn of TURN
_ANGLES = np.linspace(0.0, 0.5 * math.pi, 60)
# North along x = 0, a left turn of radius 12 m, then west along y = 12.
TURN = Path(
    np.vstack(
        [
            [[0.0, -80.0]],
            np.c_[RADIUS * np.cos(_ANGLES) - RADIUS, RADIUS * np.sin(_ANGLES)],
            [[-RADIUS - 80.0, RADIUS]],
        ]
    )
)
BESIDE = Path([[4.5, -40.0], [4.5, 200.0]])  # the lane right of TURN's start, northbound
HEADING = RiskMapsPlanner()
ALONG = RiskMapsPlanner(PlannerConfig(stretch_along_path=True))


def _footprint(path: Path, s: float, length: float, width: float) -> shapely.Polygon:
    x, y = path.position(s)
    ux, uy = path.direction(s)
    hl, hw = 0.5 * length, 0.5 * width
    corners = [(sl * hl, sw * hw) for sl, sw in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
    return shapely.Polygon([(x + a * ux - b * uy, y + a * uy + b * ux) for a, b in corners])


def _swept_gap(ego: Agent, car: Agent, times: np.ndarray, uncertainty: float) -> float:
    """Reference: the smallest distance from the standing ego to the car's footprint swept
    along its path over ``[l - u, l + u]`` (5 cm steps), over ``times``."""
    ego_box = _footprint(ego.path, ego.s, ego.length, ego.width)
    best = ego_box.distance(_footprint(car.path, car.s, car.length, car.width))  # t = 0
    for t in times:
        centre, half = car.s + car.speed * t, uncertainty * car.speed * t
        arcs = np.arange(centre - half, centre + half + 0.05, 0.05)
        swept = shapely.union_all(
            [_footprint(car.path, float(a), car.length, car.width) for a in arcs]
        )
        best = min(best, ego_box.distance(swept))
    return float(best)


def test_on_a_straight_path_it_is_the_same_plan() -> None:
    ego = Agent("ego", ROAD, 0.0, 10.0)
    cars = [Agent("car", ROAD, 40.0, 5.0), Agent("truck", ROAD, 90.0, 0.0, length=12.0)]
    heading, along = HEADING.plan(ego, cars), ALONG.plan(ego, cars)
    assert along.index == heading.index
    np.testing.assert_allclose(along.cost, heading.cost, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(along.min_gap, heading.min_gap, rtol=0.0, atol=1e-9)


def test_with_behaviour_hypotheses_on_a_straight_path_it_is_the_same_plan() -> None:
    ego = Agent("ego", ROAD, 0.0, 10.0)
    cars = [Agent("car", ROAD, 40.0, 5.0, acceleration=-1.0), Agent("stop", ROAD, 90.0, 0.0)]
    model = BehaviourModel(keep_acceleration=True, pull_away=2.0, pull_away_speed=3.0)
    heading = HEADING.plan(ego, cars, behaviour=model)
    along = ALONG.plan(ego, cars, behaviour=model)
    np.testing.assert_allclose(along.cost, heading.cost, rtol=1e-12, atol=1e-9)


def test_a_turning_car_is_stretched_along_its_turn() -> None:
    """A car turning left past an ego that waits beside the turn: the heading rectangle of the
    car, 8 s ahead at 8 m/s (25.6 m of stretch), reaches across the ego's lane; the pieces
    follow the turn, within ``p (2 L + p) / (8 R)`` of the footprint swept along it (a piece
    of length ``L + p`` is straight: near the start of the turn its rear swings out of the
    curve, by that much more than a bare car's)."""
    ego = Agent("ego", BESIDE, 35.0, 0.0)  # centre at y = -5, beside the turn's start
    car = Agent("car", TURN, 40.0, 8.0)  # 40 m before the turn starts
    along, heading = ALONG.plan(ego, [car]), HEADING.plan(ego, [car])
    reference = _swept_gap(ego, car, ALONG.times[1:], ALONG.config.speed_uncertainty)
    piece = ALONG.config.stretch_piece
    tolerance = piece * (2.0 * car.length + piece) / (8.0 * RADIUS) + 0.02
    assert along.min_gap[0, 0] == pytest.approx(reference, abs=tolerance)
    assert heading.min_gap[0, 0] < reference - 1.0  # the straight rectangle sticks out
    assert along.risk[0] < 0.1 * heading.risk[0]  # so standing beside the turn is not risky


def test_the_pieces_do_not_hide_a_car_that_comes_through_the_ego() -> None:
    """A car on a straight path across the ego's: the same footprints, the same plan."""
    crossing = Path([[20.0, -100.0], [20.0, 100.0]])
    ego = Agent("ego", ROAD, 10.0, 0.0)  # 7.75 m before the crossing at x = 20
    car = Agent("car", crossing, 60.0, 8.0)  # 40 m before the crossing
    along, heading = ALONG.plan(ego, [car]), HEADING.plan(ego, [car])
    assert along.min_gap[0, 0] == pytest.approx(heading.min_gap[0, 0], abs=1e-9)
    assert along.index == heading.index
    np.testing.assert_allclose(along.cost, heading.cost, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"stretch_along_path": 1}, "stretch_along_path"),
        ({"stretch_along_path": "yes"}, "stretch_along_path"),
        ({"stretch_piece": 0.0}, "stretch_piece"),
        ({"stretch_piece": -1.0}, "stretch_piece"),
        ({"stretch_piece": math.nan}, "stretch_piece"),
    ],
)
def test_bad_settings_raise_naming_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=f"PlannerConfig.{field}"):
        PlannerConfig(**kwargs)
