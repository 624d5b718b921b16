"""Stock-env episodes with false filters of the default stock filter, kept as tests.

Each case is one episode of the false-filter audit (``scripts/audit_stock.py``,
``docs/audit/stock_results.md``) with the filter ``envs.stock.wrap(env)`` uses by default
(variant ``default``). The strict xfails are the cases the method still fails (their notes
say why); if a change makes one pass, the xfail turns into a failure and the audit's tables
need re-measuring. The passing cases were false filters before the ego's own hypotheses
(speed, lane changes, steering), the footprint margin, the lane changes from later lanes of a
path or expiring shadows, and must stay clean.
"""

from __future__ import annotations

import pytest
from stock_audit_script import load


def _false_filters(env_id: str, ego: str, seed: int, variant: str = "default") -> int:
    row = load().run(env_id, ego, 1, seed, [variant])["rows"][0]
    return int(row["false_entries"])


@pytest.mark.parametrize(
    ("env_id", "ego", "seed", "before"),
    [
        # the random ego changed lanes into v1, which the filter had kept out of its lane
        ("highway-v0", "random", 5, "both"),
        # filtered at the frame the real cars were 0.93 m apart: the adapter's rectangles
        # are off highway-env's by a few decimetres in the turn (the footprint margin)
        ("intersection-v0", "idm", 7, "both"),
    ],
)
def test_fixed_by_the_egos_hypotheses_and_the_margin(
    env_id: str, ego: str, seed: int, before: str
) -> None:
    assert _false_filters(env_id, ego, seed, before) > 0  # the case is still a case
    assert _false_filters(env_id, ego, seed) == 0


def test_intersection_v0_idm_71_the_ego_drives_on_past_its_conflict() -> None:
    # A false filter while sure stops lasted (variant "margin"): v1 was shadowed, as the
    # ego's area ended at its sure collision point with another car, yet that car crossed and
    # the ego drove on past the point and came within 0.37 m of v1. With expiring shadows the
    # stop is lifted (the car leaves the ego's way within the horizon) and v1 is kept.
    assert _false_filters("intersection-v0", "idm", 71, "margin") > 0
    assert _false_filters("intersection-v0", "idm", 71) == 0


def test_merge_v0_random_81_the_merging_car_may_change_lanes_before_the_obstacle() -> None:
    # A false filter until lane changes were hypothesised from later lanes of a path: at 4 s
    # v4 is on the merge's sine lane ('k', 'b', 0), which has no neighbour lane, so its one
    # path ran on into ('b', 'c', 2) and ended at the obstacle o1 (shadowed by it); at 6-7 s
    # it changed into ('b', 'c', 1), as the random ego did, and came within 0.99 m. Now it
    # also has a path changing from ('b', 'c', 2) into ('b', 'c', 1) and is kept.
    assert _false_filters("merge-v0", "random", 81) == 0


def test_intersection_v1_random_24_the_ego_steers_off_its_lane() -> None:
    # intersection-v1's random ego sets its steering angle itself (held for 1 s): with its
    # lane path only (variant "expiring") 4 vehicles filtered at some decision come within
    # d_thr of it; with the steering arcs of the default none do.
    assert _false_filters("intersection-v1", "random", 24, "expiring") > 0
    assert _false_filters("intersection-v1", "random", 24) == 0


def test_intersection_v0_random_1003_the_ego_pulls_away_in_two_faster_steps() -> None:
    # At 3-6 s the ego stands 40 m before the junction while v1 and v3 approach; then the
    # random policy pulls away to 9 m/s in two FASTER steps (7.5 m/s^2 at first). With
    # STOCK_BEHAVIOUR's ego speed hypotheses (variant "arcs": 3 m/s^2 up to 5 m/s) both were
    # out of reach and came within 0.87 / 0.68 m; the bounds of the action type
    # (envs.stock.ego_speed_model: 11.25 m/s^2 up to 9 m/s) keep them.
    assert _false_filters("intersection-v0", "random", 1003, "arcs") > 0
    assert _false_filters("intersection-v0", "random", 1003) == 0


@pytest.mark.xfail(
    strict=True,
    reason="v3, turning left from the opposite approach on a path that passes the ego's, is"
    " rammed by v6 at 5.5-6 s (intersection-v0's IDM traffic fails to see each other) and stands"
    " crashed 5 m from the ego, which has stopped in the junction; at 11.3 s v7 runs into the"
    " wreck at 7 m/s and highway-env's collision response (each vehicle moved by half the"
    " overlap, every frame) shoves v3 1.75 m sideways, towards the ego: 0.95 m apart at 12.7 s."
    " No motion along a path predicts a standing wreck being pushed (v3: out_of_reach)",
)
def test_intersection_v0_idm_1080_a_wreck_shoved_by_another_crash() -> None:
    assert _false_filters("intersection-v0", "idm", 1080) == 0


@pytest.mark.xfail(
    strict=True,
    reason="intersection-v1's random ego draws a new steering angle every second: v5, out of"
    " reach of every arc of constant steering (and of the ego's lane) at 9-10 s, comes within"
    " 0.82 m of it at 12.9 s, after a sequence of angles that no single arc follows",
)
def test_intersection_v1_random_5_a_steering_sequence_no_arc_follows() -> None:
    assert _false_filters("intersection-v1", "random", 5) == 0
