"""The path and agent data model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rs_gym import Agent, Path


@pytest.fixture
def corner() -> Path:
    return Path([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])


def test_length_and_stations(corner: Path) -> None:
    assert corner.length == 20.0
    np.testing.assert_allclose(corner.stations, [0.0, 10.0, 20.0])


def test_position_scalar_and_array(corner: Path) -> None:
    np.testing.assert_allclose(corner.position(5.0), [5.0, 0.0])
    np.testing.assert_allclose(corner.position([0.0, 15.0, 20.0]), [[0, 0], [10, 5], [10, 10]])
    assert corner.position(np.zeros((3, 4))).shape == (3, 4, 2)


def test_extrapolates_straight_beyond_both_ends(corner: Path) -> None:
    np.testing.assert_allclose(corner.position(-5.0), [-5.0, 0.0])
    np.testing.assert_allclose(corner.position(26.0), [10.0, 16.0])
    assert corner.heading(-5.0) == 0.0
    assert corner.heading(30.0) == pytest.approx(math.pi / 2)


def test_heading_and_direction(corner: Path) -> None:
    np.testing.assert_allclose(corner.heading([2.0, 12.0]), [0.0, math.pi / 2])
    np.testing.assert_allclose(corner.direction(12.0), [0.0, 1.0], atol=1e-12)


def test_project_is_inverse_of_position(corner: Path) -> None:
    l_values = np.array([-3.0, 0.0, 4.0, 10.5, 19.0, 25.0])
    np.testing.assert_allclose(corner.project(corner.position(l_values)), l_values, atol=1e-9)
    assert corner.project([3.0, 1.0]) == pytest.approx(3.0)


def test_curvature_of_a_sampled_arc() -> None:
    radius = 9.0
    theta = np.linspace(0.0, math.pi / 2, 60)
    arc = Path(np.c_[radius * np.sin(theta), radius * (1 - np.cos(theta))])
    inner = arc.curvature(np.linspace(1.0, arc.length - 1.0, 20))
    np.testing.assert_allclose(inner, 1.0 / radius, rtol=1e-3)
    straight = Path([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]])
    assert straight.curvature(5.0) == 0.0


def test_piece_includes_inner_vertices(corner: Path) -> None:
    np.testing.assert_allclose(corner.piece(5.0, 15.0), [[5, 0], [10, 0], [10, 5]])
    np.testing.assert_allclose(corner.piece(-2.0, 3.0), [[-2, 0], [0, 0], [3, 0]])
    np.testing.assert_allclose(corner.piece(12.0, 12.0), [[10, 2], [10, 2]])


def test_duplicate_points_are_merged() -> None:
    path = Path([[0.0, 0.0], [0.0, 0.0], [3.0, 4.0], [3.0, 4.0]])
    assert len(path.points) == 2
    assert path.length == 5.0


def test_agent_derives_pose_from_path(corner: Path) -> None:
    agent = Agent("a", corner, s=15.0, speed=3.0)
    np.testing.assert_allclose(agent.position, [10.0, 5.0])
    assert agent.heading == pytest.approx(math.pi / 2)
    assert (agent.length, agent.width, agent.kind) == (4.5, 1.8, "car")


def test_agent_is_frozen(corner: Path) -> None:
    agent = Agent("a", corner, s=1.0, speed=1.0)
    with pytest.raises(AttributeError):
        agent.speed = 2.0  # type: ignore[misc]


def test_turning_span() -> None:
    theta = np.linspace(0.0, math.pi / 2, 20)
    arc = np.c_[10.0 * np.sin(theta), 10.0 * (1 - np.cos(theta))]
    path = Path(np.concatenate([[[-20.0, 0.0]], arc, [[10.0, 30.0]]]))
    start, end = path.turning_span(-100.0, 100.0)
    assert start == pytest.approx(20.0)  # the arc's first point
    assert end == pytest.approx(path.stations[-2])  # its last point
    assert path.turning_span(0.0, 15.0) is None  # still on the straight approach
    # Collinear points with rounding noise are straight.
    noisy = Path([[0.0, 0.0], [0.1 + 0.2, 0.0], [1.0, 1e-17], [5.0, 0.0]])
    assert noisy.turning_span(-10.0, 10.0) is None
