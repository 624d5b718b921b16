"""Probe suite of issue 32 (the filter part): the filter fails closed, bounds are stated.

One test per case the issue found: a non-finite intermediate keeps its agent (relevant, with a
RuntimeWarning naming it); inputs that cannot be represented are refused up front with the
field and the bound in the message; the memory guard counts the real agents; a result's
``select`` and ``reason`` give clear errors / plain JSON.
"""

from __future__ import annotations

import json
import pickle
from typing import Any

import numpy as np
import pytest

import rs_gym.shadowing as shadowing
from rs_gym import Agent, Path, ShadowingConfig, risk_shadowing
from rs_gym._validation import (
    MAX_ARC_LENGTH,
    MAX_COORDINATE,
    MAX_HORIZON,
    MAX_MARGIN,
    MAX_SIZE,
    MAX_SPEED,
    MAX_TIME_STEPS,
)
from rs_gym.encounter import _Colliding
from rs_gym.examples import truck_example
from rs_gym.pipeline import ShadowedPlanner

ROAD = Path([[0.0, 0.0], [200.0, 0.0]])
CROSSING = Path([[50.0, -100.0], [50.0, 100.0]])


def past_the_checks(agent: Agent, **fields: Any) -> Agent:
    """Return ``agent`` with ``fields`` set past Agent's checks (as a careless caller could)."""
    for name, value in fields.items():
        object.__setattr__(agent, name, value)
    return agent


# 1. The filter fails closed.


def test_an_agent_too_long_to_represent_is_refused() -> None:
    # Before: Agent(length=1e300) was accepted; on the ego's road its distance was nan and its
    # reason "out_of_reach" (filtered).
    with pytest.raises(ValueError, match=r"Agent 'big': length must be <= 100 m.*MAX_SIZE"):
        Agent("big", ROAD, s=60.0, speed=5.0, length=1e300)


def test_an_unrepresentable_agent_past_the_checks_is_kept_with_a_warning() -> None:
    ego = Agent("ego", ROAD, s=10.0, speed=10.0)
    big = past_the_checks(Agent("big", ROAD, s=60.0, speed=5.0), length=1e300)
    far = Agent("far", ROAD, s=190.0, speed=0.0)
    with pytest.warns(RuntimeWarning, match=r"'big': length 1e\+300 .*fails closed"):
        result = risk_shadowing(ego, [big, far])
    assert result.relevant == ("big",) and result.filtered == ("far",)
    assert result.reason == {"big": "relevant", "far": "out_of_reach"}
    assert np.isnan(result.distances["big"]) and result.blocked_by["big"] is None
    assert "big: relevant" in result.summary()
    # The others are filtered as without the unsure agent (never more).
    alone = risk_shadowing(ego, [far])
    assert alone.reachability["far"] == result.reachability["far"]


@pytest.mark.parametrize(
    "fields", [{"length": 1e300}, {"width": float("nan")}, {"speed": 1e300}, {"s": float("inf")}]
)
def test_an_unrepresentable_ego_keeps_every_agent(fields: dict[str, float]) -> None:
    ego = past_the_checks(Agent("ego", ROAD, s=10.0, speed=10.0), **fields)
    car = Agent("car", CROSSING, s=90.0, speed=10.0)
    far = Agent("far", ROAD, s=190.0, speed=0.0)
    with pytest.warns(RuntimeWarning, match=r"'ego'.*every agent is kept"):
        result = risk_shadowing(ego, [car, far])
    assert result.filtered == () and result.relevant == ("car", "far")
    assert dict(result.reason) == {"car": "relevant", "far": "relevant"}


def test_the_pipeline_with_an_unrepresentable_ego_keeps_a_crossing_car() -> None:
    # Before: ShadowedPlanner().decide filtered the crossing car and planned with risk 0.005.
    ego = past_the_checks(Agent("ego", ROAD, s=10.0, speed=10.0), length=1e300)
    car = Agent("car", CROSSING, s=90.0, speed=10.0)
    with pytest.warns(RuntimeWarning, match=r"fails closed"):
        decision = ShadowedPlanner().decide(ego, [car])
    assert decision.filtered == ()
    assert decision.result is not None and decision.result.relevant == ("car",)


