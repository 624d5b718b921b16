"""The fast paths of risk shadowing give exactly what the plain computations give."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from rs_gym import Path, ShadowingConfig
from rs_gym.encounter import (
    _candidate_pairs,
    _entry_distances,
    closest_encounter,
    collision_encounters,
)
from rs_gym.examples import grid_paths, random_scene
from rs_gym.footprint import (
    footprint_corners,
    footprint_polygons,
    half_diagonal,
    swept_footprints,
    swept_footprints_batch,
)
from rs_gym.prediction import predict_poses
from rs_gym.shadowing import _parts_distance


def _same_geometries(first: np.ndarray, second: np.ndarray) -> bool:
    return len(first) == len(second) and all(
        shapely.equals_exact(a, b, tolerance=0.0) for a, b in zip(first, second, strict=True)
    )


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


@pytest.mark.parametrize("blocks, spacing", [(1, 60.0), (3, 80.0)])
def test_small_scene_pairs_match_the_strtree(
    blocks: int, spacing: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = np.random.default_rng(2)
    paths = grid_paths(blocks=blocks, spacing=spacing)
    config = ShadowingConfig()
    for n in (2, 3, 5, 8, 12):
        for _ in range(10):
            ego, others = random_scene(n, rng, paths=paths)
            agents = (ego, *others)
            _, xy, _ = predict_poses(agents, config.times)
            size = np.array([[a.length, a.width] for a in agents])
            radius = half_diagonal(size[:, 0], size[:, 1])
            small = _candidate_pairs(xy, radius, config.d_thr)
            monkeypatch.setattr("rs_gym.encounter._SMALL_SCENE", 0)
            tree = _candidate_pairs(xy, radius, config.d_thr)
            monkeypatch.undo()
            assert np.array_equal(small[0], tree[0]) and np.array_equal(small[1], tree[1])


def test_encounters_equal_the_exhaustive_pairwise_model_exactly() -> None:
    rng = np.random.default_rng(3)
    paths = grid_paths(blocks=1, spacing=40.0)  # crowded: many overlaps
    config = ShadowingConfig()
    for _ in range(30):
        ego, others = random_scene(6, rng, paths=paths)
        agents = (ego, *others)
        expected = [
            enc
            for i, a in enumerate(agents)
            for b in agents[i + 1 :]
            if (enc := closest_encounter(a, b, config)).collision
        ]
        assert collision_encounters(agents, config) == expected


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
            assert _same_geometries(got, expected)


def test_bulk_footprint_polygons_equal_shapely_polygons() -> None:
    rng = np.random.default_rng(5)
    xy = rng.uniform(-50.0, 50.0, (3, 40, 2))
    direction = rng.normal(size=(3, 40, 2))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    polygons = footprint_polygons(xy, direction, 12.0, 2.5)
    expected = shapely.polygons(footprint_corners(xy, direction, 12.0, 2.5))
    assert polygons.shape == (3, 40)
    assert _same_geometries(polygons.ravel(), expected.ravel())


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
