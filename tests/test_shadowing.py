"""Risk shadowing on the paper's cases, and its properties on random scenes."""

from __future__ import annotations

import dataclasses
import math
import random

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from rs_gym import Agent, Path, ShadowingConfig, closest_encounter, risk_shadowing
from rs_gym.examples import following_example, grid_paths, straight_path, truck_example
from rs_gym.footprint import footprint_polygons, swept_areas, swept_footprints

PATHS = grid_paths(blocks=1, spacing=60.0)


# --- the paper's cases ------------------------------------------------------------------------


def test_truck_example_filters_the_car_and_keeps_the_truck() -> None:
    ego, others = truck_example()
    result = risk_shadowing(ego, others)
    assert result.filtered == ("car",)
    assert result.relevant == ("truck",)
    # Why: the car's reachability area ends at its collision point with the truck.
    assert result.blocked_by["car"] == "truck"
    car_lo, car_hi = result.reachability["car"]
    assert car_lo == others[0].s
    truck_point = next(p for p in result.collision_points["car"] if p.other == "truck")
    assert car_hi == truck_point.l
    # The car would meet the ego too, but only after the truck: that point is disregarded.
    ego_point = next(p for p in result.collision_points["car"] if p.other == "ego")
    assert ego_point.l > car_hi
    assert result.distances["car"] >= result.config.d_thr
    assert "filtered" in result.explain("car") and "'truck'" in result.explain("car")
    assert [a.id for a in result.select(others)] == ["truck"]


def test_truck_already_past_the_car_keeps_the_car() -> None:
    ego, others = truck_example(truck_passed=True)
    result = risk_shadowing(ego, others)
    assert result.filtered == ()
    assert result.blocked_by["car"] == "ego"
    assert result.distances["car"] < result.config.d_thr


def test_following_with_a_strongly_braking_middle_car_filters_the_front_car() -> None:
    ego, others = following_example(middle_speed=2.0)
    result = risk_shadowing(ego, others)
    assert result.filtered == ("front",)
    assert result.blocked_by["ego"] == "middle"


def test_following_at_similar_speeds_keeps_everyone() -> None:
    for speed in (11.0, 12.0, 13.0):
        ego, others = following_example(middle_speed=speed)
        assert risk_shadowing(ego, others).filtered == ()


def test_the_ego_is_never_filtered_and_has_an_area() -> None:
    ego, others = truck_example()
    result = risk_shadowing(ego, others)
    assert ego.id not in result.filtered + result.relevant
    assert set(result.reachability) == {"ego", "car", "truck"}
    assert result.areas["ego"].area > 0.0
    assert "never filtered" in result.explain("ego")
    with pytest.raises(ValueError, match="unknown agent id"):
        result.explain("bus")


def test_no_others() -> None:
    ego, _ = truck_example()
    result = risk_shadowing(ego, [])
    assert result.filtered == result.relevant == ()
    assert result.reachability["ego"] == (ego.s, ego.s + ego.speed * 8.0)
    assert result.blocked_by["ego"] is None


def test_reachability_without_collision_ends_at_the_horizon() -> None:
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=10.0, speed=10.0)
    far = Agent("far", straight_path((0.0, 50.0), (300.0, 50.0)), s=10.0, speed=5.0)
    result = risk_shadowing(ego, [far], ShadowingConfig(horizon=6.0))
    assert result.reachability == {"ego": (10.0, 70.0), "far": (10.0, 40.0)}
    assert result.filtered == ("far",)


def test_2d_area_is_the_swept_footprint() -> None:
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=10.0, speed=10.0, length=4.0, width=2.0)
    result = risk_shadowing(ego, [], ShadowingConfig(horizon=5.0, margin=0.5))
    expected = shapely.box(10.0 - 2.0 - 0.5, -1.5, 60.0 + 2.0 + 0.5, 1.5)
    assert result.areas["ego"].symmetric_difference(expected).area == pytest.approx(0.0, abs=1e-9)


