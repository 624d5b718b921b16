"""The method's rules (DESIGN section 2): TCE on flat minima, rear ends, reasons, Fig. 7."""

from __future__ import annotations

import dataclasses
import math
import pathlib

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from rs_gym import Agent, Path, ShadowingConfig, closest_encounter, risk_shadowing
from rs_gym.encounter import REAR_END_ANGLE, TCE_TOLERANCE, collision_encounters
from rs_gym.examples import (
    grid_paths,
    paper_examples,
    random_scene,
    straight_path,
    turning_example,
)

BOTH = ShadowingConfig(rear_end="both")


def _rotated_road(angle: float, offset: float = 0.0, length: float = 400.0) -> Path:
    """A straight road through the origin at ``angle``, shifted ``offset`` to its left."""
    direction = np.array([math.cos(angle), math.sin(angle)])
    normal = np.array([-direction[1], direction[0]])
    start = -0.5 * length * direction + offset * normal
    return Path(np.array([start, start + length * direction]))


# --- TCE: the first step within 1e-6 m of the minimum -----------------------------------------


@pytest.mark.parametrize("angle", [0.0, 0.3, 1.0, 2.2, -2.9])
def test_equal_speed_following_has_its_tce_at_the_start(angle: float) -> None:
    # 0.6 m between the bumpers all the way: d(t) is flat, DCE = 0.6 (< d_thr).
    road = _rotated_road(angle)
    leader = Agent("leader", road, s=105.1, speed=9.0)
    for shift in (0.0, 1e-3, -1e-3):
        follower = Agent("follower", road, s=100.0 + shift, speed=9.0)
        enc = closest_encounter(follower, leader)
        assert enc.collision
        assert enc.dce == pytest.approx(0.6 - shift, abs=1e-9)
        assert enc.tce == 0.0


@pytest.mark.parametrize("angle", [0.0, 0.7, 2.5])
def test_side_by_side_has_its_tce_at_the_start(angle: float) -> None:
    # Two cars abreast in lanes 2.5 m apart (0.7 m between their sides), same speed.
    left = Agent("left", _rotated_road(angle, 2.5), s=150.0, speed=11.0)
    right = Agent("right", _rotated_road(angle), s=150.0, speed=11.0)
    enc = closest_encounter(left, right)
    assert enc.collision and enc.dce == pytest.approx(0.7, abs=1e-9)
    assert enc.tce == 0.0


@pytest.mark.parametrize("angle", [0.0, 0.4, 1.9, -1.2])
def test_passing_a_stopped_truck_takes_the_first_step_alongside(angle: float) -> None:
    # A car passes a stopped truck in the next lane; the gap is flat (0.45 m) while they are
    # alongside. TCE is the first step at which the car's front reaches the truck's rear.
    truck = Agent("truck", _rotated_road(angle, 2.6), s=150.0, speed=0.0, length=12.0, width=2.5)
    car = Agent("car", _rotated_road(angle), s=120.0, speed=10.0)
    enc = closest_encounter(car, truck)
    gap = 2.6 - 0.5 * 2.5 - 0.5 * 1.8
    assert enc.dce == pytest.approx(gap, abs=1e-9)
    # Alongside from l = 150 - 6 - 2.25 = 141.75, i.e. t = 2.175 s: the first step is 2.2 s.
    assert enc.tce == pytest.approx(2.2)
    assert enc.follower is None  # side by side, not a rear end


def test_tce_never_depends_on_float_noise_in_a_flat_minimum() -> None:
    # Many rotated copies of the equal-speed pair: TCE is always 0, never a later noisy step.
    for angle in np.linspace(-math.pi, math.pi, 37):
        road = _rotated_road(float(angle))
        enc = closest_encounter(
            Agent("f", road, s=100.0, speed=8.0), Agent("l", road, s=104.9, speed=8.0)
        )
        assert enc.tce == 0.0


def _moved(agent: Agent, rotation: np.ndarray, shift: np.ndarray) -> Agent:
    points = agent.path.points @ rotation.T + shift
    return dataclasses.replace(agent, path=Path(points))