def test_a_non_finite_reachability_interval_keeps_its_agent(monkeypatch) -> None:
    # A NaN that comes out of the encounter step (here: the compiled or numpy first points).
    real = _Colliding.first_points

    def poisoned(self: _Colliding, horizon: float, rear_end: str) -> Any:
        lo, hi, blocked_by = real(self, horizon, rear_end)
        hi = hi.copy()
        hi[ids.index("front")] = np.nan
        return lo, hi, blocked_by

    road = Path([[0.0, 0.0], [300.0, 0.0]])
    ego = Agent("ego", road, s=10.0, speed=10.0)
    middle = Agent("middle", road, s=30.0, speed=0.0)
    front = Agent("front", road, s=60.0, speed=10.0)
    ids = ["ego", "middle", "front"]
    assert risk_shadowing(ego, [middle, front]).filtered == ("front",)
    monkeypatch.setattr(_Colliding, "first_points", poisoned)
    monkeypatch.setattr(shadowing, "_FEW_ENCOUNTERS", -1)  # the array path, kernels or not
    with pytest.warns(RuntimeWarning, match=r"'front' with a reachability interval.*kept"):
        result = risk_shadowing(ego, [middle, front])
    assert "front" in result.relevant


def test_a_non_finite_ego_interval_keeps_every_agent() -> None:
    ego = Agent("ego", ROAD, s=10.0, speed=10.0)
    far = Agent("far", ROAD, s=190.0, speed=0.0)
    lo, hi = np.array([10.0, 190.0]), np.array([np.inf, 190.0])
    with pytest.warns(RuntimeWarning, match=r"'ego'.*every agent is kept"):
        near = shadowing._areas_near([ego, far], lo, hi, ShadowingConfig())
    assert near.tolist() == [True]


@pytest.mark.parametrize("kernels", [True, False])
def test_a_nan_distance_keeps_its_agent(monkeypatch, kernels: bool) -> None:
    monkeypatch.setattr(shadowing._kernels, "ENABLED", kernels and shadowing._kernels.ENABLED)
    ego = Agent("ego", ROAD, s=10.0, speed=10.0)
    far = Agent("far", ROAD, s=190.0, speed=0.0)
    lo, hi = np.array([10.0, 190.0]), np.array([90.0, 190.0])
    monkeypatch.setattr(shadowing, "_area_gaps", lambda *args: np.array([np.nan]))
    with pytest.warns(RuntimeWarning, match=r"'far' with a NaN distance.*kept"):
        near = shadowing._measure_open(
            [ego, far], lo, hi, ShadowingConfig(), np.zeros(1, bool), np.ones(1, bool)
        )
    assert near.tolist() == [True]


# 2. Inputs that cannot be represented are refused up front, with the bound.


def test_path_coordinates_beyond_the_bound_are_refused() -> None:
    # Before: Path([[0, 0], [1e200, 0]]).length was inf, with only a RuntimeWarning.
    with pytest.raises(ValueError, match=r"Path\.points.*<= 1e\+06 m.*MAX_COORDINATE"):
        Path([[0.0, 0.0], [1e200, 0.0]])
    assert Path([[-MAX_COORDINATE, 0.0], [MAX_COORDINATE, 0.0]]).length == 2 * MAX_COORDINATE


def test_a_path_longer_than_the_bound_is_refused() -> None:
    zigzag = [[0.0, 0.0], [MAX_COORDINATE, 0.0]] * 6
    with pytest.raises(ValueError, match=r"Path\.length must be <= 1e\+07 m.*MAX_ARC_LENGTH"):
        Path(zigzag)


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"length": MAX_SIZE * 1.01}, r"length must be <= 100 m"),
        ({"width": 1e300}, r"width must be <= 100 m"),
        ({"speed": MAX_SPEED + 1.0}, r"speed must be <= 150 m/s.*MAX_SPEED"),
        ({"speed": 1e300}, r"speed must be <= 150 m/s"),
        ({"s": -2 * MAX_ARC_LENGTH}, r"\|s\| must be <= 1e\+07 m.*MAX_ARC_LENGTH"),
    ],
)
def test_agent_sizes_speeds_and_positions_beyond_the_bounds_are_refused(
    fields: dict[str, float], match: str
) -> None:
    with pytest.raises(ValueError, match=r"Agent 'a': " + match):
        Agent("a", ROAD, **{"s": 0.0, "speed": 1.0, **fields})


def test_agents_at_the_bounds_are_accepted() -> None:
    agent = Agent("a", ROAD, s=-MAX_ARC_LENGTH, speed=MAX_SPEED, length=MAX_SIZE, width=MAX_SIZE)
    assert agent.length == MAX_SIZE


