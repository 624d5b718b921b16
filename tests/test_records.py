"""Episode records, their metrics and the comparison figure."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path as FilePath

import numpy as np
import pytest

from policies.evaluation.plotting import comparison_figure
from policies.evaluation.records import EpisodeRecord, footprint_gap
from rs_gym import Agent, risk_shadowing
from rs_gym.examples import straight_path, truck_example


def _advance(agent: Agent, dt: float) -> Agent:
    return dataclasses.replace(agent, s=agent.s + agent.speed * dt)


def _record(shadowing: bool, steps: int = 30) -> EpisodeRecord:
    ego, others = truck_example()
    record = EpisodeRecord("rs" if shadowing else "baseline", "truck_example", 0)
    for k in range(steps):
        result = risk_shadowing(ego, others) if shadowing else None
        record.add(
            time=0.1 * k,
            speed=ego.speed,
            acceleration=0.0,
            jerk=0.0,
            ego=ego,
            others=others,
            result=result,
        )
        ego, others = _advance(ego, 0.1), [_advance(o, 0.1) for o in others]
    return record


def test_footprint_gap() -> None:
    road = straight_path((0.0, 0.0), (100.0, 0.0))
    ego = Agent("ego", road, s=10.0, speed=0.0)
    ahead = Agent("ahead", road, s=20.0, speed=0.0)
    side = Agent("side", straight_path((0.0, 5.0), (100.0, 5.0)), s=10.0, speed=0.0)
    assert footprint_gap(ego, [ahead, side]) == pytest.approx(min(10.0 - 4.5, 5.0 - 1.8))
    assert footprint_gap(ego, []) == math.inf


def test_record_metrics_and_filtering_matrix() -> None:
    record = _record(shadowing=True)
    assert record.other_ids == ["car", "truck"]
    flags = record.filtered_matrix()
    assert flags.shape == (30, 2)
    assert flags[0].tolist() == [True, False]  # the car is filtered at the start
    metrics = record.metrics()
    assert metrics.shadowed_fraction + metrics.out_of_reach_fraction == pytest.approx(flags.mean())
    assert metrics.mean_speed == pytest.approx(8.0)
    assert metrics.min_gap == pytest.approx(record.series("gap").min())
    baseline = _record(shadowing=False).metrics()
    assert baseline.shadowed_fraction == 0.0 and baseline.out_of_reach_fraction == 0.0
    # Per decision the baseline sees both others: present = relevant = 2, nothing filtered.
    assert baseline.present_per_decision == 2.0 and baseline.relevant_per_decision == 2.0
    assert baseline.shadowed_per_decision == 0.0 and baseline.out_of_reach_per_decision == 0.0
    assert metrics.present_per_decision == 2.0
    assert metrics.shadowed_per_decision + metrics.out_of_reach_per_decision == pytest.approx(
        flags.sum(axis=1).mean()
    )
    assert metrics.relevant_per_decision == pytest.approx(2.0 - flags.sum(axis=1).mean())


def _far_car() -> Agent:
    # Far north-east of the ego and driving away from it: out of reach even alone with it.
    return Agent("far", straight_path((60.0, 60.0), (200.0, 60.0)), s=10.0, speed=5.0)


def test_filtering_is_split_by_reason() -> None:
    ego, others = truck_example()
    others = [*others, _far_car()]
    result = risk_shadowing(ego, others)
    assert result.reason == {"car": "shadowed", "truck": "relevant", "far": "out_of_reach"}
    record = EpisodeRecord("rs", "truck_example", 0)
    for k in range(4):
        record.add(
            time=0.1 * k,
            speed=8.0,
            acceleration=0.0,
            jerk=0.0,
            ego=ego,
            others=others,
            result=result,
        )
    assert record.steps[0].reasons == {"car": "shadowed", "far": "out_of_reach"}
    shadowed = record.filtered_matrix("shadowed")
    out_of_reach = record.filtered_matrix("out_of_reach")
    assert shadowed[0].tolist() == [True, False, False]
    assert out_of_reach[0].tolist() == [False, False, True]
    np.testing.assert_array_equal(shadowed | out_of_reach, record.filtered_matrix())
    metrics = record.metrics()
    # Normalised over every (step, other agent) entry: 4 steps x 3 others.
    assert metrics.shadowed_fraction == pytest.approx(4 / 12)
    assert metrics.out_of_reach_fraction == pytest.approx(4 / 12)
    # Per decision: 3 present, 1 shadowed (the car), 1 out of reach (far), 1 relevant (truck).
    assert metrics.present_per_decision == 3.0
    assert metrics.shadowed_per_decision == 1.0 and metrics.out_of_reach_per_decision == 1.0
    assert metrics.relevant_per_decision == 1.0
    with pytest.raises(ValueError, match="reason must be one of"):
        record.filtered_matrix("relevant")


def test_an_agent_the_planner_saw_counts_in_no_reason() -> None:
    ego, others = truck_example()
    others = [*others, _far_car()]
    result = risk_shadowing(ego, others)
    record = EpisodeRecord("rs", "truck_example", 0)
    # A plan check kept the shadowed car: the planner did not see only the far car.
    record.add(
        time=0.0,
        speed=8.0,
        acceleration=0.0,
        jerk=0.0,
        ego=ego,
        others=others,
        result=result,
        filtered=("far",),
    )
    metrics = record.metrics()
    assert metrics.shadowed_fraction == 0.0 and metrics.out_of_reach_fraction == pytest.approx(
        1 / 3
    )
    # The kept car counts as relevant: 3 present, 0 shadowed, 1 out of reach, 2 relevant.
    assert (metrics.present_per_decision, metrics.relevant_per_decision) == (3.0, 2.0)
    assert (metrics.shadowed_per_decision, metrics.out_of_reach_per_decision) == (0.0, 1.0)


def test_per_decision_counts_are_not_diluted_by_agents_that_come_and_go() -> None:
    # Four decisions; the far car is on the map at the first two only, and out of reach there.
    ego, others = truck_example()
    far = _far_car()
    record = EpisodeRecord("rs", "truck_example", 0)
    for k in range(4):
        scene = [*others, far] if k < 2 else list(others)
        result = risk_shadowing(ego, scene)
        record.add(
            time=0.1 * k,
            speed=8.0,
            acceleration=0.0,
            jerk=0.0,
            ego=ego,
            others=scene,
            result=result,
        )
    assert record.present_matrix().tolist() == [[True, True, True]] * 2 + [[True, True, False]] * 2
    metrics = record.metrics()
    # The fraction's entries are 4 decisions x 3 agents seen in the episode: 2 / 12 ...
    assert metrics.out_of_reach_fraction == pytest.approx(2 / 12)
    # ... per decision: present 3, 3, 2, 2; out of reach 1, 1, 0, 0; the car shadowed at each.
    assert metrics.present_per_decision == pytest.approx(2.5)
    assert metrics.out_of_reach_per_decision == pytest.approx(0.5)
    assert metrics.shadowed_per_decision == 1.0
    assert metrics.relevant_per_decision == 1.0  # the truck


def test_an_episode_without_others_has_zero_counts() -> None:
    ego, _ = truck_example()
    record = EpisodeRecord("rs", "alone", 0)
    for k in range(2):
        record.add(time=0.1 * k, speed=8.0, acceleration=0.0, jerk=0.0, ego=ego, others=[])
    metrics = record.metrics()
    assert math.isnan(metrics.shadowed_fraction) and math.isnan(metrics.out_of_reach_fraction)
    assert metrics.present_per_decision == 0.0 and metrics.relevant_per_decision == 0.0


def test_filtered_ids_need_the_filters_reason() -> None:
    ego, others = truck_example()
    result = risk_shadowing(ego, others)
    record = EpisodeRecord("rs", "truck_example", 0)
    step = {"time": 0.0, "speed": 8.0, "acceleration": 0.0, "jerk": 0.0, "ego": ego}
    with pytest.raises(ValueError, match="filtered names \\['truck'\\], but result gives"):
        record.add(**step, others=others, result=result, filtered=("truck",))
    with pytest.raises(ValueError, match="filtered names \\['car'\\], but no result"):
        record.add(**step, others=others, filtered=("car",))
    assert not record.steps


def test_empty_record_has_no_metrics() -> None:
    with pytest.raises(ValueError, match="no recorded steps"):
        EpisodeRecord("p", "s", None).metrics()


def test_comparison_figure(tmp_path: FilePath) -> None:
    fig = comparison_figure(
        {"baseline": _record(False), "risk shadowing": _record(True)}, title="truck"
    )
    # Two rows of three snapshots and a filtering graph, then speed and acceleration.
    assert len(fig.axes) == 2 * 4 + 2
    out = tmp_path / "fig.png"
    fig.savefig(out, dpi=40)
    assert out.stat().st_size > 1000
    snapshot = fig.axes[4]  # first snapshot of the shadowing row: areas drawn as patches
    assert len(snapshot.patches) > len(fig.axes[0].patches)
    np.testing.assert_allclose(fig.axes[0].get_xlim()[1] - fig.axes[0].get_xlim()[0], 90.0)
    assert fig.get_suptitle() == "truck"
    # The filtering graph names the reason that occurs (the car is shadowed).
    legend = fig.axes[7].get_legend()
    assert [text.get_text() for text in legend.get_texts()] == ["shadowed"]
    assert fig.axes[3].get_legend() is None  # the baseline filters nothing
    flipped = comparison_figure({"rs": _record(True)}, y_down=True)
    low, high = flipped.axes[0].get_ylim()
    assert low > high
