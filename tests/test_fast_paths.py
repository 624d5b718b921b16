"""The fast paths of risk shadowing give exactly what the plain computations give.

The reference (:func:`reference`) is the filter computed the plain way, with the exact shapely
geometry this package keeps for ``areas``: every pair's footprint distance at every time step
(no culling), the reachability step on the resulting encounters, every agent's 2-D area built
and measured with shapely, and the reasons from the agents' alone areas built and measured
with shapely. ``risk_shadowing`` must give the same numbers, bit for bit, on thousands of
random scenes: the closed-form geometry of the hot path only decides what shapely need not
measure.
"""

from __future__ import annotations

import copy
import dataclasses
import pickle
from collections.abc import Sequence

import numpy as np
import pytest
import shapely

from rs_gym import Agent, Path, ShadowingConfig, _kernels, risk_shadowing
from rs_gym.behaviour import BehaviourModel, HypothesisRows
from rs_gym.encounter import (
    Encounter,
    _candidate_pairs,
    _entry_distances,
    _first_vertex_inside,
    _follower_id,
    _followers,
    _near_entries,
    _tce_index,
    closest_encounter,
    collision_encounters,
)
from rs_gym.examples import grid_paths, paper_examples, random_scene, truck_example
from rs_gym.footprint import (
    MITRE_LIMIT,
    area_rectangles,
    area_scans,
    footprint_corners,
    footprint_polygons,
    half_diagonal,
    path_bands,
    rectangle_distances,
    separation_lower_bound,
    swept_footprints,
    swept_footprints_batch,
)
from rs_gym.path import path_rows
from rs_gym.prediction import predict_poses
from rs_gym.shadowing import ShadowingResult, _area_gaps, _area_parts, _intervals, _parts_distance

# ----------------------------------------------------------------------------------------------
# The reference: the plain computation, exact shapely geometry everywhere.