PATHS = grid_paths(blocks=1, spacing=60.0)
EDGE = 1e-9  # rounding of a rigid motion; grid scenes hit the thresholds exactly (45-degree arcs)


def _rear_end_knife_edge(a: Agent, b: Agent, enc) -> bool:
    """Whether the rear-end classification of ``enc`` sits on one of its thresholds."""
    da, db = a.path.direction(enc.l_a), b.path.direction(enc.l_b)
    if abs(float(np.dot(da, db)) - math.cos(math.radians(REAR_END_ANGLE))) < EDGE:
        return True
    offset = np.subtract(enc.xy_a, enc.xy_b)
    reach = 0.5 * (a.width + b.width)
    for off, heading, length in ((offset, db, b.length), (-offset, da, a.length)):
        along = float(np.dot(off, heading))
        across = float(off[0] * heading[1] - off[1] * heading[0])
        if abs(along + 0.5 * length) < EDGE or abs(abs(across) - reach) < EDGE:
            return True
    return False


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 8),
    angle=st.floats(-math.pi, math.pi),
    shift=st.tuples(st.floats(-500.0, 500.0), st.floats(-500.0, 500.0)),
)
@example(seed=919, n=5, angle=2.0, shift=(0.0, 0.0))  # found by hypothesis: a knife edge
def test_a_rigid_motion_changes_no_tce_and_no_filter_result(
    seed: int, n: int, angle: float, shift: tuple[float, float]
) -> None:
    ego, others = random_scene(n, np.random.default_rng(seed), paths=PATHS)
    rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    offset = np.array(shift)
    moved_ego = _moved(ego, rotation, offset)
    moved_others = [_moved(a, rotation, offset) for a in others]
    config = ShadowingConfig()
    before = collision_encounters((ego, *others), config)
    after = collision_encounters((moved_ego, *moved_others), config)
    # Only pairs clear of the threshold can be compared (rounding may move a DCE across it).
    clear = {(e.a, e.b): e for e in before if abs(e.dce - config.d_thr) > 1e-6 and e.dce > 1e-6}
    by_id = {a.id: a for a in (ego, *others)}
    knife_edge = False  # a rear-end classification on its threshold: who is cut may differ
    for e in after:
        if (e.a, e.b) in clear:
            assert e.tce == clear[(e.a, e.b)].tce
            if not _rear_end_knife_edge(by_id[e.a], by_id[e.b], clear[(e.a, e.b)]):
                assert e.follower == clear[(e.a, e.b)].follower
            else:
                knife_edge = True
    first = risk_shadowing(ego, others, config)
    second = risk_shadowing(moved_ego, moved_others, config)
    if all(abs(d - config.d_thr) > 1e-6 for d in first.distances.values()):
        assert first.filtered == second.filtered
        if not knife_edge:  # (seed 919, n 5, angle 2: a follower on the edge, blockers differ)
            assert first.reason == second.reason
            assert first.blocked_by == second.blocked_by


def test_the_culled_search_finds_the_tolerant_tce_too() -> None:
    # The scene filter (culling, early stop at a sure overlap) and the pairwise model agree.
    road = _rotated_road(0.9)
    agents = (
        Agent("ego", road, s=100.0, speed=8.0),
        Agent("lead", road, s=104.9, speed=8.0),
        Agent("side", _rotated_road(0.9, 2.5), s=100.0, speed=8.0),
    )
    config = ShadowingConfig()
    found = {(e.a, e.b): e for e in collision_encounters(agents, config)}
    for i, a in enumerate(agents):
        for b in agents[i + 1 :]:
            enc = closest_encounter(a, b, config)
            assert (enc.a, enc.b) in found
            assert found[(enc.a, enc.b)].tce == enc.tce
    assert TCE_TOLERANCE == 1e-6


# --- rear ends ---------------------------------------------------------------------------------


