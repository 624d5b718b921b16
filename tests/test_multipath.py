"""Risk shadowing over several path hypotheses per agent (the paper's named limitation)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rs_gym import Agent, ShadowingConfig, risk_shadowing
from rs_gym.behaviour import BehaviourModel
from rs_gym.examples import random_scene, straight_path, truck_example
from rs_gym.multipath import risk_shadowing_hypotheses, risk_shadowing_multipath
from rs_gym.pipeline import PipelineConfig


def _swerving_car(car: Agent) -> Agent:
    # Same start and speed, but a path that slips under the truck toward the ego's path.
    return Agent("car", straight_path((-60.0, 0.0), (0.0, -16.0)), s=0.0, speed=car.speed)


def _truck_turning_away(truck: Agent) -> Agent:
    # Same place, but it leaves the car's road northwards at 8 m/s.
    x, y = truck.position
    return Agent(
        "truck",
        straight_path((x, y), (x, y + 100.0)),
        s=0.0,
        speed=8.0,
        length=truck.length,
        width=truck.width,
        kind="truck",
    )


def test_one_hypothesis_each_equals_risk_shadowing() -> None:
    ego, others = truck_example()
    multi = risk_shadowing_multipath(ego, others)
    single = risk_shadowing(ego, others)
    assert multi.filtered == single.filtered == ("car",)
    assert multi.relevant == single.relevant
    assert len(multi.results) == 1 and multi.combinations == ({"car": 0, "truck": 0},)


def test_filtered_only_if_obstructed_on_every_path() -> None:
    ego, (car, truck) = truck_example()
    result = risk_shadowing_multipath(ego, [[car, _swerving_car(car)], truck])
    assert result.filtered == ()
    assert result.relevant == ("car", "truck")
    witness = result.witness["car"]
    assert result.combinations[witness] == {"car": 1, "truck": 0}
    assert "relevant" in result.results[witness].explain("car")


def test_a_blocker_that_may_turn_away_does_not_shadow() -> None:
    ego, (car, truck) = truck_example()
    result = risk_shadowing_multipath(ego, [car, [truck, _truck_turning_away(truck)]])
    assert "car" in result.relevant
    assert result.combinations[result.witness["car"]]["truck"] == 1
    assert len(result.results) == 2


def test_bad_hypotheses() -> None:
    ego, (car, truck) = truck_example()
    with pytest.raises(ValueError, match=r"others\[0\] has no path hypothesis"):
        risk_shadowing_multipath(ego, [[], truck])
    with pytest.raises(ValueError, match="must share its id"):
        risk_shadowing_multipath(ego, [[car, truck]])
    with pytest.raises(ValueError, match=r"others\[1\] must be an Agent or a sequence"):
        risk_shadowing_multipath(ego, [car, [1.0]])  # type: ignore[list-item]
    with pytest.raises(ValueError, match="exceed max_combinations=1"):
        risk_shadowing_multipath(ego, [[car, _swerving_car(car)], truck], max_combinations=1)
    with pytest.raises(ValueError, match="duplicate agent id"):
        risk_shadowing_multipath(ego, [car, car])


# -- the ego's own path hypotheses (risk_shadowing_hypotheses only) -------------------------


def _ego_turning_west(ego: Agent) -> Agent:
    # From where the ego is, a path that bends west toward the car's lane, south of it.
    x, y = ego.position
    return Agent("ego", straight_path((x, y), (-60.0, -1.0)), s=0.0, speed=ego.speed)


def test_one_ego_hypothesis_equals_the_ego() -> None:
    ego, others = truck_example()
    one = risk_shadowing_hypotheses(ego, others)
    listed = risk_shadowing_hypotheses([ego], others)
    assert listed == one
    assert listed.paths["ego"] == (ego,)


def test_an_ego_that_may_turn_keeps_what_it_may_turn_into() -> None:
    ego, (car, truck) = truck_example()
    assert risk_shadowing_hypotheses(ego, [car, truck]).reason["car"] == "shadowed"
    both = risk_shadowing_hypotheses([ego, _ego_turning_west(ego)], [car, truck])
    assert both.relevant == ("car", "truck")
    assert len(both.paths["ego"]) == 2 and len(both.reachability["ego"]) == 2
    # the ego's own path alone (the same ego, listed first) still filters the car
    alone = risk_shadowing_hypotheses([ego, ego], [car, truck])
    assert alone.filtered == ("car",) and alone.reason["car"] == "shadowed"


def test_bad_ego_hypotheses() -> None:
    ego, (car, truck) = truck_example()
    with pytest.raises(ValueError, match="non-empty sequence of Agents"):
        risk_shadowing_hypotheses([], [car, truck])
    with pytest.raises(ValueError, match="the hypotheses of the ego must share its id"):
        risk_shadowing_hypotheses([ego, car], [truck])
    with pytest.raises(ValueError, match="must be an Agent, found float"):
        risk_shadowing_hypotheses([ego, 1.0], [car])  # type: ignore[list-item]


# --- expiring shadows in the hypotheses filter ---------------------------------------------


def test_expiring_shadows_at_constant_speed_equal_risk_shadowing() -> None:
    config = ShadowingConfig(expiring_shadows=True)
    lifted = 0
    for seed in range(80):
        ego, others = random_scene(2 + seed % 7, np.random.default_rng(seed))
        single = risk_shadowing(ego, others, config)
        multi = risk_shadowing_hypotheses(ego, others, config)
        lifted += len(single.cleared)
        assert multi.filtered == single.filtered
        assert multi.reason == dict(single.reason)
        for key, (lo, hi) in single.reachability.items():
            np.testing.assert_allclose(multi.reachability[key][0], (lo, hi), atol=1e-9)
            assert multi.blocked_by[key][0] == single.blocked_by[key]
    assert lifted >= 5  # the scenes do lift shadows (9 in these 80)


def test_a_blocker_that_may_drive_on_lifts_the_shadow() -> None:
    # The truck may brake to a stop in the car's way (6 m/s^2) or drive on at 2 m/s; driving
    # on it clears the car's way at 5.2 s, so the car's stop does not hold under every
    # hypothesis of the truck: its area runs on as under constant speed (114.4 m).
    ego, (car, truck) = truck_example()
    config = ShadowingConfig(behaviour=BehaviourModel(brake=6.0))
    lasting = risk_shadowing_hypotheses(ego, [car, truck], config)
    assert lasting.reason["car"] == "shadowed" and lasting.blocked_by["car"] == ("truck",)
    lifted = risk_shadowing_hypotheses(
        ego, [car, truck], dataclasses.replace(config, expiring_shadows=True)
    )
    assert lifted.reason["car"] == "relevant" and lifted.blocked_by["car"] == (None,)
    at_constant_speed = risk_shadowing(ego, [car, truck], ShadowingConfig(expiring_shadows=True))
    assert at_constant_speed.cleared["car"] == ("truck", pytest.approx(5.2))
    np.testing.assert_allclose(lifted.reachability["car"][0], at_constant_speed.reachability["car"])


def test_a_standing_blocker_keeps_its_shadow() -> None:
    ego, (car, truck) = truck_example()
    standing = dataclasses.replace(truck, speed=0.0)
    config = ShadowingConfig(behaviour=BehaviourModel(brake=6.0), expiring_shadows=True)
    result = risk_shadowing_hypotheses(ego, [car, standing], config)
    assert result.blocked_by["car"] == ("truck",) and result.reason["car"] == "shadowed"


def test_expiring_shadows_only_lengthen_areas() -> None:
    model = BehaviourModel(brake=6.0, speed_up=3.0, speed_gain=5.0, pull_away=3.0)
    for behaviour in (None, model):
        config = ShadowingConfig(behaviour=behaviour)
        expiring = dataclasses.replace(config, expiring_shadows=True)
        for seed in range(40):
            ego, others = random_scene(2 + seed % 7, np.random.default_rng(seed))
            options = [[o, _swerving(o)] if k % 2 else o for k, o in enumerate(others)]
            paper = risk_shadowing_hypotheses(ego, options, config)
            lifted = risk_shadowing_hypotheses(ego, options, expiring)
            assert set(lifted.filtered) <= set(paper.filtered)
            for key, ends in paper.reachability.items():
                for (lo, hi), (lo2, hi2) in zip(ends, lifted.reachability[key], strict=True):
                    assert lo2 == lo and hi2 >= hi - 1e-9


def _swerving(agent: Agent) -> Agent:
    # A second path hypothesis: straight on from where the agent is, along its heading.
    x, y = agent.position
    h = agent.heading
    end = (x + 80.0 * np.cos(h), y + 80.0 * np.sin(h))
    return dataclasses.replace(agent, path=straight_path((x, y), end), s=0.0)


def test_only_the_hypotheses_filter_combines_behaviour_and_expiring_shadows() -> None:
    ego, others = truck_example()
    config = ShadowingConfig(behaviour=BehaviourModel(brake=6.0), expiring_shadows=True)
    with pytest.raises(ValueError, match="risk_shadowing_hypotheses"):
        risk_shadowing(ego, others, config)
    with pytest.raises(ValueError, match=r"PipelineConfig\.filter\.expiring_shadows"):
        PipelineConfig(filter=ShadowingConfig(expiring_shadows=True), filter_speed_up=2.0)
    assert PipelineConfig.paper().filter is not None  # the paper's system is unaffected
