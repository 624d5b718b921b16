"""The filter's ego areas hold the ego's real body (issue 30: the slant of its kinematic bicycle).

The scripted agents move on rails (their ``polygon()`` is the filter's rectangle), but the ego
steers itself: its body turns off its route by up to the slip angle, 10 degrees in the left
turns and 14.5 in the right ones, and its centre sits up to about 0.2 m off the route. Its
:attr:`rs_gym.Agent.body_margin` (:func:`rs_gym.agent.slip_body_margin`) inflates its areas to
hold that body. Measured here on a dense left and right turn episode: every recorded body of
the ego whose centre lies within an ego area's interval lies inside that area, and without
the body margin it does not (the check can fail).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import shapely

from policies.evaluation.rollout import EpisodeSpec, run_episode
from rs_gym import ShadowingResult
from rs_gym.shadowing import _area_parts

SEED = 9100  # a dense episode per route with the paper's shadowing system (goal reached)


def _excursions(route: str) -> tuple[float, float]:
    """Return how far the ego's bodies reach out of its areas: with and without body margin."""
    record = run_episode(EpisodeSpec("dense", route, "risk-maps-shadowing-paper", SEED))
    assert record.goal_reached and not record.collided
    s = np.array([step.ego.s for step in record.steps])
    bodies = [
        shapely.segmentize(shapely.polygons(step.bodies[step.ego.id]).exterior, 0.05)
        for step in record.steps
        if step.bodies is not None
    ]
    assert len(bodies) == len(record.steps)
    worst = {True: 0.0, False: 0.0}
    for step in record.steps[::2]:
        result = step.result
        assert isinstance(result, ShadowingResult)
        lo, hi = result.reachability[step.ego.id]
        ahead = np.nonzero((s >= lo) & (s <= hi))[0]
        points = shapely.points(np.concatenate([shapely.get_coordinates(bodies[k]) for k in ahead]))
        for model in (True, False):
            ego = step.ego if model else dataclasses.replace(step.ego, body_margin=0.0)
            area = shapely.union_all(
                _area_parts([ego], np.array([lo]), np.array([hi]), result.config.margin)[0]
            )
            worst[model] = max(worst[model], float(shapely.distance(points, area).max()))
    return worst[True], worst[False]


@pytest.mark.slow
@pytest.mark.parametrize("route", ["left", "right"])
def test_the_ego_areas_hold_the_egos_real_body_in_a_dense_turn(route: str) -> None:
    inside, rectangles = _excursions(route)
    assert inside <= 1e-9  # every body point within its area
    assert rectangles > 0.2  # the rectangles alone miss the slanted body