def test_margin_keeps_an_agent_just_outside_the_threshold() -> None:
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=10.0, speed=0.0)
    # A parallel lane whose footprints pass 1.2 m away: beyond d_thr = 1, so filtered ...
    side = Agent("side", straight_path((0.0, 3.0), (300.0, 3.0)), s=10.0, speed=5.0)
    assert risk_shadowing(ego, [side]).filtered == ("side",)
    # ... but a 0.2 m margin brings the areas within d_thr.
    assert risk_shadowing(ego, [side], ShadowingConfig(margin=0.2)).filtered == ()


def _turning_truck_and_standing_ego(ego_radius: float) -> tuple[Agent, Agent]:
    # A 12 m truck turns on a 13 m radius arc around the origin; the ego stands still outside
    # the arc, tangential to it, at 45 degrees. The truck's corners stick out of the band along
    # its centre line by about 1.2 m.
    theta = np.linspace(-0.75 * math.pi, 0.25 * math.pi, 200)
    arc = Path(np.c_[13.0 * np.cos(theta), 13.0 * np.sin(theta)])
    truck = Agent("truck", arc, s=13.0 * 0.15 * math.pi, speed=3.0, length=12.0, width=2.5)
    at = np.array([math.cos(-0.25 * math.pi), math.sin(-0.25 * math.pi)]) * ego_radius
    tangent = np.array([math.cos(0.25 * math.pi), math.sin(0.25 * math.pi)])
    ego = Agent("ego", Path([at - 10.0 * tangent, at + 10.0 * tangent]), s=10.0, speed=0.0)
    return ego, truck


def test_a_turning_truck_whose_corner_sweeps_over_the_ego_is_kept() -> None:
    # The band along the truck's path stays 1.1 m (> d_thr) from the ego, but the truck's
    # body sweeps into it: the areas must be the swept footprints, not just the band.
    ego, truck = _turning_truck_and_standing_ego(ego_radius=13.0 + 1.25 + 1.1 + 0.9)
    enc = closest_encounter(ego, truck)
    assert enc.collision
    band_gap = shapely.distance(
        swept_areas([ego], [ego.s], [ego.s])[0],
        swept_areas([truck], [truck.s], [enc.l_b])[0],
    )
    assert band_gap > ShadowingConfig().d_thr
    result = risk_shadowing(ego, [truck])
    assert result.relevant == ("truck",)
    assert result.distances["truck"] < ShadowingConfig().d_thr
    assert result.areas["truck"].area > swept_areas([truck], [truck.s], [enc.l_b])[0].area


def test_a_turning_truck_that_passes_far_outside_is_filtered() -> None:
    ego, truck = _turning_truck_and_standing_ego(ego_radius=13.0 + 1.25 + 5.0)
    assert risk_shadowing(ego, [truck]).filtered == ("truck",)


def _crossing_scene(truck_speed: float) -> tuple[Agent, list[Agent]]:
    """A car heading east is blocked by a truck crossing its road; the ego waits beyond it."""
    car = Agent("car", straight_path((-60.0, 0.0), (120.0, 0.0)), s=30.0, speed=10.0)
    truck = Agent(
        "truck",
        straight_path((0.0, 20.0), (0.0, -200.0)),
        s=20.0,
        speed=truck_speed,
        length=12.0,
        width=2.5,
        kind="truck",
    )
    ego = Agent("ego", straight_path((30.0, -40.0), (30.0, 100.0)), s=38.0, speed=0.0)
    return ego, [car, truck]


def test_a_blocker_that_leaves_the_way_lifts_its_shadow() -> None:
    ego, others = _crossing_scene(truck_speed=2.0)
    paper = risk_shadowing(ego, others)
    assert paper.blocked_by["car"] == "truck" and "car" in paper.filtered
    lifted = risk_shadowing(ego, others, ShadowingConfig(expiring_shadows=True))
    blocker, t_clear = lifted.cleared["car"]
    assert blocker == "truck" and 0.0 < t_clear < 8.0
    point = paper.collision_points["car"][0]
    assert lifted.reachability["car"][1] == pytest.approx(point.l + 10.0 * (8.0 - t_clear))
    assert "car" in lifted.relevant  # the waiting car reaches the ego once the truck has gone
    assert "leaves its way" in lifted.explain("car")


