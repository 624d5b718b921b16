"""Dense-traffic episodes that decided a change of the default system, kept as tests (README).

In the 804-episode dense suite (``evaluate.py --envs dense --randomize --episodes 67 --seed
1000``) the default system of the previous round collided on left turns, both with its filter
(1049, 1052, 1053) and without (1052). In each traced case a car that had waited at its hold
line had just started to move (about 1 m/s, 2 m/s^2) and was predicted at constant speed, so
it was out of reach (1052) or harmless to the planner, and the ego turned in front of it. The
behaviour model's kept acceleration (``BehaviourModel.keep_acceleration``, on by default)
removed those collisions; these tests keep them removed.

What the kept acceleration did not fix is a strict xfail: when the method stops failing it,
the xfail turns into a failure and the README's figures need re-measuring.
"""

from __future__ import annotations

import pytest

from policies.evaluation.audit import false_filters
from policies.evaluation.rollout import EpisodeSpec, run_episode

FIXED = [
    ("left", 1049, "risk-maps-shadowing"),
    ("left", 1052, "risk-maps"),
    ("left", 1052, "risk-maps-shadowing"),
    ("left", 1053, "risk-maps-shadowing"),
]


@pytest.mark.parametrize(("route", "seed", "policy"), FIXED)
def test_a_car_pulling_away_from_its_hold_line_no_longer_hits_the_ego(
    route: str, seed: int, policy: str
) -> None:
    record = run_episode(EpisodeSpec("dense", route, policy, seed, randomize=True))
    assert not record.metrics().collided, f"collided; false filters: {len(false_filters(record))}"


FAILURES = {
    ("left", 1018, "risk-maps"): (
        "the baseline creeps 1.3 m into the intersection at 24 s, stops inside the lane of a car"
        " still 90 m away (beyond the 8 s horizon) and stands there; when that car comes into"
        " the horizon every way out crosses the oncoming stream, and the car, which does not"
        " yield to the ego, hits it at 39.4 s. A plan that stops inside another agent's way"
        " is judged only within the horizon, not for the time it will stand there"
    ),
}


@pytest.mark.parametrize(
    ("route", "seed", "policy"),
    [
        pytest.param(*key, marks=pytest.mark.xfail(strict=True, reason=reason))
        for key, reason in FAILURES.items()
    ],
)
def test_the_default_system_survives_the_dense_episode(route: str, seed: int, policy: str) -> None:
    record = run_episode(EpisodeSpec("dense", route, policy, seed, randomize=True))
    assert not record.metrics().collided