def test_a_margin_beyond_the_bound_is_refused() -> None:
    # Before: ShadowingConfig(margin=1e300) was accepted and shapely raised a GEOSException.
    with pytest.raises(ValueError, match=r"ShadowingConfig\.margin must be <= 50 m.*MAX_MARGIN"):
        ShadowingConfig(margin=1e300)
    with pytest.raises(ValueError, match=r"ShadowingConfig\.d_thr must be <= 50 m"):
        ShadowingConfig(d_thr=1e300)
    ego, others = truck_example()
    assert risk_shadowing(ego, others, ShadowingConfig(margin=MAX_MARGIN)).filtered == ()


def test_a_horizon_beyond_the_bound_is_refused() -> None:
    # Before: ShadowingConfig(horizon=1e6, dt=1) was accepted.
    with pytest.raises(ValueError, match=r"ShadowingConfig\.horizon must be <= 600 s"):
        ShadowingConfig(horizon=1e6, dt=1.0)
    with pytest.raises(ValueError, match=r"horizon / dt = 600000 time steps, more than 100000"):
        ShadowingConfig(horizon=MAX_HORIZON, dt=1e-3)
    assert len(ShadowingConfig(horizon=MAX_HORIZON, dt=0.006).times) == MAX_TIME_STEPS + 1


# 3. The memory guard counts the real agents.


def test_the_memory_guard_counts_the_agents_of_the_call() -> None:
    # Before: the guard assumed 3 agents; horizon=1e6, dt=1 with 60 agents took 4.3 GB.
    config = ShadowingConfig(horizon=MAX_HORIZON, dt=0.006)  # fine for a few agents
    ego, others = truck_example()
    risk_shadowing(ego, others, config)
    road = Path([[0.0, 0.0], [5000.0, 0.0]])
    queue = [Agent(f"a{k}", road, s=10.0 * k, speed=5.0) for k in range(120)]
    with pytest.raises(ValueError, match=r"120 agents .* x 100001 time steps need about .* GB"):
        risk_shadowing(queue[0], queue[1:], config)


def test_the_memory_guard_counts_the_candidate_pairs() -> None:
    config = ShadowingConfig(horizon=MAX_HORIZON, dt=0.006)
    road = Path([[0.0, 0.0], [5000.0, 0.0]])
    pack = [Agent(f"a{k}", road, s=0.5 * k, speed=10.0) for k in range(40)]  # every pair near
    with pytest.raises(ValueError, match=r"40 agents .*, 780 pairs x 100001 time steps"):
        risk_shadowing(pack[0], pack[1:], config)


def test_the_memory_guard_counts_the_hypothesis_rows() -> None:
    from rs_gym.behaviour import BehaviourModel

    behaviour = BehaviourModel(brake=2.0, speed_up=1.0)  # three rows per moving agent
    config = ShadowingConfig(horizon=MAX_HORIZON, dt=0.006, behaviour=behaviour)
    road = Path([[0.0, 0.0], [5000.0, 0.0]])
    queue = [Agent(f"a{k}", road, s=10.0 * k, speed=5.0) for k in range(60)]
    with pytest.raises(ValueError, match=r"behaviour hypotheses: 178 agents \(or hypothesis"):
        risk_shadowing(queue[0], queue[1:], config)


# 4. A result's helpers.


def test_select_of_non_agents_is_a_clear_error() -> None:
    # Before: AttributeError: 'int' object has no attribute 'id'.
    ego, others = truck_example()
    result = risk_shadowing(ego, others)
    with pytest.raises(ValueError, match=r"select: others\[0\] must be an rs_gym\.Agent, got int"):
        result.select([1, 2])  # type: ignore[list-item]
    with pytest.raises(ValueError, match=r"select: others must be a sequence of rs_gym\.Agent"):
        result.select(others[0])  # type: ignore[arg-type]
    assert result.select(list(others)) == [a for a in others if a.id in result.relevant]


def test_reason_and_distances_are_json_serialisable_dicts() -> None:
    # Before: TypeError: Object of type _Lazy is not JSON serializable.
    ego, others = truck_example()
    result = risk_shadowing(ego, others)
    assert isinstance(result.reason, dict)
    assert json.loads(json.dumps(result.reason)) == dict(result.reason)
    fresh = risk_shadowing(ego, others)  # json first, before any other read
    assert json.loads(json.dumps({"reason": fresh.reason, "d": fresh.distances})) == {
        "reason": dict(result.reason),
        "d": dict(result.distances),
    }
    assert type(pickle.loads(pickle.dumps(fresh.reason))) is dict
    with pytest.raises(TypeError, match=r"read-only"):
        fresh.reason["car"] = "relevant"  # type: ignore[index]