def test_same_path_following_is_a_rear_end_and_only_the_follower_stops() -> None:
    road = straight_path((0.0, 0.0), (400.0, 0.0))
    ego = Agent("ego", road, s=20.0, speed=14.0)
    slow = Agent("slow", road, s=50.0, speed=4.0)
    enc = closest_encounter(ego, slow)
    assert enc.collision and enc.follower == "ego"
    result = risk_shadowing(ego, [slow])
    assert [p.other for p in result.collision_points["ego"]] == ["slow"]
    assert result.collision_points["slow"] == ()
    assert result.reachability["slow"] == (50.0, 50.0 + 4.0 * 8.0)  # to the horizon
    assert result.blocked_by["ego"] == "slow" and result.blocked_by["slow"] is None
    # The paper's literal rule gives the point to both: the leader's area ends at it.
    both = risk_shadowing(ego, [slow], BOTH)
    assert both.blocked_by["slow"] == "ego"
    assert both.reachability["slow"][1] < 50.0 + 4.0 * 8.0
    assert result.relevant == both.relevant == ("slow",)


def test_a_shallow_merge_from_behind_is_a_rear_end() -> None:
    # The follower merges at 20 degrees into the leader's lane and hits its back on the ramp.
    leader = Agent("leader", straight_path((0.0, 0.0), (300.0, 0.0)), s=75.0, speed=2.0)
    angle = math.radians(20.0)
    merge_end = np.array([80.0, 0.0])
    start = merge_end - 60.0 * np.array([math.cos(angle), math.sin(angle)])
    merger = Agent("merger", Path([start, merge_end, [300.0, 0.0]]), s=20.0, speed=12.0)
    enc = closest_encounter(merger, leader)
    assert enc.collision and enc.follower == "merger"
    assert enc.l_a < 60.0  # still on the ramp, at an angle
    result = risk_shadowing(merger, [leader])
    assert result.collision_points["leader"] == ()
    assert risk_shadowing(merger, [leader], BOTH).blocked_by["leader"] == "merger"


def test_a_right_angle_crossing_is_not_a_rear_end() -> None:
    ew = Agent("ew", straight_path((-50.0, 0.0), (50.0, 0.0)), s=30.0, speed=10.0)
    ns = Agent("ns", straight_path((0.0, -50.0), (0.0, 50.0)), s=30.0, speed=10.0)
    enc = closest_encounter(ew, ns)
    assert enc.collision and enc.follower is None
    for config in (ShadowingConfig(), BOTH):
        result = risk_shadowing(ew, [ns], config)
        assert result.blocked_by == {"ew": "ns", "ns": "ew"}


def test_a_head_on_encounter_is_not_a_rear_end() -> None:
    road = straight_path((0.0, 0.0), (200.0, 0.0))
    back = Path(road.points[::-1].copy())
    a = Agent("a", road, s=50.0, speed=10.0)
    b = Agent("b", back, s=50.0, speed=10.0)
    enc = closest_encounter(a, b)
    assert enc.collision and enc.follower is None


def test_rear_end_rule_is_validated() -> None:
    with pytest.raises(ValueError, match="rear_end"):
        ShadowingConfig(rear_end="leader")


# --- reasons -----------------------------------------------------------------------------------


def test_every_other_agent_has_a_reason() -> None:
    for _, (ego, others) in paper_examples().values():
        result = risk_shadowing(ego, others)
        assert list(result.reason) == [a.id for a in others]
        for key in result.relevant:
            assert result.reason[key] == "relevant"
        for key in result.filtered:
            assert result.reason[key] in ("shadowed", "out_of_reach")
        assert set(result.shadowed) | set(result.out_of_reach) == set(result.filtered)


def test_out_of_reach_means_filtered_even_alone_with_the_ego() -> None:
    road = straight_path((0.0, 0.0), (400.0, 0.0))
    ego = Agent("ego", road, s=20.0, speed=10.0)
    far = Agent("far", straight_path((0.0, 50.0), (400.0, 50.0)), s=20.0, speed=10.0)
    ahead = Agent("ahead", road, s=300.0, speed=10.0)
    result = risk_shadowing(ego, [far, ahead])
    assert result.reason == {"far": "out_of_reach", "ahead": "out_of_reach"}
    assert "out of reach" in result.explain("far")
    for agent in (far, ahead):
        assert risk_shadowing(ego, [agent]).filtered == (agent.id,)