def test_a_blocker_still_in_the_way_at_the_horizon_keeps_its_shadow() -> None:
    ego, others = _crossing_scene(truck_speed=0.5)
    paper = risk_shadowing(ego, others)
    lifted = risk_shadowing(ego, others, ShadowingConfig(expiring_shadows=True))
    assert "car" not in lifted.cleared
    assert lifted.reachability["car"] == paper.reachability["car"]
    assert "car" in lifted.filtered


def test_expiring_shadows_must_be_a_bool() -> None:
    with pytest.raises(ValueError, match="expiring_shadows"):
        ShadowingConfig(expiring_shadows=1)  # type: ignore[arg-type]


def test_agents_already_overlapping() -> None:
    road = straight_path((0.0, 0.0), (300.0, 0.0))
    ego = Agent("ego", road, s=10.0, speed=5.0)
    rammed = Agent("rammed", road, s=12.0, speed=0.0)
    result = risk_shadowing(ego, [rammed])
    assert result.reachability["ego"] == (10.0, 10.0)
    assert result.relevant == ("rammed",)


# --- properties on random scenes --------------------------------------------------------------


@st.composite
def agents(draw: st.DrawFn, agent_id: str, far: bool = False) -> Agent:
    path = PATHS[draw(st.integers(0, len(PATHS) - 1))]
    if far:
        path = type(path)(path.points + 10_000.0)
    truck = draw(st.booleans())
    return Agent(
        agent_id,
        path,
        s=draw(st.floats(-10.0, path.length + 10.0)),
        speed=draw(st.floats(0.0, 20.0)),
        length=12.0 if truck else draw(st.floats(3.0, 6.0)),
        width=2.5 if truck else draw(st.floats(1.5, 2.2)),
        kind="truck" if truck else "car",
    )


@st.composite
def scenes(draw: st.DrawFn, max_others: int = 8) -> tuple[Agent, list[Agent]]:
    n = draw(st.integers(0, max_others))
    return draw(agents("ego")), [draw(agents(f"a{k}")) for k in range(n)]


configs = st.builds(
    ShadowingConfig,
    horizon=st.sampled_from([4.0, 8.0]),
    dt=st.sampled_from([0.1, 0.2]),
    d_thr=st.floats(0.2, 2.0),
    rear_end=st.sampled_from(["follower", "both"]),
)

PROPERTY = settings(max_examples=60, deadline=None)
# [m] Rounding allowance of "a longer area comes only closer": the curve footprints at every
# turning vertex cover the swept footprint exactly, so a longer area holds a shorter one (the
# largest excess measured on 1,500 hypothesis scenes: 7.1e-15 m; it was 0.26 m with footprints
# sampled every 0.5 m, see the tight-turn test at the end of this file).
SAMPLING_TOLERANCE = 1e-9


@PROPERTY
@given(scene=scenes(), config=configs, seed=st.integers(0, 2**32 - 1))
def test_result_does_not_depend_on_the_order_of_others(
    scene: tuple[Agent, list[Agent]], config: ShadowingConfig, seed: int
) -> None:
    ego, others = scene
    shuffled = list(others)
    random.Random(seed).shuffle(shuffled)
    a, b = risk_shadowing(ego, others, config), risk_shadowing(ego, shuffled, config)
    assert set(a.filtered) == set(b.filtered)
    assert a.reachability == b.reachability
    assert a.blocked_by == b.blocked_by
    assert [o.id for o in shuffled if o.id in b.filtered] == list(b.filtered)  # input order


