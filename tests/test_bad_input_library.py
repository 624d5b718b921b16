"""Bad input to the library gives a clear ValueError naming the field (rs_gym)."""

from __future__ import annotations

import pytest

from rs_gym import (
    PipelineConfig,
    PlannerConfig,
    RiskMapsPlanner,
    ShadowingConfig,
    closest_encounter,
    risk_shadowing,
)
from rs_gym.examples import truck_example


def test_a_config_given_as_a_dict_is_named() -> None:
    ego, (car, _) = truck_example()
    with pytest.raises(
        ValueError, match=r"config must be a ShadowingConfig.*ShadowingConfig\(\*\*"
    ):
        closest_encounter(ego, car, config={"horizon": 8.0})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"config must be a ShadowingConfig"):
        risk_shadowing(ego, [car], {"horizon": 8.0})  # type: ignore[arg-type]


@pytest.mark.parametrize("acceleration", [1e300, -1e300])
def test_an_acceleration_that_overflows_every_cost_is_refused(acceleration: float) -> None:
    ego, others = truck_example()
    with pytest.raises(ValueError, match=r"candidate costs are inf.*acceleration"):
        RiskMapsPlanner().plan(ego, others, acceleration=acceleration)


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: PlannerConfig(horizon=1e5, dt=1e-2), r"PlannerConfig: 51 candidates x 10000001"),
        (lambda: ShadowingConfig(horizon=1e6, dt=1e-3), r"ShadowingConfig: 1000000001 time steps"),
    ],
)
def test_configs_whose_arrays_would_exhaust_memory_state_the_size(build, match: str) -> None:
    with pytest.raises(ValueError, match=match + r".* GB .*limit 1 GB"):
        build()


def test_a_pipeline_config_checks_its_parts() -> None:
    with pytest.raises(ValueError, match=r"PipelineConfig\.filter"):
        PipelineConfig(filter={"d_thr": 1.0})  # type: ignore[arg-type]
