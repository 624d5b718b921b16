"""``rs_gym/intersection-v0``: a four-way urban intersection with an ego, a car and a truck."""

from __future__ import annotations

from typing import Any, ClassVar

from highway_env.road.road import RoadNetwork

from envs.base import RouteEnv
from envs.crowded import CROWDED_SCENARIOS
from envs.road import intersection_network
from envs.scenarios import INTERSECTION_SCENARIOS, ScenarioSpec

__all__ = ["IntersectionEnv"]


class IntersectionEnv(RouteEnv):
    """Cross, follow or turn at an urban intersection where a truck obstructs a fast car.

    ## Description

    The paper's intersection experiments (Puphal & Eggert 2023, Fig. 1, 5 and 6) on
    highway-env: a four-way intersection (the stock ``intersection-v0`` geometry: 4 m lanes,
    100 m approaches, right turns of radius 9 m, left turns of 13 m), an ego car (green) that
    follows its route and whose acceleration is the action, and two other agents (red): a car
    (4.5 m x 1.8 m) and a truck (12 m x 2.5 m). The others follow their routes with scripted,
    reactive longitudinal behaviour: IDM toward a desired speed, braking for vehicles ahead on
    their lane and for conflict zones (crossings, merges, splits) that another vehicle holds
    or reaches first, so the obstructed car really waits for the truck (see
    :mod:`envs.traffic`). By default they ignore the ego: avoiding them is the ego's job.

    Scenarios (``config["scenario"]``, data in :data:`envs.scenarios.INTERSECTION_SCENARIOS`):

    - ``truck_obstruction`` (Fig. 1, 5): the ego crosses S->N at 8 m/s; a car approaches
      from the west at 14 m/s behind a truck that is already turning left (W->N, 1.1 m/s)
      on the intersection space; the truck merges into the ego's exit lane only after the
      ego has passed, so the ego can keep its speed and cross first.
    - ``crossing``: the ego crosses W->E at 10 m/s; a car comes from the south at 12 m/s
      behind a truck that turns left (S->W, 1.9 m/s) across the ego's way, reaching the ego's
      lane only after the ego has crossed.
    - ``following``: the ego drives S->N at 8 m/s; a car from the east (12.5 m/s) would turn
      right into the ego's exit lane (ending up in the ego's lane), but it is stuck behind a
      truck crossing E->W at 2.5 m/s, which crosses the ego's way behind the ego.
    - ``turning``: the ego turns left S->W at 5 m/s (a speed the 13 m turn allows) across the
      oncoming lane; the oncoming car (13 m/s) is stuck behind a truck that turns right
      (N->W, 2 m/s) into the ego's exit lane.

    In each, under constant-speed prediction the car runs into the truck before it can reach
    the ego's way (at reset the filter drops the car as *shadowed*, blocked by the truck), and
    the truck moves toward the ego's way, so the filter keeps it: a group interaction, not a
    reach filter (:data:`envs.scenarios.INTERSECTION_SCENARIOS` documents the numbers and how
    narrow that constellation is). Coordinates are highway-env's (y points down the screen;
    "south" is large y).

    Crowded scenarios (data in :data:`envs.crowded.CROWDED_SCENARIOS`, built by
    :func:`envs.crowded.crowded_scenario`; not part of the paper's experiment, so
    ``evaluate.py`` runs them only when named): ``crowded_10``, ``crowded_20`` and
    ``crowded_40`` (that many other agents): the ego crosses S->N between a slower car ahead
    and a follower, with moving queues of cars and trucks on every approach (straight and
    right-turning, see the module :mod:`envs.crowded` for the layout, the randomization ranges
    and why there are no left turns). The observation has ``1 + len(others)`` rows (41 in
    ``crowded_40``), set from the scenario at reset.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the ego's longitudinal acceleration, mapped piecewise
    linearly, ``0 -> 0 m/s^2``, ``+1 -> a_max``, ``-1 -> a_min`` (``acceleration_range``).
    The ego steers itself along its route; its speed never goes negative. Helpers:
    ``acceleration_to_action(a)`` and ``action_to_acceleration(u)``.

    ## Observation Space

    ``Box(-1, 1, (3, 7), float32)``: one row per agent, ego first, then ``car``, ``truck``
    (``info["agent_ids"]``); all values clipped into ``[-1, 1]``; an all-zero row means "no
    agent" (the shadowing wrapper blanks filtered agents that way). With
    ``observation_flatten`` the shape is ``(21,)``. In general ``(1 + len(others), 7)``: 11, 21
    and 41 rows in the crowded scenarios (``observation_position_scale`` 120 m clips the
    farthest queued vehicles of ``crowded_40`` until they come within 120 m of the centre).

    | column | feature | value |
    |---|---|---|
    | 0 | presence | 1 (0 in a blanked row) |
    | 1 | x | ``(x - observation_center[0]) / observation_position_scale`` |
    | 2 | y | ``(y - observation_center[1]) / observation_position_scale`` |
    | 3 | vx | ``vx / observation_speed_scale`` |
    | 4 | vy | ``vy / observation_speed_scale`` |
    | 5 | cos_h | cosine of the heading |
    | 6 | sin_h | sine of the heading |

    The exact state for planners is ``env.unwrapped.agents() -> (ego, others)`` as
    :class:`rs_gym.Agent` (route paths sampled once per reset, arc length, speed, size).

    ## Rewards

    ``sum(config[name] * term)`` over the terms of ``_rewards()`` (also in
    ``info["rewards"]``): ``progress_reward`` (arc length advanced this step over the
    start-to-goal distance: about 1 per episode), ``collision_reward`` (1 when crashed),
    ``arrival_reward`` (1 once the goal is reached), ``comfort_reward`` (per step,
    ``min(1, ((a / comfort_acceleration_scale)^2 + (j / comfort_jerk_scale)^2) / 2)`` with the
    step's acceleration ``a`` and jerk ``j``).

    ## Starting State

    The spec's starts and speeds; with ``randomize``, each start shifted by up to
    ``start_range`` metres and each speed by up to ``speed_range`` m/s (uniform, from the env's
    ``np_random`` only: ``reset(seed=...)`` reproduces an episode exactly).

    ## Episode End

    Terminated when the ego collides (``info["crashed"]``) or reaches the goal arc length of
    the scenario (``info["goal_reached"]``); truncated at ``duration`` seconds.

    ## Arguments

    ``gymnasium.make("rs_gym/intersection-v0", config={...}, render_mode=None)``; keys (an
    unknown key raises ``ValueError`` listing the valid ones):

    - ``scenario`` = ``"truck_obstruction"``: a name above, a :class:`~envs.scenarios.ScenarioSpec`
      or a mapping of its fields (your own scenario, no subclassing needed).
    - ``randomize`` = False; ``others_yield_to_ego`` = False (the others also react to the
      ego, which always has the priority over them).
    - ``simulation_frequency`` = 20 [Hz]; ``policy_frequency`` = 10 [Hz] (>= 5, divides the
      simulation frequency); ``duration`` = 20 [s].
    - ``acceleration_range`` = (-6, 3) [m/s^2].
    - ``observation_center`` = (0, 0) [m]; ``observation_position_scale`` = 120 [m];
      ``observation_speed_scale`` = 20 [m/s]; ``observation_flatten`` = False.
    - ``progress_reward`` = 1; ``collision_reward`` = -5; ``arrival_reward`` = 1;
      ``comfort_reward`` = -0.02; ``comfort_acceleration_scale`` = 3 [m/s^2];
      ``comfort_jerk_scale`` = 10 [m/s^3].
    - Rendering: ``view_center`` = (0, 0) [m] (None follows the ego), ``screen_width`` and
      ``screen_height`` = 600 [px], ``scaling`` = 4.5 [px/m], ``centering_position``, and
      highway-env's ``offscreen_rendering``, ``render_agent``, ``real_time_rendering``.
      ``env.unwrapped.set_overlay(areas, filtered)`` draws reachability areas (red,
      semi-transparent) and crosses out filtered agents on the frames.

    ``info`` at every step: ``time`` [s], ``speed`` [m/s], ``acceleration`` [m/s^2],
    ``jerk`` [m/s^3], ``crashed``, ``goal_reached``, ``rewards``, ``agent_ids``.

    ## Version History

    - v0: initial version (highway-env 1.12).
    """

    #: The paper's scenarios (the default experiment of ``evaluate.py``).
    PAPER_SCENARIOS: ClassVar[dict[str, ScenarioSpec]] = INTERSECTION_SCENARIOS
    #: Every built-in scenario: the paper's, then the crowded ones.
    SCENARIOS: ClassVar[dict[str, ScenarioSpec]] = {**INTERSECTION_SCENARIOS, **CROWDED_SCENARIOS}

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """Return the default configuration (see the class docstring for every key)."""
        config = super().default_config()
        config.update({"scenario": "truck_obstruction", "duration": 20.0})
        return config

    def _make_network(self) -> RoadNetwork:
        return intersection_network()
