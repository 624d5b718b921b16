"""Summary statistics."""

from __future__ import annotations

import math

import pytest

from policies.evaluation.stats import summarize, wilson_interval


def test_wilson_known_values() -> None:
    # Reference values of the Wilson score interval (z = 1.96).
    low, high = wilson_interval(5, 10)
    assert (low, high) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    low, high = wilson_interval(0, 100)
    assert low == 0.0 and high == pytest.approx(0.0370, abs=1e-4)
    assert wilson_interval(10, 10)[1] == 1.0
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_wilson_rejects_bad_counts() -> None:
    with pytest.raises(ValueError, match="successes <= trials"):
        wilson_interval(3, 2)


def test_summarize_rates_and_values() -> None:
    rows = [
        {"collided": False, "rms_jerk": 1.0, "policy": "a", "time_to_goal": 10.0},
        {"collided": True, "rms_jerk": 3.0, "policy": "a", "time_to_goal": math.nan},
        {"collided": False, "rms_jerk": 2.0, "policy": "a", "time_to_goal": 12.0},
        {"collided": False, "rms_jerk": 2.0, "policy": "a", "time_to_goal": 11.0},
    ]
    summary = summarize(rows)
    assert "policy" not in summary
    rate = summary["collided"]
    assert rate.is_rate and rate.n == 4 and rate.mean == 0.25
    assert (rate.ci_low, rate.ci_high) == pytest.approx(wilson_interval(1, 4))
    jerk = summary["rms_jerk"]
    assert not jerk.is_rate and jerk.mean == 2.0 and jerk.median == 2.0
    assert jerk.std == pytest.approx(math.sqrt(2.0 / 3.0))
    half = 1.959963984540054 * jerk.std / 2.0
    assert (jerk.ci_low, jerk.ci_high) == pytest.approx((2.0 - half, 2.0 + half))
    goal = summary["time_to_goal"]
    assert goal.n == 3 and goal.mean == pytest.approx(11.0)


def test_summarize_empty() -> None:
    assert summarize([]) == {}
