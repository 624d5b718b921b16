"""Suite episodes with false filters of the default shadowing system, kept as tests (README).

A false filter (:mod:`policies.evaluation.audit`) is an agent the planner did not see that
came within ``d_thr`` of the ego within the filter's horizon. The issue's target is none in
every suite. ``FIXED`` are the episodes that decided a change of the default filter and must
stay clean; ``FAILURES`` are the ones the method still fails, as strict xfails: when the
method stops failing one, the xfail turns into a failure and the README's audit figures need
re-measuring.
"""

from __future__ import annotations

import pytest

from policies.evaluation.audit import FalseFilter, false_filters
from policies.evaluation.rollout import EpisodeSpec, run_episode

FIXED = {
    ("dense", "right", 1063): (
        "a car (w23) waits at its hold line with a free way ahead, beside the standing ego;"
        " neither queued nor moving, it had only the standing hypothesis and was out of reach"
        " until it pulled away and passed within 0.88 m; the filter's pull-away for every"
        " standing agent (PipelineConfig.filter_pull_away) keeps it"
    ),
}

FAILURES = {
    ("dense", "left", 5005): (
        "w21 brakes hard (-3 m/s^2) behind the truck n18 and is filtered while the ego stands"
        " at its stop line; the ego then follows n18 into the exit lane, ahead of w21, which"
        " pulls away and closes to 0.90 m behind the ego (seen by then): the filter's ego"
        " area ends at the ego's own first collision point, with n18, which the ego resolves by"
        " waiting for it (28 entries)"
    ),
}


def _false_filters(env: str, scenario: str, seed: int) -> list[FalseFilter]:
    record = run_episode(EpisodeSpec(env, scenario, "risk-maps-shadowing", seed, randomize=True))
    return false_filters(record)


@pytest.mark.parametrize(("env", "scenario", "seed"), list(FIXED))
def test_the_episode_that_changed_the_filter_has_no_false_filter(
    env: str, scenario: str, seed: int
) -> None:
    assert _false_filters(env, scenario, seed) == []


@pytest.mark.parametrize(
    ("env", "scenario", "seed"),
    [
        pytest.param(*key, marks=pytest.mark.xfail(strict=True, reason=reason))
        for key, reason in FAILURES.items()
    ],
)
def test_the_default_filter_has_no_false_filter_in_the_episode(
    env: str, scenario: str, seed: int
) -> None:
    assert _false_filters(env, scenario, seed) == []


@pytest.mark.xfail(
    strict=True,
    reason=(
        "issue 30: since the default planner predicts a car seen braking to a stop to stop"
        " (PlannerConfig.braking_stops, 6ac148e) the episode runs otherwise: the car is"
        " filtered at 5.7 s and comes within 1 m of the ego's real body too (before, at 6.2 s,"
        " only of its rectangle: 0.88 m, the body 1.06 m away)"
    ),
)
def test_turning_1027_has_no_false_filter_on_the_real_bodies() -> None:
    # A false filter of the default shadowing system, kept as a case (strict turning 1027).
    record = run_episode(
        EpisodeSpec("intersection", "turning", "risk-maps-shadowing", 1027, randomize=True)
    )
    assert false_filters(record) == []
