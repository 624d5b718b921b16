"""The compiled kernels (rs_gym._kernels) change no result of the filter, and can be turned off.

``tests/test_fast_paths.py`` checks both paths against the exhaustive shapely computation; here
the compiled path is compared with the numpy path directly, bit for bit and field by field, on
scenes from 2 to 100 agents (the direct and the chunked culls of the numpy path), with the
behaviour model's hypotheses, and where an overlap is not confirmed by shapely.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

import rs_gym
import rs_gym.encounter
from rs_gym import ShadowingConfig, _kernels, risk_shadowing
from rs_gym.behaviour import BehaviourModel
from rs_gym.examples import grid_paths, random_scene
from rs_gym.footprint import rectangle_gaps, separation_gaps

pytestmark = pytest.mark.skipif(not _kernels.ENABLED, reason="no compiled kernels (numba)")

_CONFIGS = (
    ShadowingConfig(),
    ShadowingConfig(rear_end="both"),
    ShadowingConfig(margin=0.5, d_thr=1.0),
    ShadowingConfig(behaviour=BehaviourModel(pull_away=2.0, keep_acceleration=True)),
    ShadowingConfig(expiring_shadows=True, horizon=12.0),
)
_GRIDS = (
    grid_paths(blocks=1, spacing=40.0),
    grid_paths(blocks=1, spacing=60.0),
    grid_paths(blocks=3, spacing=80.0),
)


def _fields(result: rs_gym.ShadowingResult) -> bytes:
    """Every field of a result, lazy ones built, as bytes (floats compared bit for bit)."""
    return pickle.dumps(
        (
            result.filtered,
            result.relevant,
            result.reachability,
            dict(result.collision_points),
            result.blocked_by,
            dict(result.distances),
            result.cleared,
            dict(result.reason),
        )
    )


def _both(ego: rs_gym.Agent, others: list[rs_gym.Agent], config: ShadowingConfig) -> list[bytes]:
    found = []
    for enabled in (True, False):
        _kernels.ENABLED = enabled
        try:
            found.append(_fields(risk_shadowing(ego, others, config)))
        finally:
            _kernels.ENABLED = True
    return found


@pytest.mark.parametrize("n", [2, 3, 6, 10, 30, 100])
def test_the_compiled_filter_equals_the_numpy_filter_bit_for_bit(n: int) -> None:
    rng = np.random.default_rng(n)
    for k in range(40 if n <= 10 else 6):
        ego, others = random_scene(n, rng, paths=_GRIDS[k % len(_GRIDS)])
        compiled, plain = _both(ego, others, _CONFIGS[k % len(_CONFIGS)])
        assert compiled == plain, (n, k)


def test_an_unconfirmed_overlap_is_measured_the_same_on_both_paths(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # A shapely distance that is not 0.0 where the footprints surely overlap has never been
    # seen; pretend it happens at every such entry, so both paths take their rare branch.
    measure = rs_gym.encounter._footprint_distances

    def unconfirmed(*args: np.ndarray) -> np.ndarray:
        return measure(*args) + 1e-12

    fill = _kernels.fill_distances
    taken = []

    def recording(*args: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dist, flags = fill(*args)
        taken.append(bool(flags.any()))
        return dist, flags

    monkeypatch.setattr(rs_gym.encounter, "_footprint_distances", unconfirmed)
    monkeypatch.setattr(_kernels, "fill_distances", recording)
    rng = np.random.default_rng(7)
    for k in range(60):
        ego, others = random_scene(4, rng, paths=_GRIDS[0])
        compiled, plain = _both(ego, others, ShadowingConfig())
        assert compiled == plain, k
    assert sum(taken) > 5  # the compiled path measured the rest of unconfirmed pairs


def test_the_kernels_closed_form_gaps_are_numpys_to_a_few_ulps() -> None:
    # The kernels decide with the rounding allowance 1e-9 * (1 + largest coordinate); their
    # closed-form values must be far closer than that to numpy's.
    rng = np.random.default_rng(0)
    m = 2000
    za = rng.uniform(-50, 50, m) + 1j * rng.uniform(-50, 50, m)
    zb = za + rng.uniform(-8, 8, m) + 1j * rng.uniform(-8, 8, m)
    ua, ub = np.exp(1j * rng.uniform(-np.pi, np.pi, m)), np.exp(1j * rng.uniform(-np.pi, np.pi, m))
    la, wa, lb, wb = (rng.uniform(0.5, 6.0, m) for _ in range(4))
    from rs_gym import _kernels_numba

    for numpy_form, kernel in (
        (separation_gaps, _kernels_numba._separation_gap),
        (rectangle_gaps, _kernels_numba._rectangle_gap),
    ):
        expected = numpy_form(za, ua, la, wa, zb, ub, lb, wb)
        got = np.array([kernel(*args) for args in zip(za, ua, la, wa, zb, ub, lb, wb, strict=True)])
        assert np.max(np.abs(got - expected)) < 1e-13


def test_rs_gym_numba_0_turns_the_kernels_off() -> None:
    code = "import rs_gym._kernels as k; print(k.ENABLED)"
    env = {**os.environ, "RS_GYM_NUMBA": "0"}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "False"


def test_two_first_points_at_the_same_place_and_time_are_ranked_by_id_on_both_paths() -> None:
    # A mirror-symmetric crossing: the ego meets "west" and "east" at the same arc length and
    # time, so the other's id decides which one ends its area ("east" < "west").
    north = rs_gym.Path([[0.0, -40.0], [0.0, 60.0]])
    ego = rs_gym.Agent("ego", north, s=20.0, speed=10.0)
    west = rs_gym.Agent("west", rs_gym.Path([[-60.0, 0.0], [60.0, 0.0]]), s=40.0, speed=10.0)
    east = rs_gym.Agent("east", rs_gym.Path([[60.0, 0.0], [-60.0, 0.0]]), s=40.0, speed=10.0)
    ties = []
    first = _kernels.first_points

    def recording(*args: object) -> tuple[np.ndarray, np.ndarray, bool]:
        found = first(*args)
        ties.append(found[2])
        return found

    for others in ([west, east], [east, west]):
        _kernels.first_points = recording
        try:
            compiled, plain = _both(ego, others, ShadowingConfig())
        finally:
            _kernels.first_points = first
        assert compiled == plain
        assert risk_shadowing(ego, others).blocked_by["ego"] == "east"
    assert any(ties)
