"""Known failures of the default system in dense traffic, kept as tests (README, Dense traffic).

In the 804-episode dense suite (``evaluate.py --envs dense --randomize --episodes 67 --seed
1000``) the default system with its filter collided in two left-turn episodes where the same
planner without the filter did not. Both are strict xfails: when the method stops failing
them, the xfail turns into a failure and the README's figures need re-measuring.
"""

from __future__ import annotations

import pytest

from policies.evaluation.audit import false_filters
from policies.evaluation.rollout import EpisodeSpec, run_episode

SHADOW_ONLY_COLLISIONS = [("left", 1049), ("left", 1053)]


@pytest.mark.parametrize("route, seed", SHADOW_ONLY_COLLISIONS)
def test_the_default_baseline_survives_the_dense_episode(route: str, seed: int) -> None:
    record = run_episode(EpisodeSpec("dense", route, "risk-maps", seed, randomize=True))
    assert not record.metrics().collided


FAILURES = {
    1049: "a false filter: w16, shadowed (its area ends at its collision point with the ego, "
    "past the ego's own area), comes within 0.92 m of the ego 8 s later; the ego collides",
    1053: "no false filter is counted in this episode, yet the shadowing ego collides and "
    "its baseline does not; the mechanism is not analysed yet",
}


@pytest.mark.parametrize(
    "route, seed",
    [
        pytest.param(route, seed, marks=pytest.mark.xfail(strict=True, reason=FAILURES[seed]))
        for route, seed in SHADOW_ONLY_COLLISIONS
    ],
)
def test_the_default_shadowing_ego_survives_the_dense_episode(route: str, seed: int) -> None:
    record = run_episode(EpisodeSpec("dense", route, "risk-maps-shadowing", seed, randomize=True))
    assert not record.metrics().collided, f"collided; false filters: {len(false_filters(record))}"
