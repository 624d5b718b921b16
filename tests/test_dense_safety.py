"""Dense-traffic episodes that decided a change of the default system, kept as tests (README).

In the 804-episode dense suite (``evaluate.py --envs dense --randomize --episodes 67 --seed
1000``) the default system of the previous round collided on left turns, both with its filter
(1049, 1052, 1053) and without (1052). In each traced case a car that had waited at its hold
line had just started to move (about 1 m/s, 2 m/s^2) and was predicted at constant speed, so
it was out of reach (1052) or harmless to the planner, and the ego turned in front of it. The
behaviour model's kept acceleration (``BehaviourModel.keep_acceleration``, on by default)
removed those collisions; these tests keep them removed.

What the kept acceleration did not fix is a strict xfail (``FAILURES``): when the method stops
failing it, the xfail turns into a failure and the README's figures need re-measuring. The
planner's opt-in terminal standing risk (``PlannerConfig(terminal_horizon=8.0)``) removes the
baseline's left 1018 but adds left 1011 and costs goals, so it is off by default
(:mod:`rs_gym.planner`). With the opt-in stretch along the path too
(``stretch_along_path=True``), left 1018 and 1011 pass but left 1053 collides (``OPT_IN``).
"""

from __future__ import annotations

import dataclasses

import pytest

from policies.evaluation.audit import false_filters
from policies.evaluation.rollout import EpisodeSpec, make_env, run_episode
from policies.risk_maps import RiskMapsPolicy
from rs_gym.pipeline import PipelineConfig

# whole dense episodes of the hand-written agent, 20-45 s each: run by .ci/run (-m slow)
pytestmark = pytest.mark.slow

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
        "the baseline waits at its stop line (99.4-99.8 m from 14 s on), 0.2-0.3 m from the"
        " swept path of a 12 m truck (w22) that turns left from the west into the lane beside"
        " the ego's; the truck enters the map at 23.8 s, 111 m away (15 s, beyond the 8 s"
        " horizon: no agent-based check can foresee it), the ego creeps to 101.4 m and the"
        " truck hits it at 39.4 s. The opt-in terminal standing risk"
        " (PlannerConfig(terminal_horizon=8.0)) makes it wait at 96.7 m and the truck passes"
        " 0.32 m away, but it adds a collision in left 1011 and costs goals, so it is off"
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


#: The planner's two opt-in changes together (``rs_gym.planner``): the terminal standing risk
#: and the speed-uncertainty stretch along the other agents' paths.
OPT_IN = {"terminal_horizon": 8.0, "stretch_along_path": True}


def _opt_in_episode(route: str, seed: int, shadowing: bool) -> bool:
    """Whether the default system with ``OPT_IN`` collides in the dense episode."""
    spec = EpisodeSpec("dense", route, "risk-maps-opt-in", seed, randomize=True)
    env = make_env(spec)
    base = PipelineConfig.default(shadowing)
    config = dataclasses.replace(base, planner=dataclasses.replace(base.planner, **OPT_IN))
    record = run_episode(spec, policy=RiskMapsPolicy(env, shadowing, config), env=env)
    return record.metrics().collided


def test_the_opt_in_planner_waits_outside_the_late_truck_s_way() -> None:
    """Left 1018 (the baseline's strict xfail above): with both opt-in changes it passes."""
    assert not _opt_in_episode("left", 1018, shadowing=False)


def test_the_opt_in_planner_survives_left_1053() -> None:
    # A strict xfail until this round (the ego crept past its stop line into a gap, aborted
    # and stopped at 102.7 m in the way of a truck that hit it at 21.8 s); it passes since
    # the ego's body margin and the planner's braking_stops (issue 30).
    assert not _opt_in_episode("left", 1053, shadowing=False)
