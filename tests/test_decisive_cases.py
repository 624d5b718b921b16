"""Suite episodes that issue 30's change (``PlannerConfig.braking_stops``) made fail, kept as tests.

Each is a strict xfail naming the issue: when the method stops failing one, the xfail turns
into a failure and the figures of ``docs/results.md`` need re-measuring.
"""

from __future__ import annotations

import pytest

from policies.evaluation.audit import false_filters
from policies.evaluation.rollout import EpisodeSpec, run_episode

COLLISIONS = {
    ("dense", "straight", 7017, "risk-maps-shadowing"): (
        "issue 30: dense straight 7017 (medium flow, a seed not used in development), both"
        " default systems: e10, turning left from the east, brakes toward its hold line"
        " (-1.3 to -1.9 m/s^2, a stand within the horizon), the ego takes it for a stop and"
        " enters; e10 eases its braking and goes on (5.3 m/s), the ego brakes hard and stops"
        " inside the intersection (110-113 m), where e13 hits it at 16.6 s"
    ),
    ("dense", "straight", 7017, "risk-maps"): "issue 30: as risk-maps-shadowing (18.4 s)",
}

FALSE_FILTERS = {
    ("intersection", "turning", 1027): (
        "issue 30: strict turning seed 1027 (default shadowing): the car, shadowed by the"
        " slowly turning truck at 5.7 s, comes within 0.85 m of the ego at 13.4 s (1 entry);"
        " the same pattern as the filter speed-up's remaining case, met again because the"
        " ego's way through the scene changed"
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize(
    ("env", "scenario", "seed", "policy"),
    [
        pytest.param(*key, marks=pytest.mark.xfail(strict=True, reason=reason))
        for key, reason in COLLISIONS.items()
    ],
)
def test_the_default_system_does_not_collide_in_the_episode(
    env: str, scenario: str, seed: int, policy: str
) -> None:
    record = run_episode(EpisodeSpec(env, scenario, policy, seed, randomize=True))
    assert not record.collided


@pytest.mark.slow
@pytest.mark.parametrize(
    ("env", "scenario", "seed"),
    [
        pytest.param(*key, marks=pytest.mark.xfail(strict=True, reason=reason))
        for key, reason in FALSE_FILTERS.items()
    ],
)
def test_the_default_filter_has_no_false_filter_in_the_episode(
    env: str, scenario: str, seed: int
) -> None:
    spec = EpisodeSpec(env, scenario, "risk-maps-shadowing", seed, randomize=True)
    assert false_filters(run_episode(spec)) == []
