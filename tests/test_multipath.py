"""Risk shadowing over several path hypotheses per agent (the paper's named limitation)."""

from __future__ import annotations

import pytest

from rs_gym import Agent, risk_shadowing
from rs_gym.examples import straight_path, truck_example
from rs_gym.multipath import risk_shadowing_hypotheses, risk_shadowing_multipath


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
