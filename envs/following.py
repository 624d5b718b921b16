"""``rs_gym/following-v0``: longitudinal following on a straight road."""

from __future__ import annotations

from typing import Any, ClassVar

from highway_env.road.road import RoadNetwork

from envs.base import RouteEnv
from envs.road import straight_network
from envs.scenarios import FOLLOWING_SCENARIOS, ScenarioSpec

__all__ = ["ROAD_LENGTH", "FollowingEnv"]

ROAD_LENGTH = 1000.0  # [m]


class FollowingEnv(RouteEnv):
    """Follow a middle car that follows a front car, on a straight one-lane road.

    ## Description

    The paper's longitudinal following examples (Fig. 7, second and fourth rows): the ego
    (green) drives behind a ``middle`` car, which drives behind a ``front`` car (both red,
    4.5 m x 1.8 m) on a straight 1000 m road along the x axis. The others drive with the IDM
    (the middle car follows the front car) plus scripted events; by default they ignore the
    ego. When the middle car brakes strongly, the ego cannot reach the front car (the middle
    car is in between) and risk shadowing filters the front car; at similar speeds it does not.

    Scenarios (``config["scenario"]``, data in :data:`envs.scenarios.FOLLOWING_SCENARIOS`):

    - ``strong_brake``: ego at x = 50 m, middle at 75 m, front at 125 m, all at 15 m/s; from
      t = 2 s the middle car brakes at -6 m/s^2 down to 4 m/s, from t = 5 s it accelerates at
      1.5 m/s^2 back to 15 m/s.
    - ``similar_speeds``: ego at 50 m (15 m/s), middle at 75 m (15.5 m/s), front at 115 m
      (16 m/s); no events.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the ego's acceleration, ``0 -> 0 m/s^2``, ``+1 -> a_max``,
    ``-1 -> a_min`` (``acceleration_range``); the speed never goes negative. A scalar works
    too; values outside ``[-1, 1]`` are clipped (a ``UserWarning`` once per episode); NaN, inf,
    ``None`` or any other shape raise ``ValueError`` (see :class:`envs.base.RouteEnv` for every
    input check).

    ## Observation Space

    ``Box(-1, 1, (3, 7), float32)``, rows ``ego``, ``middle``, ``front``
    (``info["agent_ids"]``), columns ``presence, x, y, vx, vy, cos_h, sin_h`` as in
    :class:`envs.intersection.IntersectionEnv`, with positions relative to the road's middle
    (``observation_center`` = (500, 0) m) over ``observation_position_scale`` = 500 m.
    ``env.unwrapped.agents()`` gives the exact state as :class:`rs_gym.Agent`.

    ## Rewards

    As :class:`envs.intersection.IntersectionEnv`: ``progress_reward``, ``collision_reward``,
    ``arrival_reward``, ``comfort_reward`` weighted by the config keys of the same names.

    ## Starting State

    The spec's starts and speeds; ``randomize`` shifts them within the spec's documented
    ranges (``start_range`` [m], ``speed_range`` [m/s]), from the env's ``np_random`` only.

    ## Episode End

    Terminated on a collision of the ego or when it reaches x = 350 m (goal); truncated at
    ``duration`` = 30 s.

    ## Arguments

    The keys of :class:`envs.intersection.IntersectionEnv` with these defaults:
    ``scenario`` = ``"strong_brake"``, ``duration`` = 30 [s], ``observation_center`` =
    (500, 0) [m], ``observation_position_scale`` = 500 [m], ``view_center`` = None (the view
    follows the ego), ``screen_width`` = 800, ``screen_height`` = 200 [px], ``scaling`` = 4
    [px/m], ``centering_position`` = (0.3, 0.5).

    ## Version History

    - v0: initial version (highway-env 1.12).
    """

    SCENARIOS: ClassVar[dict[str, ScenarioSpec]] = FOLLOWING_SCENARIOS

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """Return the default configuration (see the class docstring)."""
        config = super().default_config()
        config.update(
            {
                "scenario": "strong_brake",
                "duration": 30.0,
                "observation_center": (ROAD_LENGTH / 2, 0.0),
                "observation_position_scale": ROAD_LENGTH / 2,
                "view_center": None,
                "screen_width": 800,
                "screen_height": 200,
                "centering_position": (0.3, 0.5),
                "scaling": 4.0,
            }
        )
        return config

    def _make_network(self) -> RoadNetwork:
        return straight_network(ROAD_LENGTH)
