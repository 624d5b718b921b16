from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from policies.evaluation.audit import count_by_reason, false_filters
from policies.evaluation.records import EpisodeRecord
from rs_gym import Agent, ShadowingConfig, risk_shadowing
from rs_gym.examples import straight_path
from rs_gym.footprint import footprint_corners


def _record(other_speed_later: float) -> EpisodeRecord:
    """The ego stands; a car 40 m behind it on its lane stands too (out of reach), then drives.

    With ``other_speed_later`` > 0 the car drives up to the ego within the horizon: the filter
    said "out of reach" at t = 0 under constant speed, and it was wrong.
    """
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=100.0, speed=0.0)
    car = Agent("car", road, s=60.0, speed=0.0)
    config = ShadowingConfig()
    record = EpisodeRecord("test", "hand-built", 0)
    for k in range(60):
        t = 0.1 * k
        moved = dataclasses.replace(car, s=min(95.0, 60.0 + other_speed_later * t))
        result = risk_shadowing(ego, [moved], config)
        record.add(
            time=t, speed=0.0, acceleration=0.0, jerk=0.0, ego=ego, others=[moved], result=result
        )
    return record


def test_an_out_of_reach_agent_that_drives_up_is_a_false_filter() -> None:
    record = _record(other_speed_later=10.0)
    assert record.steps[0].filtered == ("car",)
    found = false_filters(record)
    assert found
    first = found[0]
    assert first.time == 0.0 and first.agent == "car" and first.reason == "out_of_reach"
    assert first.blocker is None
    assert first.gap < 1.0 and 0.0 < first.when <= 8.0
    assert count_by_reason(found) == {"shadowed": 0, "out_of_reach": len(found)}


def test_an_agent_that_stays_away_is_no_false_filter() -> None:
    record = _record(other_speed_later=0.0)
    assert all(step.filtered == ("car",) for step in record.steps)
    assert false_filters(record) == []


def test_steps_without_a_filter_are_skipped() -> None:
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego, car = Agent("ego", road, s=100.0, speed=0.0), Agent("car", road, s=96.0, speed=0.0)
    record = EpisodeRecord("baseline", "hand-built", 0)
    record.add(time=0.0, speed=0.0, acceleration=0.0, jerk=0.0, ego=ego, others=[car])
    assert false_filters(record) == []


def _bodies(agents: list[Agent], turn: float = 0.0) -> dict[str, np.ndarray]:
    """Each agent's rectangle as a simulator body, the ego's turned by ``turn`` [rad]."""
    bodies = {}
    for agent in agents:
        heading = agent.heading + (turn if agent.id == "ego" else 0.0)
        u = np.array([np.cos(heading), np.sin(heading)])
        corners = footprint_corners(agent.position, u, agent.length, agent.width)
        bodies[agent.id] = corners
    return bodies


def _side_by_side(turn: float) -> EpisodeRecord:
    """A car stands 1.2 m beside the ego's rectangle, filtered; the ego's body is turned."""
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    lane = straight_path((0.0, 3.0), (300.0, 3.0))
    ego = Agent("ego", road, s=100.0, speed=0.0)
    car = Agent("car", lane, s=100.0, speed=0.0)  # rectangles 3.0 - 1.8 = 1.2 m apart
    result = risk_shadowing(ego, [car], ShadowingConfig())
    assert result.filtered == ("car",)
    record = EpisodeRecord("test", "hand-built", 0)
    for k in range(3):
        record.add(
            time=0.1 * k,
            speed=0.0,
            acceleration=0.0,
            jerk=0.0,
            ego=ego,
            others=[car],
            result=result,
            bodies=_bodies([ego, car], turn),
        )
    return record


def test_the_audit_judges_on_the_simulators_bodies() -> None:
    # Turned by 15 degrees (the ego's slip angle in a right turn), the ego's body reaches
    # 4.5 / 2 * sin(15 deg) + 0.9 * cos(15 deg) - 0.9 = 0.55 m further out: 0.65 m from the car.
    turned = _side_by_side(np.radians(15.0))
    assert turned.steps[0].gap == pytest.approx(0.65, abs=0.01)
    found = false_filters(turned)
    assert len(found) == 3 and all(f.gap == pytest.approx(0.65, abs=0.01) for f in found)
    assert false_filters(turned, on="rectangles") == []  # the rectangles stay 1.2 m apart
    # Bodies that are the rectangles: both audits agree.
    straight = _side_by_side(0.0)
    assert straight.steps[0].gap == pytest.approx(1.2)
    assert false_filters(straight) == false_filters(straight, on="rectangles") == []
    with pytest.raises(ValueError, match="on must be one of"):
        false_filters(straight, on="polygons")


@pytest.mark.slow
def test_recorded_bodies_are_the_simulators_polygons_and_rails_match_rectangles() -> None:
    # The scripted agents move on rails: their bodies are their rectangles. The ego's
    # kinematic bicycle turns off its route in the turn (its slip angle).
    from policies.evaluation.rollout import EpisodeSpec, run_episode

    record = run_episode(EpisodeSpec("dense", "right", "risk-maps-shadowing", 3, randomize=True))
    slip = 0.0
    for step in record.steps:
        assert step.bodies is not None
        for agent in (step.ego, *step.others):
            rectangle = footprint_corners(
                agent.position, agent.path.direction(agent.s), agent.length, agent.width
            )
            body = step.bodies[agent.id]
            moved = np.max(np.min(np.linalg.norm(body[:, None] - rectangle[None], axis=2), 1))
            if agent.id == step.ego.id:
                slip = max(slip, float(moved))
            else:
                assert moved < 1e-6
    assert 0.3 < slip < 1.0  # the ego's corners move by up to about 0.7 m in the right turn