@pytest.fixture(params=[True, False], ids=["compiled", "numpy"])
def kernels(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> bool:
    """Run a test with the compiled kernels (rs_gym._kernels) and with the numpy paths."""
    if request.param and not _kernels.ENABLED:
        pytest.skip("numba is not installed (or RS_GYM_NUMBA=0): no compiled kernels")
    monkeypatch.setattr(_kernels, "ENABLED", request.param)
    return bool(request.param)


def _exhaustive_encounters(
    agents: Sequence[Agent],
    config: ShadowingConfig,
    arclength: np.ndarray | None = None,
    groups: np.ndarray | None = None,
) -> list[Encounter]:
    """Every pair's shapely footprint distance at every time step: the colliding encounters."""
    times = config.times
    arclength, xy, direction = predict_poses(agents, times, arclength)
    size = np.array([[a.length, a.width] for a in agents])
    polygons = footprint_polygons(xy, direction, size[:, 0, None], size[:, 1, None])
    found = []
    for i in range(len(agents)):
        for j in range(i + 1, len(agents)):
            if groups is not None and groups[i] == groups[j]:
                continue
            dist = shapely.distance(polygons[i], polygons[j])
            k, dce = _tce_index(dist)
            if not dce < config.d_thr:
                continue
            code = _followers(
                xy[i, k], direction[i, k], size[i], xy[j, k], direction[j, k], size[j]
            )
            a, b = agents[i].id, agents[j].id
            found.append(
                Encounter(
                    a,
                    b,
                    float(dce),
                    float(times[k]),
                    float(arclength[i, k]),
                    float(arclength[j, k]),
                    (float(xy[i, k, 0]), float(xy[i, k, 1])),
                    (float(xy[j, k, 0]), float(xy[j, k, 1])),
                    True,
                    _follower_id(a, b, int(code)),
                )
            )
    return found


def _reference_reasons(
    agents: Sequence[Agent],
    encounters: Sequence[Encounter],
    hi: np.ndarray,
    far: np.ndarray,
    config: ShadowingConfig,
    parts: list,
    rows: HypothesisRows | None,
) -> dict[str, str]:
    """Shadowed iff alone with the ego (their mutual encounters only) the areas meet."""
    ego = agents[0]
    owner = None if rows is None else dict(zip(rows.ids, rows.owner.tolist(), strict=True))
    reason = {}
    for k, agent in enumerate(agents[1:], start=1):
        if not far[k - 1]:
            reason[agent.id] = "relevant"
            continue
        if rows is None:
            mutual = [e for e in encounters if {e.a, e.b} == {ego.id, agent.id}]
        else:
            mutual = [e for e in encounters if {owner[e.a], owner[e.b]} == {0, k}]
        pair_rows = None if rows is None else rows.restrict([0, k])
        _, alone, *_ = _intervals((ego, agent), mutual, config, pair_rows)
        if alone[0] == hi[0] and alone[1] == hi[k]:
            reason[agent.id] = "out_of_reach"
            continue
        ego_parts = (
            parts[0]
            if alone[0] == hi[0]
            else _area_parts([ego], np.array([ego.s]), alone[:1], config.margin)[0]
        )
        own = (
            parts[k]
            if alone[1] == hi[k]
            else _area_parts([agent], np.array([agent.s]), alone[1:], config.margin)[0]
        )
        gap = _area_gaps([ego, agent], [ego_parts, own], config)[0]
        reason[agent.id] = "shadowed" if gap < config.d_thr else "out_of_reach"
    return reason


def reference(ego: Agent, others: Sequence[Agent], config: ShadowingConfig) -> dict:
    """Return the fields of ``risk_shadowing(ego, others, config)``, computed the plain way."""
    agents = (ego, *others)
    rows = None
    if config.behaviour is None:
        encounters = _exhaustive_encounters(agents, config)
    else:
        rows = config.behaviour.rows(agents, fixed=1, d_thr=config.d_thr)
        row_agents = [
            dataclasses.replace(agents[k], id=key)
            for k, key in zip(rows.owner.tolist(), rows.ids, strict=True)
        ]
        encounters = _exhaustive_encounters(
            row_agents, config, rows.arclength(config.times), rows.owner
        )
    lo, hi, blocked_by, cleared, points = _intervals(agents, encounters, config, rows)
    parts = _area_parts(agents, lo, hi, config.margin)
    gaps = _area_gaps(agents, parts, config)
    far = gaps >= config.d_thr
    return {
        "filtered": tuple(a.id for a, out in zip(others, far, strict=True) if out),
        "relevant": tuple(a.id for a, out in zip(others, far, strict=True) if not out),
        "reachability": {a.id: (float(lo[k]), float(hi[k])) for k, a in enumerate(agents)},
        "collision_points": points,
        "blocked_by": {a.id: blocked_by[k] for k, a in enumerate(agents)},
        "distances": {a.id: float(g) for a, g in zip(others, gaps, strict=True)},
        "cleared": cleared,
        "reason": _reference_reasons(agents, encounters, hi, far, config, parts, rows),
        "area_parts": {a.id: parts[k] for k, a in enumerate(agents)},
    }


def _bits(value: object) -> object:
    """``value`` with every float as its exact hex string (so -0.0 differs from 0.0)."""
    if isinstance(value, float):
        return value.hex()
    if isinstance(value, dict):
        return {k: _bits(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return type(value)(_bits(v) for v in value)
    if dataclasses.is_dataclass(value):
        return (type(value).__name__, _bits(dataclasses.astuple(value)))
    return value


def _assert_same(result: ShadowingResult, expected: dict, geometry: bool) -> None:
    for name in (
        "filtered",
        "relevant",
        "reachability",
        "collision_points",
        "blocked_by",
        "distances",
        "cleared",
        "reason",
    ):
        got = getattr(result, name)
        got = dict(got) if isinstance(got, dict) or hasattr(got, "keys") else got
        assert _bits(got) == _bits(expected[name]), name
    if geometry:
        for key, parts in expected["area_parts"].items():
            mine = result.area_parts[key]
            assert len(mine) == len(parts)
            assert all(
                shapely.equals_exact(a, b, tolerance=0.0) for a, b in zip(mine, parts, strict=True)
            )


_GRIDS = (
    grid_paths(blocks=1, spacing=40.0),  # crowded: many overlaps
    grid_paths(blocks=1, spacing=60.0),
    grid_paths(blocks=3, spacing=80.0),
    grid_paths(blocks=2, spacing=50.0, lane=1.5),
)


def _wiggly_paths(rng: np.random.Generator, count: int) -> list[Path]:
    """Smooth random curves, S-bends and zigzags with short segments and sharp turns."""
    paths = []
    for k in range(count):
        if k % 3 == 0:  # a smooth curve sampled every ~0.5 m
            t = np.linspace(0.0, 1.0, int(rng.integers(20, 120)))
            amp, freq = rng.uniform(2.0, 20.0), rng.uniform(0.5, 3.0)
            pts = np.c_[t * 80.0, amp * np.sin(2 * np.pi * freq * t)]
        elif k % 3 == 1:  # zigzag: turns up to ~160 degrees, segments 0.05 ... 8 m
            n = int(rng.integers(3, 15))
            heading = np.cumsum(rng.uniform(-2.8, 2.8, n))
            steps = rng.uniform(0.05, 8.0, n)[:, None] * np.c_[np.cos(heading), np.sin(heading)]
            pts = np.r_[[[0.0, 0.0]], np.cumsum(steps, axis=0)]
        else:  # straight lanes joined collinearly (as the environments' routes)
            ends = np.sort(rng.uniform(0.0, 120.0, int(rng.integers(2, 6))))
            direction = np.array([np.cos(a := rng.uniform(-np.pi, np.pi)), np.sin(a)])
            pts = np.r_[[[0.0, 0.0]], ends[:, None] * direction]
        paths.append(Path(pts + rng.uniform(-30.0, 30.0, 2)))
    return paths


_CONFIGS = (
    ShadowingConfig(),
    ShadowingConfig(rear_end="both"),
    ShadowingConfig(margin=0.5),
    ShadowingConfig(d_thr=2.0, dt=0.2),
    ShadowingConfig(behaviour=BehaviourModel(pull_away=2.0, pull_away_speed=3.0)),
    ShadowingConfig(expiring_shadows=True, horizon=12.0),
)


def _scenes(count: int, seed: int) -> list[tuple[Agent, list[Agent], ShadowingConfig]]:
    rng = np.random.default_rng(seed)
    wiggly = _wiggly_paths(rng, 60)
    scenes = [(*scene, ShadowingConfig()) for _, scene in paper_examples().values()]
    for k in range(count - len(scenes)):
        n = int(rng.choice([1, 2, 3, 3, 4, 5, 6, 8, 10, 14]))
        paths = wiggly if k % 5 == 4 else _GRIDS[k % len(_GRIDS)]
        ego, others = random_scene(n, rng, paths=paths)
        scenes.append((ego, others, _CONFIGS[k % len(_CONFIGS)]))
    return scenes


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.usefixtures("kernels")
def test_the_filter_equals_the_plain_shapely_computation(seed: int) -> None:
    for k, (ego, others, config) in enumerate(_scenes(150, seed)):
        result = risk_shadowing(ego, others, config)
        _assert_same(result, reference(ego, others, config), geometry=k % 10 == 0)


@pytest.mark.slow
def test_the_filter_equals_the_plain_shapely_computation_on_5000_scenes(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # The path that runs (the compiled kernels where numba is there) on all 5,000 scenes
    # against one reference per scene (the reference is most of the cost); the numpy paths,
    # the reference implementation of the kernels, on every 5th of them too.
    compiled = bool(_kernels.ENABLED)
    for k, (ego, others, config) in enumerate(_scenes(5000, 100)):
        expected = reference(ego, others, config)
        for enabled in (compiled, False) if compiled and k % 5 == 0 else (compiled,):
            monkeypatch.setattr(_kernels, "ENABLED", enabled)
            _assert_same(risk_shadowing(ego, others, config), expected, geometry=k % 25 == 0)


def test_the_reference_encounters_are_the_pairwise_closest_encounters() -> None:
    rng = np.random.default_rng(3)
    config = ShadowingConfig()
    for _ in range(20):
        ego, others = random_scene(6, rng, paths=_GRIDS[0])
        agents = (ego, *others)
        expected = [
            enc
            for i, a in enumerate(agents)
            for b in agents[i + 1 :]
            if (enc := closest_encounter(a, b, config)).collision
        ]
        assert _exhaustive_encounters(agents, config) == expected
        assert collision_encounters(agents, config) == expected


# ----------------------------------------------------------------------------------------------
# The lazy fields.


def test_reasons_distances_and_areas_are_built_on_first_access_only(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from rs_gym import shadowing

    ego, others = truck_example()
    calls = []
    for name in ("_reasons", "_area_parts"):
        original = getattr(shadowing, name)

        def spy(*args: object, _original=original, _name=name, **kwargs: object) -> object:
            calls.append(_name)
            return _original(*args, **kwargs)

        monkeypatch.setattr(shadowing, name, spy)
    result = risk_shadowing(ego, others)
    assert result.filtered == ("car",) and calls == []
    assert result.reason == {"car": "shadowed", "truck": "relevant"}
    assert calls == ["_reasons"]
    assert result.distances["truck"] == 0.0 and calls.count("_area_parts") == 1
    assert result.areas["car"].area > 0.0 and calls.count("_area_parts") == 1  # built once


def test_a_result_with_lazy_fields_compares_copies_and_pickles_as_with_dicts() -> None:
    ego, others = truck_example()
    first, second = risk_shadowing(ego, others), risk_shadowing(ego, others)
    assert first == second and first.reason == second.reason
    assert first.reason == {"car": "shadowed", "truck": "relevant"}
    assert {"car": "shadowed", "truck": "relevant"} == first.reason
    assert dict(first.reason) == {"car": "shadowed", "truck": "relevant"}
    assert "shadowed" in repr(first) and "car" in first.reason and len(first.reason) == 2
    assert first.reason.get("nobody") is None and list(first.reason) == ["car", "truck"]
    for clone in (pickle.loads(pickle.dumps(first)), copy.deepcopy(first)):
        assert clone == first and type(clone.reason) is dict
    assert dataclasses.replace(first, config=first.config) == first
    with pytest.raises(KeyError):
        first.reason["nobody"]
    with pytest.raises(TypeError):
        hash(first.reason)


# ----------------------------------------------------------------------------------------------
# Closed-form geometry against shapely.


def _random_rectangles(rng: np.random.Generator, m: int) -> tuple[np.ndarray, ...]:
    offset = rng.uniform(-1.0, 1.0, (m, 1)) * rng.choice([1.0, 100.0, 1000.0], (m, 1))
    xy_a, xy_b = rng.uniform(-8, 8, (m, 2)) + offset, rng.uniform(-8, 8, (m, 2)) + offset
    dir_a = rng.normal(size=(m, 2))
    dir_b = np.where(rng.random((m, 1)) < 0.3, dir_a, rng.normal(size=(m, 2)))  # some parallel
    dir_a /= np.linalg.norm(dir_a, axis=1, keepdims=True)
    dir_b /= np.linalg.norm(dir_b, axis=1, keepdims=True)
    half_a, half_b = rng.uniform(0.3, 6.0, (m, 2)), rng.uniform(0.3, 6.0, (m, 2))
    return xy_a, dir_a, half_a, xy_b, dir_b, half_b


def _shapely_distances(xy_a, dir_a, half_a, xy_b, dir_b, half_b) -> np.ndarray:
    return shapely.distance(
        footprint_polygons(xy_a, dir_a, 2 * half_a[:, 0], 2 * half_a[:, 1]),
        footprint_polygons(xy_b, dir_b, 2 * half_b[:, 0], 2 * half_b[:, 1]),
    )


def test_rectangle_distances_agree_with_shapely_to_rounding() -> None:
    rects = _random_rectangles(np.random.default_rng(7), 40000)
    got, expected = rectangle_distances(*rects), _shapely_distances(*rects)
    assert np.max(np.abs(got - expected)) < 1e-11  # coordinates up to ~1000 m
    np.testing.assert_array_equal(got == 0.0, expected == 0.0)
    xy_a, dir_a, half_a, xy_b, dir_b, half_b = rects
    bound = separation_lower_bound(xy_a, dir_a, 2 * half_a, xy_b, dir_b, 2 * half_b)
    assert np.all(bound <= expected + 1e-11)


def test_a_first_vertex_inside_means_shapely_distance_zero() -> None:
    xy_a, dir_a, half_a, xy_b, dir_b, half_b = _random_rectangles(np.random.default_rng(8), 40000)
    view = lambda v: np.ascontiguousarray(v).view(np.complex128)[:, 0]  # noqa: E731
    inside = _first_vertex_inside(
        view(xy_a), view(dir_a), half_a[:, 0], half_a[:, 1],
        view(xy_b), view(dir_b), half_b[:, 0], half_b[:, 1], 1e-6,
    )  # fmt: skip
    assert inside.sum() > 1000
    assert np.all(_shapely_distances(xy_a, dir_a, half_a, xy_b, dir_b, half_b)[inside] == 0.0)
    # The same footprint's polygon starts at that corner.
    corners = footprint_corners(xy_a[:5], dir_a[:5], 2 * half_a[:5, 0], 2 * half_a[:5, 1])
    first = shapely.get_coordinates(
        footprint_polygons(xy_a[:5], dir_a[:5], 2 * half_a[:5, 0], 2 * half_a[:5, 1])
    )
    np.testing.assert_array_equal(first.reshape(5, 5, 2)[:, 0], corners[:, 0])


def _pieces(rng: np.random.Generator, count: int) -> list[tuple[Agent, float, float, float]]:
    pieces = []
    for k, path in enumerate(_wiggly_paths(rng, count) + list(_GRIDS[0])[: count // 4]):
        truck = k % 3 == 0
        agent = Agent(
            "a", path, s=0.0, speed=1.0, length=12.0 if truck else 4.5, width=2.5 if truck else 1.8
        )
        lo = float(rng.uniform(-5.0, path.length))
        pieces.append(
            (agent, lo, lo + float(rng.uniform(0.0, 60.0)), float(rng.choice([0, 0, 0.4])))
        )
    return pieces


def test_area_rectangles_bound_the_shapely_bands_and_hold_the_footprints() -> None:
    # What the bounds of the overlap check rest on, on smooth curves, zigzags and lanes:
    # band within its segment rectangles + grow, segment rectangles - shrink within the band,
    # the curve footprints exactly shapely's, the scan's box around the whole area.
    rng = np.random.default_rng(9)
    for agent, lo, hi, margin in _pieces(rng, 240):
        rects = area_rectangles([agent], [lo], [hi], margin)
        if not rects.exact[0]:
            continue
        band = _area_parts([agent], np.array([lo]), np.array([hi]), margin)[0][0]
        is_band = rects.length != 0.5 * agent.length + margin  # the footprints' half length
        is_band |= rects.grow > 0.0
        z, u = rects.xy, rects.direction
        xy, heading = np.c_[z.real, z.imag], np.c_[u.real, u.imag]
        polygons = footprint_polygons(xy, heading, 2 * rects.length, 2 * rects.width)
        grow, shrink = rects.grow[is_band].max(), rects.shrink[is_band].max()
        samples = np.r_[
            shapely.get_coordinates(shapely.segmentize(band.exterior, 0.05)),
            shapely.get_coordinates(band.representative_point()),
        ]
        # The distance to the union of the rectangles is the least distance to one of them
        # (shapely.union_all of nearly collinear rectangles can come out wrong).
        to_union = shapely.distance(shapely.points(samples)[:, None], polygons[is_band]).min(axis=1)
        assert to_union.max() <= grow + 1e-9
        piece = agent.path.piece(lo - 0.5 * agent.length - margin, hi + 0.5 * agent.length + margin)
        assert shapely.distance(shapely.points(piece), band).max() <= 1e-9  # the centre line
        line = shapely.segmentize(shapely.LineString(piece), 0.05)
        assert shapely.distance(shapely.points(shapely.get_coordinates(line)), band).max() <= 1e-9
        inner = shapely.buffer(polygons[is_band], -shrink, join_style="mitre")
        inner = inner[~shapely.is_empty(inner)]
        assert np.all(
            shapely.distance(shapely.points(shapely.get_coordinates(inner)), band) <= 1e-9
        )
        footprints = swept_footprints(agent, lo, hi, margin)
        expected = shapely.get_coordinates(footprints).reshape(-1, 5, 2)[:, :4]
        mine = footprint_corners(
            xy[~is_band], heading[~is_band], 2 * rects.length[~is_band], 2 * rects.width[~is_band]
        )
        if len(footprints):
            # The same centres (to rounding; the scan keeps duplicates of lo and hi).
            gap = np.abs(mine[:, None] - expected[None]).max(axis=(2, 3)).min(axis=0)
            assert gap.max() < 1e-9
        else:
            assert len(mine) == 0
        x0, y0, x1, y1 = area_scans([agent], [lo], [hi], margin)[0].box
        area = shapely.union_all([band, *footprints])
        bx0, by0, bx1, by1 = area.bounds
        assert x0 <= bx0 + 1e-9 and y0 <= by0 + 1e-9 and bx1 <= x1 + 1e-9 and by1 <= y1 + 1e-9


def test_band_rectangles_reach_at_most_the_mitre_limit() -> None:
    assert MITRE_LIMIT == 5.0  # shapely.buffer's default, the one path_bands uses
    path = Path([[0.0, 0.0], [10.0, 0.0], [0.0, 0.5]])  # a hairpin beyond the limit
    agent = Agent("a", path, s=5.0, speed=0.0)
    rects = area_rectangles([agent], [5.0], [14.0])
    band = path_bands([agent], [2.75], [16.25], [0.9])[0]
    z, u = rects.xy, rects.direction
    polygons = footprint_polygons(
        np.c_[z.real, z.imag], np.c_[u.real, u.imag], 2 * rects.length, 2 * rects.width
    )
    coords = shapely.points(shapely.get_coordinates(band))
    assert shapely.distance(coords[:, None], polygons).min(axis=1).max() <= rects.grow.max() + 1e-9


# ----------------------------------------------------------------------------------------------
# Culling and bookkeeping.


def test_path_segment_lookup_matches_clipped_searchsorted() -> None:
    rng = np.random.default_rng(1)
    paths = [*grid_paths(blocks=1), Path(rng.normal(size=(7, 2)) * 30.0)]
    for path in paths:
        st = path.stations
        l_arr = np.concatenate(
            [st, np.nextafter(st, -np.inf), np.nextafter(st, np.inf), rng.uniform(-50, 500, 500)]
        )
        expected = np.clip(np.searchsorted(st, l_arr, side="right") - 1, 0, len(st) - 2)
        assert np.array_equal(path._segment(l_arr), expected)


@pytest.mark.usefixtures("kernels")
def test_predicted_poses_are_the_paths_poses_bit_for_bit() -> None:
    rng = np.random.default_rng(11)
    signed_zero = Path(np.array([[-0.0, -0.0], [0.0, -5.0], [-0.0, -10.0], [3.0, -12.0]]))
    paths = [*grid_paths(blocks=1)[:8], *_wiggly_paths(rng, 6), signed_zero]
    agents = [
        Agent(f"a{k}", paths[k % len(paths)], s=float(rng.uniform(-5, 60)), speed=float(v))
        for k, v in enumerate(rng.uniform(0.0, 15.0, 40))
    ]
    times = ShadowingConfig().times
    for arclength in (None, rng.uniform(-20.0, 200.0, (len(agents), len(times)))):
        arc, xy, direction = predict_poses(agents, times, arclength)
        for k, agent in enumerate(agents):
            position, heading = agent.path.pose(arc[k])
            assert _bits(xy[k].tolist()) == _bits(position.tolist())
            assert _bits(direction[k].tolist()) == _bits(heading.tolist())


def test_path_registry_rows_hold_each_paths_arrays_and_survive_pickling() -> None:
    from rs_gym.path import _REGISTRY

    path = Path([[0.0, 0.0], [3.0, 4.0], [3.0, 9.0]])
    row = path_rows(path)
    assert path_rows(path) == row
    points = _REGISTRY.points[row : row + 3]
    np.testing.assert_array_equal(np.c_[points.real, points.imag], path.points)
    np.testing.assert_array_equal(_REGISTRY.stations[row : row + 3], path.stations)
    copy_ = pickle.loads(pickle.dumps(path))  # its rows are not trusted: it registers anew
    other = path_rows(copy_)
    np.testing.assert_array_equal(_REGISTRY.stations[other : other + 3], path.stations)


@pytest.mark.parametrize("blocks, spacing", [(1, 60.0), (3, 80.0)])
def test_small_scene_pairs_match_the_strtree(
    blocks: int, spacing: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = np.random.default_rng(2)
    paths = grid_paths(blocks=blocks, spacing=spacing)
    config = ShadowingConfig()
    for n in (2, 3, 5, 8, 12, 30):
        for _ in range(10):
            ego, others = random_scene(n, rng, paths=paths)
            agents = (ego, *others)
            _, xy, _ = predict_poses(agents, config.times)
            size = np.array([[a.length, a.width] for a in agents])
            radius = half_diagonal(size[:, 0], size[:, 1])
            small = _candidate_pairs(xy, radius, config.d_thr)
            monkeypatch.setattr("rs_gym.encounter._TINY_SCENE", 0)
            numpy_pairs = _candidate_pairs(xy, radius, config.d_thr)
            monkeypatch.setattr("rs_gym.encounter._SMALL_SCENE", 0)
            tree = _candidate_pairs(xy, radius, config.d_thr)
            monkeypatch.undo()
            for got in (small, numpy_pairs):
                assert np.array_equal(got[0], tree[0]) and np.array_equal(got[1], tree[1])


def test_chunked_near_entries_equal_the_direct_centre_test(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(12)
    for n_times in (81, 41, 100, 9, 10, 3):
        z = np.cumsum(
            (rng.uniform(-1, 1, (40, n_times)) + 1j * rng.uniform(-1, 1, (40, n_times))), axis=1
        )
        z += rng.uniform(0, 60, (40, 1)) + 1j * rng.uniform(0, 60, (40, 1))
        radius = rng.uniform(1.0, 6.0, 40)
        pi, pj = np.triu_indices(40, 1)
        monkeypatch.setattr("rs_gym.encounter._CHUNKED", 10**9)
        direct = _near_entries(z, radius, pi, pj, 1.0)
        monkeypatch.setattr("rs_gym.encounter._CHUNKED", -1)
        chunked = _near_entries(z, radius, pi, pj, 1.0)
        monkeypatch.undo()
        assert len(direct[0]) > 0
        assert np.array_equal(direct[0], chunked[0]) and np.array_equal(direct[1], chunked[1])


@pytest.mark.usefixtures("kernels")
def test_encounters_equal_the_exhaustive_pairwise_model_in_crowds() -> None:
    rng = np.random.default_rng(3)
    for n in (6, 30):  # the direct and the chunked entry culls
        config = ShadowingConfig()
        for _ in range(8):
            ego, others = random_scene(n, rng, paths=_GRIDS[0])
            agents = (ego, *others)
            assert collision_encounters(agents, config) == _exhaustive_encounters(agents, config)


def test_entry_distances_measure_the_rest_when_an_overlap_is_not_confirmed() -> None:
    rows = np.array([0, 0, 0, 0])
    cols = np.array([1, 2, 3, 4])
    bound = np.array([0.5, -1.0, -1.0, 0.2])  # entry 2 looks like an overlap...
    true = np.array([0.5, 1e-17, 0.0, 0.3])  # ...but shapely measures a hair above 0 there
    asked = []

    def distances(mask: np.ndarray) -> np.ndarray:
        asked.append(cols[mask].tolist())
        return true[mask]

    dist = _entry_distances(1, 6, rows, cols, bound, distances)
    assert asked == [[1, 2], [3, 4]]
    assert int(np.argmin(dist[0])) == 3 and dist[0, 3] == 0.0

    asked.clear()
    true[1] = 0.0  # confirmed: the later entries are not needed
    dist = _entry_distances(1, 6, rows, cols, bound, distances)
    assert asked == [[1, 2]]
    assert int(np.argmin(dist[0])) == 2

    asked.clear()  # within: entries too far to be the TCE of a DCE of 0 are not measured
    dist = _entry_distances(1, 6, rows, cols, bound, distances, within=1e-6)
    assert asked == [[2]] and int(np.argmin(dist[0])) == 2

    asked.clear()  # proven: a zero elsewhere is certain, the first overlap is the TCE
    dist = _entry_distances(1, 6, rows, cols, bound, distances, 1e-6, np.array([True]))
    assert asked == [] and dist[0, 2] == 0.0 and int(np.argmin(dist[0])) == 2


def test_batched_curve_footprints_equal_the_per_agent_ones() -> None:
    rng = np.random.default_rng(4)
    paths = grid_paths(blocks=1, spacing=60.0)
    for margin in (0.0, 0.7):
        ego, others = random_scene(8, rng, paths=paths)
        agents = (ego, *others)
        lo = np.array([a.s for a in agents])
        hi = lo + rng.uniform(0.0, 60.0, len(agents))
        batch = swept_footprints_batch(agents, lo, hi, margin)
        for agent, low, high, got in zip(agents, lo, hi, batch, strict=True):
            expected = swept_footprints(agent, float(low), float(high), margin)
            assert len(got) == len(expected)
            assert all(
                shapely.equals_exact(a, b, tolerance=0.0)
                for a, b in zip(got, expected, strict=True)
            )


def test_bulk_footprint_polygons_equal_shapely_polygons() -> None:
    rng = np.random.default_rng(5)
    xy = rng.uniform(-50.0, 50.0, (3, 40, 2))
    direction = rng.normal(size=(3, 40, 2))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    polygons = footprint_polygons(xy, direction, 12.0, 2.5)
    expected = shapely.polygons(footprint_corners(xy, direction, 12.0, 2.5))
    assert polygons.shape == (3, 40)
    assert all(
        shapely.equals_exact(a, b, tolerance=0.0)
        for a, b in zip(polygons.ravel(), expected.ravel(), strict=True)
    )


def test_footprint_corners_are_the_plain_formula_bit_for_bit() -> None:
    rng = np.random.default_rng(13)
    xy = rng.normal(size=(5, 7, 2)) * 100.0
    direction = rng.normal(size=(5, 7, 2))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    length, width = rng.uniform(1, 12, (5, 7)), rng.uniform(1, 3, (5, 7))
    fwd = direction * (0.5 * length)[..., None]
    left = np.stack([-direction[..., 1], direction[..., 0]], axis=-1) * (0.5 * width)[..., None]
    expected = np.stack([xy - fwd - left, xy + fwd - left, xy + fwd + left, xy - fwd + left], -2)
    assert _bits(footprint_corners(xy, direction, length, width).tolist()) == _bits(
        expected.tolist()
    )


def test_parts_distance_equals_the_distance_between_collections() -> None:
    rng = np.random.default_rng(6)
    for _ in range(50):
        centres = rng.uniform(-15.0, 15.0, (12, 2))
        direction = rng.normal(size=(12, 2))
        direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
        pieces = tuple(footprint_polygons(centres, direction, 4.5, 1.8))
        band, curve = pieces[:1], pieces[1:]
        expected = shapely.distance(
            shapely.geometrycollections(list(band)), shapely.geometrycollections(list(curve))
        )
        assert _parts_distance(band, curve) == expected
        assert _parts_distance(curve, band) == expected
        assert _parts_distance(curve[:5], curve[5:]) == shapely.distance(
            shapely.geometrycollections(list(curve[:5])),
            shapely.geometrycollections(list(curve[5:])),
        )


@pytest.mark.parametrize("room", [3, 20, 60])
@pytest.mark.usefixtures("kernels")
def test_a_registry_restart_within_one_call_changes_no_pose_nor_result(
    monkeypatch: pytest.MonkeyPatch, room: int
) -> None:
    # A registry that fills up while one computation collects its paths' rows starts a new
    # generation; the rows collected before it must not be used with the new tables
    # (regression: predict_poses gathered other paths' vertices then).
    import rs_gym.path

    rng = np.random.default_rng(5)
    paths = [*grid_paths(blocks=1)[:6], *_wiggly_paths(rng, 6)]
    agents = [
        Agent(f"a{k}", paths[k % len(paths)], s=float(rng.uniform(0, 40)), speed=float(v))
        for k, v in enumerate(rng.uniform(2.0, 12.0, 12))
    ]
    times = ShadowingConfig().times
    reference = risk_shadowing(agents[0], agents[1:])
    total = sum(len(p.points) for p in paths)
    limit = 2 * total
    monkeypatch.setattr(rs_gym.path, "_REGISTRY_LIMIT", limit)

    def nearly_full() -> None:  # a fresh generation with ``room`` rows left
        rs_gym.path._REGISTRY.restart()
        filler = Path(np.c_[np.arange(limit - room, dtype=float), np.zeros(limit - room)])
        path_rows(filler)

    nearly_full()
    _, xy, direction = predict_poses(agents, times)
    for k, agent in enumerate(agents):
        position, heading = agent.path.pose(agent.s + agent.speed * times)
        assert _bits(xy[k].tolist()) == _bits(position.tolist())
        assert _bits(direction[k].tolist()) == _bits(heading.tolist())
    nearly_full()
    again = risk_shadowing(agents[0], agents[1:])
    assert again.filtered == reference.filtered
    assert again.reachability == reference.reachability
    assert dict(again.distances) == dict(reference.distances)
    assert again.collision_points == reference.collision_points


def test_paths_beyond_the_registry_limit_raise(monkeypatch: pytest.MonkeyPatch) -> None:
    import rs_gym.path
    from rs_gym.path import registry_rows

    paths = [Path(np.c_[np.arange(30.0) + k, np.zeros(30)]) for k in range(3)]
    monkeypatch.setattr(rs_gym.path, "_REGISTRY_LIMIT", 50)
    with pytest.raises(RuntimeError, match="more than 50 vertices"):
        registry_rows(paths)
