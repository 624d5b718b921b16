"""Episode metrics on hand-made series with known values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from policies.evaluation.metrics import (
    FREEZE_TIME,
    STANDING_SPEED,
    episode_metrics,
    longest_standing,
    sign_changes,
)


def test_constant_speed_episode() -> None:
    t = np.arange(0.0, 10.01, 0.1)
    m = episode_metrics(
        t, np.full_like(t, 10.0), np.zeros_like(t), collided=False, goal_reached=True
    )
    assert m.rms_jerk == 0.0 and m.max_abs_jerk == 0.0
    assert m.rms_accel == 0.0 and m.accel_sign_changes == 0
    assert m.mean_speed == pytest.approx(10.0)
    assert m.time_to_goal == pytest.approx(10.0)
    assert m.duration == pytest.approx(10.0)
    assert math.isnan(m.min_gap) and math.isnan(m.shadowed_fraction)
    assert math.isnan(m.out_of_reach_fraction)
    assert math.isnan(m.present_per_decision) and math.isnan(m.relevant_per_decision)
    assert math.isnan(m.shadowed_per_decision) and math.isnan(m.out_of_reach_per_decision)


def test_accelerate_then_brake() -> None:
    # 1 s at +2 m/s^2, 1 s at -2 m/s^2, sampled every 0.5 s.
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    a = np.array([2.0, 2.0, -2.0, -2.0, -2.0])
    v = np.array([10.0, 11.0, 12.0, 11.0, 10.0])
    m = episode_metrics(t, v, a, collided=True, goal_reached=False)
    # Jerk: one step of -4 m/s^2 over 0.5 s = -8 m/s^3 among four differences.
    assert m.max_abs_jerk == pytest.approx(8.0)
    assert m.rms_jerk == pytest.approx(math.sqrt(64.0 / 4.0))
    assert m.rms_accel == pytest.approx(2.0)
    assert m.max_abs_accel == pytest.approx(2.0)
    assert m.accel_sign_changes == 1
    assert m.mean_speed == pytest.approx(11.0)  # trapezoid: (10.5 + 11.5 + 11.5 + 10.5) / 4
    assert m.collided and not m.goal_reached and math.isnan(m.time_to_goal)


def test_given_jerk_gap_and_filtering() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    m = episode_metrics(
        t,
        [5.0, 5.0, 5.0, 5.0],
        [0.0, 0.0, 0.0, 0.0],
        jerk=[0.0, 3.0, -4.0, 0.0],
        gap=[8.0, 3.5, 2.25, 6.0],
        shadowed=[[True, False], [True, False], [False, False], [False, False]],
        out_of_reach=[[False, True], [False, False], [False, False], [False, False]],
        collided=False,
        goal_reached=False,
    )
    assert m.max_abs_jerk == 4.0
    assert m.rms_jerk == pytest.approx(math.sqrt(25.0 / 4.0))
    assert m.min_gap == 2.25
    assert m.shadowed_fraction == pytest.approx(2.0 / 8.0)
    assert m.out_of_reach_fraction == pytest.approx(1.0 / 8.0)
    # Without the presence only the filtered counts are defined: (1 + 1 + 0 + 0) / 4 decisions.
    assert m.shadowed_per_decision == pytest.approx(0.5)
    assert m.out_of_reach_per_decision == pytest.approx(0.25)
    assert math.isnan(m.present_per_decision) and math.isnan(m.relevant_per_decision)


def test_per_decision_counts() -> None:
    # Three other agents over four decisions; agent c arrives at the third, a leaves after it.
    present = [[True, True, False], [True, True, False], [True, True, True], [False, True, True]]
    shadowed = [[True, False, False], [False, False, False], [False, False, True], [False] * 3]
    far = [[False, True, False], [False, True, False], [False, False, False], [False] * 3]
    m = episode_metrics(
        [0.0, 1.0, 2.0, 3.0],
        [5.0] * 4,
        [0.0] * 4,
        shadowed=shadowed,
        out_of_reach=far,
        present=present,
        collided=False,
        goal_reached=False,
    )
    # Per decision: present 2, 2, 3, 2; shadowed 1, 0, 1, 0; out of reach 1, 1, 0, 0;
    # relevant 0, 1, 2, 2.
    assert m.present_per_decision == pytest.approx(9 / 4)
    assert m.shadowed_per_decision == pytest.approx(2 / 4)
    assert m.out_of_reach_per_decision == pytest.approx(2 / 4)
    assert m.relevant_per_decision == pytest.approx(5 / 4)
    # The fractions are unchanged: over every (decision, agent seen in the episode) entry.
    assert m.shadowed_fraction == pytest.approx(2 / 12)
    assert m.out_of_reach_fraction == pytest.approx(2 / 12)
    # A baseline: present only, relevant = present.
    base = episode_metrics(
        [0.0, 1.0], [5.0] * 2, [0.0] * 2, present=[True, False], collided=False, goal_reached=False
    )
    assert base.present_per_decision == 0.5 and base.relevant_per_decision == 0.5
    # No other agents at all: zero counts, NaN fractions.
    none = np.zeros((2, 0), dtype=bool)
    m = episode_metrics(
        [0.0, 1.0],
        [5.0] * 2,
        [0.0] * 2,
        shadowed=none,
        out_of_reach=none,
        present=none,
        collided=False,
        goal_reached=False,
    )
    assert m.present_per_decision == 0.0 and m.relevant_per_decision == 0.0
    assert m.shadowed_per_decision == 0.0 and math.isnan(m.shadowed_fraction)


def test_sign_changes_respect_the_deadband() -> None:
    assert sign_changes([0.09, -0.09, 0.09, -0.09]) == 0
    assert sign_changes([0.2, -0.2, 0.2, -0.2]) == 3
    assert sign_changes([0.5, 0.0, 0.0, 0.5, -0.5]) == 1
    assert sign_changes([0.5, -0.5], deadband=1.0) == 0
    assert sign_changes([]) == 0


def test_single_sample() -> None:
    m = episode_metrics([0.0], [3.0], [0.0], collided=False, goal_reached=False)
    assert m.mean_speed == 3.0 and m.duration == 0.0 and math.isnan(m.rms_jerk)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"time": [0.0, 0.0]}, "time must increase strictly"),
        ({"time": []}, "time must be a non-empty"),
        ({"speed": [1.0]}, "speed must have one entry per time sample"),
        ({"acceleration": [0.0, math.nan]}, "acceleration must be finite"),
        ({"gap": [1.0, 2.0, 3.0]}, "gap must have one entry per time sample"),
        ({"shadowed": [[True]]}, "shadowed must have one row per time sample"),
        ({"out_of_reach": [[True]]}, "out_of_reach must have one row per time sample"),
        ({"shadowed": [[1], [0]]}, "shadowed must hold booleans"),
        (
            {"shadowed": [[True], [False]], "out_of_reach": [[False, False], [False, False]]},
            "shadowed and out_of_reach must have the same shape",
        ),
        (
            {"shadowed": [[True], [False]], "out_of_reach": [[True], [False]]},
            "must not both be True",
        ),
        ({"present": [[True]]}, "present must have one row per time sample"),
        (
            {"present": [[True, True], [True, True]], "shadowed": [[True], [False]]},
            "present and shadowed must have the same shape",
        ),
        (
            {"present": [[False], [True]], "out_of_reach": [[True], [False]]},
            "out_of_reach must be True only where present is True",
        ),
        ({"deadband": -0.1}, "deadband must be >= 0"),
    ],
)
def test_bad_series(kwargs: dict, message: str) -> None:
    args = {"time": [0.0, 1.0], "speed": [1.0, 1.0], "acceleration": [0.0, 0.0]}
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        episode_metrics(**args, collided=False, goal_reached=False)


def _stands(seconds: list[float], *, step: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """A 30 s episode at 5 m/s with standing stretches of the given lengths, 2 s apart."""
    t = np.arange(0.0, 30.0 + 1e-9, step)
    v = np.full_like(t, 5.0)
    start = 2.0
    for length in seconds:
        v[(t >= start - 1e-9) & (t <= start + length + 1e-9)] = 0.0
        start += length + 2.0
    return t, v


@pytest.mark.parametrize(
    ("stands", "collided", "goal", "frozen"),
    [
        ([6.0], False, False, True),  # timed out after standing 6 s in a row: a freeze
        ([FREEZE_TIME], False, False, False),  # exactly 5 s is not more than 5 s
        ([3.0, 3.0], False, False, False),  # 6 s in total, but never 5 s at a stretch
        ([6.0], False, True, False),  # it waited, then reached the goal
        ([6.0], True, False, False),  # it ended in a collision, not a time-out
        ([], False, False, False),  # a slow time-out that never stood
    ],
)
def test_a_freeze_is_a_time_out_with_a_long_stand(
    stands: list[float], collided: bool, goal: bool, frozen: bool
) -> None:
    t, v = _stands(stands)
    m = episode_metrics(t, v, np.zeros_like(t), collided=collided, goal_reached=goal)
    assert m.frozen is frozen
    assert m.standing_time == pytest.approx(max(stands, default=0.0))
    assert m.as_dict()["frozen"] is frozen


def test_standing_is_below_the_speed_threshold() -> None:
    t = np.arange(0.0, 10.0 + 1e-9, 1.0)
    creeping = np.full_like(t, STANDING_SPEED)  # 0.1 m/s is creeping, not standing
    assert longest_standing(t, creeping) == 0.0
    m = episode_metrics(t, creeping, np.zeros_like(t), collided=False, goal_reached=False)
    assert not m.frozen
    still = np.full_like(t, 0.099)
    assert longest_standing(t, still) == 10.0
    m = episode_metrics(t, still, np.zeros_like(t), collided=False, goal_reached=False)
    assert m.frozen and m.standing_time == 10.0
