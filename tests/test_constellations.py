"""The built-in intersection scenes show the paper's constellations (Fig. 1, 5, 6).

In every scene, from its nominal start (seed 0), with both presets' policies (the default
system and the paper's, ``PipelineConfig.paper``) where a test is parametrized over
``preset``, else the default: the fast car is held up by the truck (filtered, reason
``"shadowed"``, its area ended by the truck's collision point) while the truck, which moves
toward the ego's way, stays ``"relevant"``: a group interaction, not a reach filter. The
risk-shadowing ego plans with the truck and keeps its speed; the baseline, which also sees
the car at its current speed, changes its behaviour.
"""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest

from policies.evaluation.records import EpisodeRecord
from policies.evaluation.rollout import EpisodeSpec, run_episode
from rs_gym import risk_shadowing
from rs_gym.pipeline import PipelineConfig

BASELINE, SHADOWING = "risk-maps", "risk-maps-shadowing"
PAPER_BASELINE, PAPER_SHADOWING = "risk-maps-paper", "risk-maps-shadowing-paper"
SCENES = ["truck_obstruction", "crossing", "following", "turning"]
FIG6 = ["crossing", "following", "turning"]
LEFT_TURN_RADIUS = 13.0  # [m] envs.road
CURVE_LIMIT = 3.0  # [m/s^2] PlannerConfig.lateral_acceleration_max


@functools.cache
def episode(scenario: str, policy: str) -> EpisodeRecord:
    return run_episode(EpisodeSpec("intersection", scenario, policy, 0))


def _reasons(record: EpisodeRecord, agent: str) -> list[tuple[float, str, str | None]]:
    """(time, reason, blocked_by) of ``agent`` at every decision of a filtering policy."""
    return [
        (step.time, step.result.reason[agent], step.result.blocked_by[agent])
        for step in record.steps
        if step.result is not None
    ]


def _first_change(timeline: list[tuple[float, str, str | None]], state: tuple) -> float:
    """Time of the first step whose (reason, blocked_by) differs from ``state`` (inf: never)."""
    for time, reason, blocker in timeline:
        if (reason, blocker)[: len(state)] != state:
            return time
    return np.inf


# (shadowing, baseline) policy of each preset: the default system and the paper's.
PRESETS = {"default": (SHADOWING, BASELINE), "paper": (PAPER_SHADOWING, PAPER_BASELINE)}


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("scenario", SCENES)
def test_at_the_first_decision_the_truck_shadows_the_car_and_is_relevant(
    scenario: str, preset: str
) -> None:
    result = episode(scenario, PRESETS[preset][0]).steps[0].result
    assert result is not None
    assert result.reason["car"] == "shadowed", result.explain("car")
    assert result.blocked_by["car"] == "truck", result.explain("car")
    assert result.reason["truck"] == "relevant", result.explain("truck")


@pytest.mark.parametrize("scenario", SCENES)
def test_the_literal_rear_end_rule_shadows_the_truck_behind_which_the_car_waits(
    scenario: str,
) -> None:
    # Why the paper preset takes rear_end="follower" (PipelineConfig.paper, issue 31): under
    # the paper's literal rule the leader of a rear end gets the collision point too, so the
    # truck's area ends where the car would hit its back and the truck, which moves toward
    # the ego's way, is "shadowed" by the car: the paper says "the truck is thus considered".
    env = gym.make("rs_gym/intersection-v0", config={"scenario": scenario})
    env.reset(seed=0)
    ego, others = env.unwrapped.agents()
    paper = PipelineConfig.paper()
    literal = PipelineConfig.paper(rear_end="both")
    assert literal.filter is not None and paper.filter is not None
    kept = risk_shadowing(ego, others, paper.filter)
    cut = risk_shadowing(ego, others, literal.filter)
    assert (kept.reason["truck"], cut.reason["truck"]) == ("relevant", "shadowed")
    assert cut.blocked_by["truck"] == "car"
    assert cut.reachability["truck"][1] < kept.reachability["truck"][1]
    assert cut.reason["car"] == kept.reason["car"] == "shadowed"


@pytest.mark.parametrize("scenario", SCENES)
def test_the_car_stays_shadowed_by_the_truck_until_the_ego_is_out_of_its_reach(
    scenario: str,
) -> None:
    # Measured (seed 0): shadowed by the truck until 4.3 s (truck_obstruction, crossing),
    # 7.3 s (following; 5.6 s before the filter's speed-up, whose hypothesis of the car the
    # truck still holds up), 5.4 s (turning); from then on out of reach (the ego has passed
    # the car's way). The car is never relevant: the paper's "filtered out until around 5 s"
    # is our "shadowed until 4.3 s, then out of reach".
    timeline = _reasons(episode(scenario, SHADOWING), "car")
    shadowed_until = _first_change(timeline, ("shadowed", "truck"))
    assert shadowed_until >= 4.0
    assert all(reason != "relevant" for _, reason, _ in timeline)
    after = [reason for time, reason, _ in timeline if time >= shadowed_until]
    assert set(after) <= {"out_of_reach"}


@pytest.mark.parametrize("scenario", SCENES)
def test_the_truck_is_relevant_while_it_moves_toward_the_ego(scenario: str) -> None:
    # Measured (seed 0): relevant at every decision until 3.7 s (truck_obstruction), 4.2 s
    # (crossing), 4.9 s (following), the whole episode (turning); the ego has passed its way
    # by then.
    timeline = _reasons(episode(scenario, SHADOWING), "truck")
    assert _first_change(timeline, ("relevant",)) >= 3.5


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("scenario", SCENES)
def test_with_shadowing_the_ego_keeps_its_speed(scenario: str, preset: str) -> None:
    record = episode(scenario, PRESETS[preset][0])
    assert record.goal_reached and not record.collided
    assert np.max(np.abs(record.series("acceleration"))) <= 0.1


def test_the_turning_ego_drives_a_speed_the_curve_allows() -> None:
    speed = episode("turning", SHADOWING).series("speed")
    assert np.max(speed) ** 2 / LEFT_TURN_RADIUS <= CURVE_LIMIT


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("scenario", SCENES)
def test_the_baseline_changes_its_behaviour_and_still_arrives(scenario: str, preset: str) -> None:
    record = episode(scenario, PRESETS[preset][1])
    assert record.goal_reached and not record.collided
    assert np.max(np.abs(record.series("acceleration"))) >= 1.0