def test_shadowed_means_relevant_alone_with_the_ego() -> None:
    for is_filter, (ego, others) in paper_examples().values():
        result = risk_shadowing(ego, others)
        for agent in others:
            alone = risk_shadowing(ego, [agent])
            if result.reason[agent.id] == "shadowed":
                assert alone.relevant == (agent.id,)
            elif result.reason[agent.id] == "out_of_reach":
                assert alone.filtered == (agent.id,)
        assert bool(result.shadowed) == is_filter


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1), n=st.integers(2, 10), rule=st.sampled_from(["follower", "both"])
)
def test_reasons_equal_the_alone_with_the_ego_definition(seed: int, n: int, rule: str) -> None:
    ego, others = random_scene(n, np.random.default_rng(seed), paths=PATHS)
    config = ShadowingConfig(rear_end=rule)
    result = risk_shadowing(ego, others, config)
    for agent in others:
        if result.reason[agent.id] == "relevant":
            continue
        alone = risk_shadowing(ego, [agent], config)
        expected = "shadowed" if alone.relevant else "out_of_reach"
        assert result.reason[agent.id] == expected


# --- the paper's reachability examples (Fig. 7) ------------------------------------------------

FILTER_BLOCKERS = {
    # example: (shadowed agent, whose collision point ends which area)
    "intro": ("car", ("car", "truck")),
    "crossing": ("car", ("car", "truck")),
    "following_strong_brake": ("front", ("ego", "middle")),
    "following_stopped": ("front", ("ego", "middle")),
}


@pytest.mark.parametrize("name", list(paper_examples()))
@pytest.mark.parametrize("rule", ["follower", "both"])
def test_the_papers_reachability_examples(name: str, rule: str) -> None:
    is_filter, (ego, others) = paper_examples()[name]
    result = risk_shadowing(ego, others, ShadowingConfig(rear_end=rule))
    if is_filter:
        shadowed, (owner, blocker) = FILTER_BLOCKERS[name]
        assert result.reason[shadowed] == "shadowed"
        assert result.blocked_by[owner] == blocker
        assert "shadowed" in result.explain(shadowed)
    else:
        # Non-filter examples: every car is kept (areas overlap, or they passed each other).
        cars = [a.id for a in others if a.kind == "car"]
        assert all(result.reason[key] == "relevant" for key in cars)
        assert result.shadowed == ()


def test_intro_keeps_the_truck() -> None:
    # "The truck is thus considered": under either rule.
    _, (ego, others) = paper_examples()["intro"]
    for config in (ShadowingConfig(), BOTH):
        assert risk_shadowing(ego, others, config).reason["truck"] == "relevant"


def test_turning_example_shadows_the_oncoming_car_behind_the_waiting_truck() -> None:
    ego, others = turning_example()
    result = risk_shadowing(ego, others)
    assert result.reason == {"car": "shadowed", "truck": "out_of_reach"}
    assert result.blocked_by["car"] == "truck"
    enc = closest_encounter(others[0], others[1])
    assert enc.follower == "car"  # the car runs into the waiting truck's back


def test_demo_prints_the_reasons(capsys: pytest.CaptureFixture[str]) -> None:
    from rs_gym.demo import main

    main([])
    out = capsys.readouterr().out
    assert "== intro (filter example)\n   shadowed: car\n" in out
    assert "out of reach (even alone with the ego)" in out


def test_demo_draws_the_fig7_examples(
    tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from rs_gym.demo import main

    figure = tmp_path / "fig7.png"
    main(["--plot", str(figure)])
    assert f"wrote {figure}" in capsys.readouterr().out
    assert figure.stat().st_size > 10_000
