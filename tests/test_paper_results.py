"""What the evaluation must show (the paper's section IV), asserted from measured metrics.

Every scenario runs from its nominal start with the same planner settings for both systems:
"baseline" (Risk Maps fed every agent) and "risk shadowing" (fed the relevant agents). Where
our reproduction does not show what the paper shows, the case stays here as a strict xfail
with the reason, so that it turns red once it is fixed.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import shapely

from policies.evaluation.records import EpisodeRecord
from policies.evaluation.rollout import EpisodeSpec, run_episode

BASELINE, SHADOWING = "risk-maps", "risk-maps-shadowing"


@functools.cache
def episode(
    env: str,
    scenario: str,
    policy: str,
    seed: int = 0,
    randomize: bool = False,
    yields: bool = False,
) -> EpisodeRecord:
    return run_episode(EpisodeSpec(env, scenario, policy, seed, randomize, yields))


def _acceleration(record: EpisodeRecord) -> np.ndarray:
    return record.series("acceleration")


def _passage_times(record: EpisodeRecord, other: str) -> tuple[float, float]:
    """Times at which the ego has cleared, and the other agent has reached, their crossing."""
    first = record.steps[0]
    car = next(a for a in first.others if a.id == other)
    crossing = shapely.intersection(first.ego.path.line, car.path.line)
    point = np.array(shapely.get_coordinates(crossing)[0])
    ego_at = float(first.ego.path.project(point))
    car_at = float(car.path.project(point))
    times = record.series("time")
    ego_s = np.array([step.ego.s for step in record.steps])
    car_s = np.array([next(a for a in step.others if a.id == other).s for step in record.steps])
    ego_cleared = times[np.argmax(ego_s - first.ego.length / 2 > ego_at + 2.0)]
    car_reached = (
        times[np.argmax(car_s + car.length / 2 > car_at - 2.0)]
        if np.any(car_s + car.length / 2 > car_at - 2.0)
        else np.inf
    )
    return float(ego_cleared), float(car_reached)


# --- truck_obstruction: the introduction example ----------------------------------------------


def test_truck_obstruction_filters_the_car_while_the_truck_blocks_it() -> None:
    # Until the ego has crossed the car's road, the car is filtered at every step, and the
    # reason is always the truck: the car's reachability area ends at its collision point
    # with the truck.
    record = episode("intersection", "truck_obstruction", SHADOWING)
    ego_cleared, _ = _passage_times(record, "car")
    before = [step for step in record.steps if step.time < ego_cleared]
    assert len(before) >= 30  # at least 3 s of the crossing
    for step in before:
        assert "car" in step.filtered, step.time
        assert step.result is not None and step.result.blocked_by["car"] == "truck", step.time


def test_truck_obstruction_with_shadowing_keeps_its_speed_and_crosses_first() -> None:
    # The planner sees the truck (relevant: it merges into the ego's exit lane), but the truck
    # gets there only after the ego has passed: "keep speed" wins at every decision.
    record = episode("intersection", "truck_obstruction", SHADOWING)
    assert record.goal_reached and not record.collided
    assert np.max(np.abs(_acceleration(record))) <= 0.1
    ego_cleared, car_reached = _passage_times(record, "car")
    assert ego_cleared < car_reached


def test_truck_obstruction_baseline_changes_its_behavior_for_the_car() -> None:
    baseline = episode("intersection", "truck_obstruction", BASELINE)
    assert np.max(np.abs(_acceleration(baseline))) >= 1.0


@pytest.mark.xfail(
    strict=True,
    reason=(
        "issue 30/31: with PlannerConfig.braking_stops (6ac148e) the default baseline predicts"
        " the car braking behind the truck to stop: it accelerates at 2 m/s^2 for one step and"
        " then holds its speed, no braking back"
    ),
)
def test_truck_obstruction_baseline_accelerates_then_brakes_back_to_its_speed() -> None:
    record = episode("intersection", "truck_obstruction", BASELINE)
    a, speed = _acceleration(record), record.series("speed")
    peak = int(np.argmax(a))
    assert a[peak] >= 1.0
    assert np.min(a[peak:]) < 0.0
    assert record.goal_reached and speed[-1] == pytest.approx(speed[0], abs=0.5)
    ego_cleared, car_reached = _passage_times(record, "car")
    assert ego_cleared < car_reached  # it crossed ahead of the car


def test_truck_obstruction_baseline_accelerates_from_the_first_decision() -> None:
    # The paper's Fig. 5 baseline "accelerates from 0 to 3 seconds": ours accelerates at the
    # first decision (no initial brake), its speed peaks before 3.5 s, and it ends within
    # 0.5 m/s of its start speed.
    record = episode("intersection", "truck_obstruction", BASELINE)
    a, speed, times = _acceleration(record), record.series("speed"), record.series("time")
    top = int(np.argmax(speed))
    assert a[1] >= 1.0  # a[0] is the reset state, a[1] the first decision's acceleration
    assert np.all(a[: top + 1] >= 0.0)
    assert times[top] < 3.5
    assert record.goal_reached and speed[-1] == pytest.approx(speed[0], abs=0.5)


@pytest.mark.xfail(
    strict=True,
    reason="the baseline accelerates at +2 m/s^2 from the first decision but only for 0.4 s"
    " (8.0 -> 8.55 m/s, peak at 0.6 s): the car brakes behind the truck from the start, so its"
    " constant-speed prediction stops threatening the ego within a second; the baseline then"
    " decelerates for 0.4 s (-0.5 m/s^2) to 8.35 m/s and keeps that (0.35 m/s over v_max costs"
    " less than another step of the candidate grid). The paper decelerates from 3 to 8 s. In"
    " about 800 sampled truck_obstruction scenes (ego start 50-80 m, car start 5-70 m at"
    " 10-15 m/s, truck start 84-102 m at 0.5-3.5 m/s) the baseline decelerated for 2 s or"
    " more after accelerating first only where the truck itself threatened the ego (truck"
    " speed >= 2.5 m/s), and there the risk-shadowing ego, which sees the truck, reacted too",
)
def test_truck_obstruction_baseline_accelerates_then_brakes_back() -> None:
    record = episode("intersection", "truck_obstruction", BASELINE)
    a, speed, times = _acceleration(record), record.series("speed"), record.series("time")
    top = int(np.argmax(speed))
    assert a[1] > 0.0 and np.all(a[: top + 1] >= 0.0)  # accelerates first, no initial brake
    assert times[top] < 3.5
    assert np.sum(a[top:] < 0.0) * 0.1 >= 2.0  # then decelerates for at least 2 s
    assert speed[-1] == pytest.approx(speed[0], abs=0.5)


def _fig5_shape(record: EpisodeRecord) -> None:
    """Assert the paper's Fig. 5 baseline: accelerate from the start, then brake back.

    It accelerates at the first decision and never brakes before its speed peaks, the peak
    comes after at least 1 s, it decelerates for at least 2 s after it, and it ends within
    0.5 m/s of its start speed.
    """
    a, speed, times = _acceleration(record), record.series("speed"), record.series("time")
    top = int(np.argmax(speed))
    assert a[1] > 0.0 and np.all(a[: top + 1] >= 0.0)  # a[1]: the first decision's
    assert times[top] >= 1.0
    assert np.sum(a[top:] < 0.0) * 0.1 >= 2.0
    assert speed[-1] == pytest.approx(speed[0], abs=0.5)


@pytest.mark.xfail(
    strict=True,
    reason="issue 31: under PipelineConfig.paper() the baseline first brakes (-2 m/s^2, 8.0 ->"
    " 6.0 m/s) and then accelerates back: PlannerConfig() clips every candidate at v_max, the"
    " start speed (speed_margin=0), so it cannot speed up to pass first. Measured in-process on"
    " this scene, with settings shared by every scene and both systems: the default's speed"
    " target (speed_margin=3, return_deceleration=1) accelerates at +2 m/s^2 from the first"
    " decision but peaks at 0.6 s (8.55 m/s) and decelerates for 0.4 s; with a finer candidate"
    " grid as well (+-0.25 m/s^2 steps, 0.5 s holds) +1.75 m/s^2, peak 0.6 s, 1.4 s of"
    " deceleration. Only a car that brakes later behind the truck (the scripted car's IDM"
    " comfortable deceleration 3 -> 9 m/s^2, time gap 1.2 -> 0.3 s, every scene) gives the"
    " shape here (peak 1.3 s, 3.3 s of deceleration, 8.0 -> 8.2 m/s), and it stops the paper"
    " baseline in turning from arriving (5.0 -> 2.05 m/s, no goal in 20 s): no shared setting"
    " found (docs/paper.md)",
)
def test_truck_obstruction_paper_baseline_has_the_fig5_shape() -> None:
    _fig5_shape(episode("intersection", "truck_obstruction", "risk-maps-paper"))


def test_truck_obstruction_paper_baseline_brakes_first_under_its_speed_cap() -> None:
    # What the strict xfail above measures (issue 31): held to v_max = its start speed, the
    # paper preset's baseline can only brake for the car, and speeds back up afterwards.
    record = episode("intersection", "truck_obstruction", "risk-maps-paper")
    a, speed = _acceleration(record), record.series("speed")
    assert a[1] <= -1.0
    assert np.max(speed) <= speed[0] + 1e-9
    assert record.goal_reached and not record.collided


# --- crossing, following, turning: Fig. 6 -------------------------------------------------------


@pytest.mark.parametrize("scenario", ["crossing", "following", "turning"])
def test_shadowing_is_smoother_than_the_baseline(scenario: str) -> None:
    base = episode("intersection", scenario, BASELINE).metrics()
    shadow = episode("intersection", scenario, SHADOWING).metrics()
    assert not shadow.collided and shadow.goal_reached
    assert shadow.rms_jerk < base.rms_jerk
    assert shadow.max_abs_accel < base.max_abs_accel
    assert shadow.accel_sign_changes <= base.accel_sign_changes


# --- longitudinal following -------------------------------------------------------------------


def test_strong_brake_filters_the_front_car_while_the_middle_car_brakes() -> None:
    record = episode("following", "strong_brake", SHADOWING)
    times = record.series("time")
    middle = np.array([next(a for a in s.others if a.id == "middle").speed for s in record.steps])
    braking = np.gradient(middle, times) <= -3.0
    filtered = np.array(["front" in step.filtered for step in record.steps])
    assert np.any(braking & filtered)
    assert not np.any(filtered[times < 2.0])  # nothing before the scripted brake at 2 s


def test_similar_speeds_never_filters_the_front_car() -> None:
    record = episode("following", "similar_speeds", SHADOWING)
    assert not any("front" in step.filtered for step in record.steps)


# --- randomized safety --------------------------------------------------------------------------

INTERSECTION = ["truck_obstruction", "crossing", "following", "turning"]


@pytest.mark.slow
@pytest.mark.parametrize("scenario", INTERSECTION)
def test_shadowing_never_collides_in_traffic_that_reacts_to_the_ego(scenario: str) -> None:
    for seed in range(1000, 1010):
        record = episode("intersection", scenario, SHADOWING, seed, randomize=True, yields=True)
        assert not record.collided, f"seed {seed}"


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["truck_obstruction", "crossing", "following", "turning"])
def test_shadowing_never_collides_even_when_nobody_yields(scenario: str) -> None:
    for seed in range(1000, 1010):
        assert not episode("intersection", scenario, SHADOWING, seed, randomize=True).collided


def test_truck_obstruction_seed_1003_baseline_waits_for_the_queued_car() -> None:
    # Before the pull-away hypothesis the baseline crept into the way of the car queued behind
    # the truck (constant speed predicted it to stay) and was hit when it pulled away.
    assert not episode("intersection", "truck_obstruction", BASELINE, 1003, True).collided


# Strict truck_obstruction seeds on which the shadowing ego collided before the stop check looked
# two horizons ahead (README, Results): it stopped for the turning truck inside the way of the
# car queued behind it; the car was filtered (the truck stays in its way beyond the 8 s
# horizon) and pulled away into the waiting ego once the truck had gone.
REGRESSION_SEEDS = (1003, 1010, 1022, 1028, 1037, 1038, 1059, 1076, 1086, 1098)


@pytest.mark.parametrize("seed", REGRESSION_SEEDS)
def test_truck_obstruction_regression_when_nobody_yields(seed: int) -> None:
    assert not episode("intersection", "truck_obstruction", SHADOWING, seed, True).collided
