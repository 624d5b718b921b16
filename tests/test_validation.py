"""Bad input raises ValueError naming the field, one test per kind."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rs_gym import Agent, Path, ShadowingConfig, closest_encounter, risk_shadowing

ROAD = Path([[0.0, 0.0], [100.0, 0.0]])


def test_path_nan() -> None:
    with pytest.raises(ValueError, match=r"Path\.points must be finite"):
        Path([[0.0, 0.0], [math.nan, 1.0]])


def test_path_inf() -> None:
    with pytest.raises(ValueError, match=r"Path\.points must be finite"):
        Path([[0.0, 0.0], [math.inf, 1.0]])


def test_path_too_few_distinct_points() -> None:
    with pytest.raises(ValueError, match="at least 2 distinct points"):
        Path([[1.0, 1.0], [1.0, 1.0]])


def test_path_single_point() -> None:
    with pytest.raises(ValueError, match="at least 2 distinct points"):
        Path([[1.0, 1.0]])


def test_path_wrong_shape() -> None:
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        Path([0.0, 1.0, 2.0])


def test_path_not_numbers() -> None:
    with pytest.raises(ValueError, match="array of numbers"):
        Path([["a", "b"], ["c", "d"]])


def test_project_bad_shape() -> None:
    with pytest.raises(ValueError, match=r"xy must have shape"):
        ROAD.project([1.0, 2.0, 3.0])


@pytest.mark.parametrize("field", ["s", "speed", "length", "width"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_agent_non_finite(field: str, value: float) -> None:
    kwargs = {"s": 1.0, "speed": 1.0, "length": 4.5, "width": 1.8, field: value}
    with pytest.raises(ValueError, match=rf"'a': {field} must be finite"):
        Agent("a", ROAD, **kwargs)


def test_agent_negative_speed() -> None:
    with pytest.raises(ValueError, match=r"speed must be >= 0"):
        Agent("a", ROAD, s=1.0, speed=-0.1)


@pytest.mark.parametrize("field", ["length", "width"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_agent_non_positive_size(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"{field} must be > 0"):
        Agent("a", ROAD, s=1.0, speed=1.0, **{field: value})


def test_agent_empty_id() -> None:
    with pytest.raises(ValueError, match=r"Agent\.id must be a non-empty string"):
        Agent("", ROAD, s=1.0, speed=1.0)


def test_agent_path_not_a_path() -> None:
    with pytest.raises(ValueError, match=r"Agent\.path .* must be an rs_gym\.Path"):
        Agent("a", np.array([[0.0, 0.0], [1.0, 0.0]]), s=1.0, speed=1.0)  # type: ignore[arg-type]


def test_agent_non_numeric_speed() -> None:
    with pytest.raises(ValueError, match="speed must be a real number"):
        Agent("a", ROAD, s=1.0, speed="fast")  # type: ignore[arg-type]


def test_duplicate_ids() -> None:
    ego = Agent("ego", ROAD, s=0.0, speed=1.0)
    car = Agent("car", ROAD, s=20.0, speed=1.0)
    with pytest.raises(ValueError, match="duplicate agent id 'car'"):
        risk_shadowing(ego, [car, car])


def test_ego_among_others() -> None:
    ego = Agent("ego", ROAD, s=0.0, speed=1.0)
    with pytest.raises(ValueError, match="ego must not be among the others"):
        risk_shadowing(ego, [ego])


def test_others_not_agents() -> None:
    ego = Agent("ego", ROAD, s=0.0, speed=1.0)
    with pytest.raises(ValueError, match=r"others\[0\] must be an rs_gym\.Agent"):
        risk_shadowing(ego, [(1.0, 2.0)])  # type: ignore[list-item]


def test_others_single_agent_instead_of_sequence() -> None:
    ego = Agent("ego", ROAD, s=0.0, speed=1.0)
    car = Agent("car", ROAD, s=20.0, speed=1.0)
    with pytest.raises(ValueError, match="others must be a sequence"):
        risk_shadowing(ego, car)  # type: ignore[arg-type]


def test_ego_not_an_agent() -> None:
    with pytest.raises(ValueError, match=r"ego must be an rs_gym\.Agent"):
        risk_shadowing("ego", [])  # type: ignore[arg-type]


def test_closest_encounter_same_agent() -> None:
    a = Agent("a", ROAD, s=0.0, speed=1.0)
    with pytest.raises(ValueError, match="different agents"):
        closest_encounter(a, a)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"horizon": 0.0}, r"ShadowingConfig\.horizon must be > 0"),
        ({"horizon": math.nan}, r"ShadowingConfig\.horizon must be finite"),
        ({"dt": -0.1}, r"ShadowingConfig\.dt must be > 0"),
        ({"dt": 10.0}, r"ShadowingConfig\.dt .* must not exceed"),
        ({"horizon": 1.05, "dt": 0.1}, r"must be a multiple of ShadowingConfig\.dt"),
        ({"d_thr": 0.0}, r"ShadowingConfig\.d_thr must be > 0"),
        ({"margin": -1.0}, r"ShadowingConfig\.margin must be >= 0"),
        ({"margin": math.inf}, r"ShadowingConfig\.margin must be finite"),
    ],
)
def test_bad_config(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ShadowingConfig(**kwargs)


def test_config_of_wrong_type() -> None:
    ego = Agent("ego", ROAD, s=0.0, speed=1.0)
    with pytest.raises(ValueError, match="config must be a ShadowingConfig"):
        risk_shadowing(ego, [], config={"horizon": 8.0})  # type: ignore[arg-type]