@PROPERTY
@given(scene=scenes(), far=st.lists(st.integers(0, 10**6), min_size=1, max_size=3), data=st.data())
def test_an_agent_that_never_comes_near_is_filtered(
    scene: tuple[Agent, list[Agent]], far: list[int], data: st.DataObject
) -> None:
    ego, others = scene
    distant = [data.draw(agents(f"far{k}", far=True)) for k in range(len(far))]
    result = risk_shadowing(ego, others + distant)
    assert {a.id for a in distant} <= set(result.filtered)


@PROPERTY
@given(scene=scenes(), margin=st.floats(0.0, 5.0))
def test_margin_never_filters_more(scene: tuple[Agent, list[Agent]], margin: float) -> None:
    ego, others = scene
    plain = risk_shadowing(ego, others)
    safer = risk_shadowing(ego, others, ShadowingConfig(margin=margin))
    assert set(safer.filtered) <= set(plain.filtered)


@PROPERTY
@given(scene=scenes(), config=configs)
def test_expiring_shadows_only_lengthen_areas(
    scene: tuple[Agent, list[Agent]], config: ShadowingConfig
) -> None:
    ego, others = scene
    plain = risk_shadowing(ego, others, config)
    lifted = risk_shadowing(ego, others, dataclasses.replace(config, expiring_shadows=True))
    # Longer areas come only closer (to rounding): a longer area holds the shorter one.
    for key, gap in lifted.distances.items():
        assert gap <= plain.distances[key] + SAMPLING_TOLERANCE
        if key in lifted.filtered and key not in plain.filtered:
            assert plain.distances[key] > config.d_thr - SAMPLING_TOLERANCE
    for key, (lo, hi) in plain.reachability.items():
        assert lifted.reachability[key][0] == lo
        assert lifted.reachability[key][1] >= hi - 1e-9
        if key in lifted.cleared:
            assert lifted.blocked_by[key] is None
            assert lifted.cleared[key][0] == plain.blocked_by[key]
        else:
            assert lifted.reachability[key][1] == hi
            assert lifted.blocked_by[key] == plain.blocked_by[key]


@PROPERTY
@given(scene=scenes(), config=configs)
def test_deterministic_and_consistent(
    scene: tuple[Agent, list[Agent]], config: ShadowingConfig
) -> None:
    ego, others = scene
    first, second = risk_shadowing(ego, others, config), risk_shadowing(ego, others, config)
    assert first == second  # every field but the (equal) area geometry
    assert set(first.filtered) | set(first.relevant) == {a.id for a in others}
    assert not set(first.filtered) & set(first.relevant)
    for agent in (ego, *others):
        lo, hi = first.reachability[agent.id]
        assert lo == agent.s and agent.s <= hi <= agent.s + agent.speed * config.horizon + 1e-9
        points = first.collision_points[agent.id]
        assert [p.l for p in points] == sorted(p.l for p in points)
        assert all(p.dce < config.d_thr for p in points)
        assert (first.blocked_by[agent.id] is None) == (not points)
    for other in others:
        gap = first.distances[other.id]
        assert np.isfinite(gap) and gap >= 0.0
        assert (other.id in first.filtered) == (gap >= config.d_thr)
        # Two agents whose areas both end at their mutual collision point reach each other.
        if first.blocked_by[other.id] == ego.id and first.blocked_by[ego.id] == other.id:
            assert other.id in first.relevant


@settings(max_examples=40, deadline=None)
@given(scene=scenes(max_others=5), config=configs)
def test_culled_encounters_equal_the_exhaustive_pairwise_model(
    scene: tuple[Agent, list[Agent]], config: ShadowingConfig
) -> None:
    ego, others = scene
    agents_ = (ego, *others)
    result = risk_shadowing(ego, others, config)
    for i, a in enumerate(agents_):
        for b in agents_[i + 1 :]:
            enc = closest_encounter(a, b, config)
            found = [p for p in result.collision_points[a.id] if p.other == b.id]
            # Under rear_end="follower" the leader of a rear end gets no collision point.
            led = config.rear_end == "follower" and enc.follower == b.id
            assert bool(found) == (enc.collision and not led)
            if found:
                assert found[0].dce == pytest.approx(enc.dce, abs=1e-12)
                assert found[0].tce == pytest.approx(enc.tce)
                assert found[0].l == pytest.approx(enc.l_a)


