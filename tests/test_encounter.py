"""The closest encounter model on hand-computable geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rs_gym import Agent, ShadowingConfig, closest_encounter
from rs_gym.examples import straight_path

EAST = straight_path((-50.0, 0.0), (50.0, 0.0))
NORTH = straight_path((0.0, -50.0), (0.0, 50.0))


def test_crossing_without_collision_matches_hand_computation() -> None:
    # x_ew(t) = -20 + 10 t on y = 0, y_ns(t) = -40 + 10 t on x = 0, both 4.5 x 1.8 m.
    # Footprint gap: dx = |x| - (2.25 + 0.9), dy = |y| - 3.15, and y = x - 20, so for
    # x in [3.15, 16.85] d = hypot(x - 3.15, 16.85 - x), minimal at x = 10 (t = 3 s):
    # DCE = 6.85 * sqrt(2).
    ew = Agent("ew", EAST, s=30.0, speed=10.0)
    ns = Agent("ns", NORTH, s=10.0, speed=10.0)
    enc = closest_encounter(ew, ns)
    assert enc.dce == pytest.approx(6.85 * math.sqrt(2.0))
    assert enc.tce == pytest.approx(3.0)
    assert enc.l_a == pytest.approx(60.0)  # PCE_ew = 30 + 10 * 3
    assert enc.l_b == pytest.approx(40.0)  # PCE_ns = 10 + 10 * 3
    assert enc.xy_a == pytest.approx((10.0, 0.0))
    assert enc.xy_b == pytest.approx((0.0, -10.0))
    assert not enc.collision
    with pytest.raises(ValueError, match="no collision point"):
        enc.points()


def test_crossing_with_collision_first_contact_time() -> None:
    # Both at -20 m from the crossing at 10 m/s: the footprints first touch when
    # |x| = 3.15, i.e. t = 1.685 s; the first grid time with d = 0 is t = 1.7 s.
    ew = Agent("ew", EAST, s=30.0, speed=10.0)
    ns = Agent("ns", NORTH, s=30.0, speed=10.0)
    enc = closest_encounter(ew, ns)
    assert enc.collision
    assert enc.dce == 0.0
    assert enc.tce == pytest.approx(1.7)
    point_ew, point_ns = enc.points()
    assert point_ew.other == "ns" and point_ns.other == "ew"
    assert point_ew.l == pytest.approx(47.0)
    assert point_ew.xy == pytest.approx((-3.0, 0.0))
    assert point_ns.xy == pytest.approx((0.0, -3.0))


def test_tce_is_the_first_time_attaining_the_minimum() -> None:
    # Parallel lanes 4 m apart, same speed: d(t) = 4 - 1.8 = 2.2 m for every t.
    a = Agent("a", EAST, s=10.0, speed=5.0)
    b = Agent("b", straight_path((-50.0, 4.0), (50.0, 4.0)), s=10.0, speed=5.0)
    enc = closest_encounter(a, b)
    assert enc.dce == pytest.approx(2.2)
    assert enc.tce == 0.0


def test_vehicle_shapes_change_the_result() -> None:
    # A truck passing 4 m behind a crossing car: the centres never come closer than 4 m,
    # so a centre distance would see no collision, but the 12 m truck's body hits the car.
    car = Agent("car", NORTH, s=50.0, speed=0.0)  # stands at the crossing point
    truck = Agent(
        "truck",
        straight_path((-50.0, -4.0), (50.0, -4.0)),
        s=40.0,
        speed=5.0,
        length=12.0,
        width=2.5,
        kind="truck",
    )
    config = ShadowingConfig()
    t = config.times
    centre_gap = np.hypot(-10.0 + 5.0 * t, -4.0)
    assert centre_gap.min() >= 4.0 > config.d_thr
    enc = closest_encounter(car, truck, config)
    assert enc.collision
    # The truck's left side (y = -2.75) is 0.5 m from the car's rear (y = -2.25) when its
    # front reaches the car: DCE = 0.5 m, first at x_front = -0.9, t = (10 - 6 - 0.9) / 5.
    assert enc.dce == pytest.approx(0.5)
    assert enc.tce == pytest.approx(0.7)


def test_encounter_is_symmetric() -> None:
    ew = Agent("ew", EAST, s=30.0, speed=10.0)
    ns = Agent("ns", NORTH, s=25.0, speed=7.0)
    ab, ba = closest_encounter(ew, ns), closest_encounter(ns, ew)
    assert (ab.dce, ab.tce) == (ba.dce, ba.tce)
    assert (ab.l_a, ab.l_b) == (ba.l_b, ba.l_a)


def test_horizon_limits_the_prediction() -> None:
    ew = Agent("ew", EAST, s=0.0, speed=5.0)  # reaches the crossing after ~9.4 s
    ns = Agent("ns", NORTH, s=0.0, speed=5.0)
    assert not closest_encounter(ew, ns, ShadowingConfig(horizon=8.0)).collision
    assert closest_encounter(ew, ns, ShadowingConfig(horizon=12.0)).collision


def test_separation_bound_never_exceeds_the_footprint_distance() -> None:
    import shapely

    from rs_gym.footprint import footprint_polygons, separation_lower_bound

    rng = np.random.default_rng(0)
    m = 5000
    xy_a, xy_b = rng.uniform(-10, 10, (m, 2)), rng.uniform(-10, 10, (m, 2))
    ang_a, ang_b = rng.uniform(-np.pi, np.pi, m), rng.uniform(-np.pi, np.pi, m)
    dir_a, dir_b = np.c_[np.cos(ang_a), np.sin(ang_a)], np.c_[np.cos(ang_b), np.sin(ang_b)]
    size_a = np.c_[rng.uniform(3, 12, m), rng.uniform(1.5, 2.5, m)]
    size_b = np.c_[rng.uniform(3, 12, m), rng.uniform(1.5, 2.5, m)]
    bound = separation_lower_bound(xy_a, dir_a, size_a, xy_b, dir_b, size_b)
    true = shapely.distance(
        footprint_polygons(xy_a, dir_a, size_a[:, 0], size_a[:, 1]),
        footprint_polygons(xy_b, dir_b, size_b[:, 0], size_b[:, 1]),
    )
    assert np.all(bound <= true + 1e-9)
    np.testing.assert_array_equal(bound <= 0.0, true == 0.0)  # the separating axis theorem
    # Exact for parallel rectangles side by side.
    aligned = separation_lower_bound(
        np.array([[0.0, 0.0]]),
        np.array([[1.0, 0.0]]),
        np.array([[4.0, 2.0]]),
        np.array([[0.0, 5.0]]),
        np.array([[1.0, 0.0]]),
        np.array([[4.0, 2.0]]),
    )
    assert aligned[0] == pytest.approx(3.0)
