from __future__ import annotations

import dataclasses

from policies.evaluation.audit import count_by_reason, false_filters
from policies.evaluation.records import EpisodeRecord
from rs_gym import Agent, ShadowingConfig, risk_shadowing
from rs_gym.examples import straight_path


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