def test_a_longer_area_on_a_tight_turn_covers_the_shorter_ones_footprints() -> None:
    # Found by test_expiring_shadows_only_lengthen_areas: the ego truck's area grew from
    # [0, 27.3] to [0, 28.0] m and its distance to a1's area from 0.00 to 0.26 m while the
    # curve footprints were sampled every 0.5 m from the interval's ends (a strict xfail
    # until the footprints sat at the turning vertices with both headings).
    path = next(p for p in PATHS if p.points[0].tolist() == [2.0, -30.0] and len(p.points) == 20)
    truck = Agent("ego", path, s=0.0, speed=7.0, length=12.0, width=2.5, kind="truck")

    def area(hi: float) -> shapely.Geometry:
        parts = [swept_areas([truck], [0.0], [hi])[0], *swept_footprints(truck, 0.0, hi)]
        return shapely.union_all(parts)

    short, long = area(27.3), area(28.0)
    assert short.difference(long).area < 1e-3  # the longer area holds the shorter


def _swept_miss(agent: Agent, lo: float, hi: float, margin: float = 0.0) -> float:
    """How far the footprints at 4,001 centres over ``[lo, hi]`` reach out of the area [m]."""
    parts = [swept_areas([agent], [lo], [hi], margin)[0], *swept_footprints(agent, lo, hi, margin)]
    area = shapely.union_all(parts)
    xy, direction = agent.path.pose(np.linspace(lo, hi, 4001))
    grown = margin + agent.body_margin
    rectangles = footprint_polygons(
        xy, direction, agent.length + 2 * grown, agent.width + 2 * grown
    )
    return float(shapely.distance(shapely.points(shapely.get_coordinates(rectangles)), area).max())


@pytest.mark.parametrize("margin", [0.0, 0.4])
def test_an_area_holds_its_footprint_everywhere_along_a_curve(margin: float) -> None:
    # The footprints at the turning vertices with both headings (plus the two ends) cover the
    # swept footprint exactly: densely sampled footprints lie inside to rounding, for cars and
    # trucks, intervals that start or end mid-curve, and a body margin. With footprints
    # sampled every 0.5 m (before issue 30's fix) these cases missed up to 0.49 m (trucks)
    # and 0.20 m (cars).
    rng = np.random.default_rng(30)
    curved = [p for p in PATHS if len(p.turning_stations)]
    worst = 0.0
    for k in range(24):
        path = curved[k % len(curved)]
        truck = k % 2 == 0
        agent = Agent(
            "a",
            path,
            s=0.0,
            speed=1.0,
            length=12.0 if truck else 4.5,
            width=2.5 if truck else 1.8,
            body_margin=0.3 if k % 3 == 0 else 0.0,
        )
        lo = float(rng.uniform(-5.0, path.length - 5.0))
        worst = max(worst, _swept_miss(agent, lo, lo + float(rng.uniform(0.0, 40.0)), margin))
    assert worst < 1e-9


def test_a_body_margin_inflates_the_agents_own_area_only() -> None:
    path = PATHS[0]
    plain = Agent("a", path, s=10.0, speed=5.0)
    body = dataclasses.replace(plain, body_margin=0.5)
    other = Agent("b", path, s=80.0, speed=0.0)
    inflated = swept_areas([plain], [10.0], [30.0], 0.5)[0]
    assert swept_areas([body], [10.0], [30.0])[0].equals(inflated)
    result = risk_shadowing(body, [other])
    reference = risk_shadowing(plain, [other])
    assert result.distances["b"] == pytest.approx(reference.distances["b"] - 0.5, abs=1e-9)
    with pytest.raises(ValueError, match="body_margin"):
        Agent("c", path, s=0.0, speed=0.0, body_margin=-0.1)
