"""Episode records, their metrics and the comparison figure."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path as FilePath

import numpy as np
import pytest

from rs_gym import Agent, risk_shadowing
from rs_gym.examples import straight_path, truck_example
from rs_gym.plotting import comparison_figure
from rs_gym.records import EpisodeRecord, footprint_gap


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
    assert metrics.filtered_fraction == pytest.approx(flags.mean())
    assert metrics.mean_speed == pytest.approx(8.0)
    assert metrics.min_gap == pytest.approx(record.series("gap").min())
    assert _record(shadowing=False).metrics().filtered_fraction == 0.0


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
    flipped = comparison_figure({"rs": _record(True)}, y_down=True)
    low, high = flipped.axes[0].get_ylim()
    assert low > high
