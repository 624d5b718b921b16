"""The common environment: a scenario spec on a road network, on highway-env's ``AbstractEnv``.

:class:`RouteEnv` holds everything the intersection and following environments share: config
validation, building the scene from a :class:`~envs.scenarios.ScenarioSpec`, the spaces,
rewards, termination, ``info``, :meth:`RouteEnv.agents` for the filter and the planner, and
rendering with the risk shadowing overlay. Subclasses give the road network, the built-in
scenarios, the default config and the docs.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import shapely
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.road.road import RoadNetwork
from highway_env.vehicle.kinematics import Vehicle
from numpy.typing import ArrayLike, NDArray

from envs.interactions import PairGeometry, pair_geometry
from envs.rendering import OverlayViewer
from envs.road import route_points
from envs.scenarios import AgentSpec, ScenarioSpec, resolve_scenario
from envs.spaces import AccelerationAction, AgentRowsObservation
from envs.track import Track
from envs.traffic import TrafficRoad
from envs.vehicles import EgoVehicle, ScriptedCar, scripted_class
from rs_gym import Agent, Path

__all__ = ["REWARD_TERMS", "RouteEnv"]

REWARD_TERMS = ("progress_reward", "collision_reward", "arrival_reward", "comfort_reward")
# highway-env keys that these environments do not use (their own spaces and vehicles).
_UNUSED_BASE_KEYS = ("observation", "action", "other_vehicles_type", "show_trajectories")


class RouteEnv(AbstractEnv):
    """Base of the rs-gym environments (see :class:`envs.intersection.IntersectionEnv`)."""

    SCENARIOS: ClassVar[Mapping[str, ScenarioSpec]] = {}
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    # -- configuration ---------------------------------------------------------------------

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """Return the default configuration (see the subclass docstrings for every key)."""
        config = super().default_config()
        for key in _UNUSED_BASE_KEYS:
            config.pop(key, None)
        config.update(
            {
                "scenario": next(iter(cls.SCENARIOS), None),  # name, ScenarioSpec or mapping
                "randomize": False,  # perturb starts/speeds within the spec's ranges
                "others_yield_to_ego": False,  # scripted agents react to the ego
                "simulation_frequency": 20,  # [Hz]
                "policy_frequency": 10,  # [Hz], must divide simulation_frequency
                "duration": 20.0,  # [s] time limit (truncation)
                "acceleration_range": (-6.0, 3.0),  # [m/s^2] action -1 and +1
                "observation_center": (0.0, 0.0),  # [m] subtracted from observed positions
                "observation_position_scale": 120.0,  # [m]
                "observation_speed_scale": 20.0,  # [m/s]
                "observation_flatten": False,  # (rows, 7) or flat (rows * 7,)
                "progress_reward": 1.0,  # per unit of progress (1 = start to goal)
                "collision_reward": -5.0,  # once, on collision
                "arrival_reward": 1.0,  # once, on reaching the goal
                "comfort_reward": -0.02,  # per step, times the comfort cost in [0, 1]
                "comfort_acceleration_scale": 3.0,  # [m/s^2] acceleration of cost 0.5
                "comfort_jerk_scale": 10.0,  # [m/s^3] jerk of cost 0.5
                "view_center": (0.0, 0.0),  # [m] fixed view centre, None follows the ego
                "screen_width": 600,  # [px]
                "screen_height": 600,  # [px]
                "centering_position": (0.5, 0.5),
                "scaling": 4.5,  # [px/m]
            }
        )
        return config

    def configure(self, config: Mapping[str, Any] | None) -> None:
        """Validate and apply a (partial) configuration.

        Args:
            config: Keys to change; every key must be one of :meth:`default_config`'s.

        Raises:
            ValueError: On an unknown key (the message lists the valid ones), an unknown
                scenario name, an invalid scenario spec or an invalid value.
        """
        config = dict(config or {})
        valid = self.default_config()
        unknown = sorted(set(config) - set(valid))
        if unknown:
            raise ValueError(
                f"{type(self).__name__}: unknown config keys {unknown}; valid: "
                + ", ".join(sorted(valid))
            )
        merged = {**self.config, **config}
        self._validate(merged)
        super().configure(config)

    def _validate(self, config: Mapping[str, Any]) -> None:
        name = type(self).__name__
        sim, policy = config["simulation_frequency"], config["policy_frequency"]
        if not (isinstance(sim, int) and isinstance(policy, int) and 0 < policy <= sim):
            raise ValueError(
                f"{name}: simulation_frequency and policy_frequency must be positive integers"
                f" with policy <= simulation, got {sim!r}, {policy!r}"
            )
        if sim % policy:
            raise ValueError(
                f"{name}: policy_frequency ({policy}) must divide simulation_frequency ({sim})"
            )
        if policy < 5:
            raise ValueError(f"{name}: policy_frequency must be >= 5 Hz, got {policy}")
        try:
            a_min, a_max = (float(a) for a in config["acceleration_range"])
        except (TypeError, ValueError):
            raise ValueError(
                f"{name}: acceleration_range must be (a_min, a_max), got"
                f" {config['acceleration_range']!r}"
            ) from None
        if not (np.isfinite(a_min) and np.isfinite(a_max) and a_min < 0.0 < a_max):
            raise ValueError(
                f"{name}: acceleration_range must satisfy a_min < 0 < a_max, got"
                f" {config['acceleration_range']!r}"
            )
        positive = (
            "duration",
            "observation_position_scale",
            "observation_speed_scale",
            "comfort_acceleration_scale",
            "comfort_jerk_scale",
        )
        numeric = (*REWARD_TERMS,)
        for key in positive + numeric:
            value = config[key]
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            ok = ok and np.isfinite(value) and (key in numeric or value > 0)
            if not ok:
                kind = "a finite number" if key in numeric else "a positive finite number"
                raise ValueError(f"{name}: {key} must be {kind}, got {value!r}")
        for key in ("randomize", "others_yield_to_ego", "observation_flatten"):
            if not isinstance(config[key], (bool, np.bool_)):
                raise ValueError(f"{name}: {key} must be a bool, got {config[key]!r}")
        spec = resolve_scenario(config["scenario"], self.SCENARIOS)
        network = self._network()
        for agent in (spec.ego, *spec.others):
            try:
                route_points(network, agent.route)
            except ValueError as exc:
                where = f"{name}: scenario {spec.name!r}, agent {agent.id!r}"
                raise ValueError(f"{where}: {exc}") from None
        self._scenario = spec

    # -- hooks of the subclasses -----------------------------------------------------------

    def _make_network(self) -> RoadNetwork:
        """Return the road network of the environment."""
        raise NotImplementedError

    def _network(self) -> RoadNetwork:
        network = getattr(self, "_network_cache", None)
        if network is None:
            network = self._network_cache = self._make_network()
        return network

    # -- spaces ----------------------------------------------------------------------------

    def define_spaces(self) -> None:
        """Set the action and observation types and spaces from the config."""
        self.action_type = AccelerationAction(self, self.config["acceleration_range"])
        self.observation_type = AgentRowsObservation(
            self,
            n_rows=len(self._scenario.agent_ids),
            center=self.config["observation_center"],
            position_scale=self.config["observation_position_scale"],
            speed_scale=self.config["observation_speed_scale"],
            flatten=self.config["observation_flatten"],
        )
        # keep the space objects while they do not change, so a seeded action space stays
        # seeded across resets (highway-env rebuilds them twice per reset)
        action_space, observation_space = self.action_type.space(), self.observation_type.space()
        if self.action_space != action_space:
            self.action_space = action_space
        if self.observation_space != observation_space:
            self.observation_space = observation_space

    def update_metadata(self, video_real_time_ratio: int = 1) -> None:
        """Set this instance's ``metadata["render_fps"]`` (never the class's dict)."""
        frames = (
            self.config["simulation_frequency"]
            if self._record_video_wrapper
            else self.config["policy_frequency"]
        )
        self.metadata = {**type(self).metadata, "render_fps": video_real_time_ratio * frames}

    # -- scene -----------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset the scene (highway-env's ``reset``, without sampling the action space).

        Args:
            seed: Seed of ``np_random`` (the only source of randomness).
            options: ``{"config": {...}}`` reconfigures the env first.

        Returns:
            ``(observation, info)``.
        """
        gym.Env.reset(self, seed=seed, options=options)
        if options and "config" in options:
            self.configure(options["config"])
        self.update_metadata()
        self.define_spaces()
        self.time = self.steps = 0
        self.done = False
        self._reset()
        obs = self.observation_type.observe()
        info = self._info(obs)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def _route(self, route: tuple[str, ...]) -> tuple[Path, Track]:
        cache = self.__dict__.setdefault("_route_cache", {})
        if route not in cache:
            path = Path(route_points(self._network(), route))
            cache[route] = (path, Track(path))
        return cache[route]

    def _pair(self, spec_i: AgentSpec, spec_j: AgentSpec) -> tuple[PairGeometry, PairGeometry]:
        cache = self.__dict__.setdefault("_pair_cache", {})
        key = (spec_i.route, spec_i.kind, spec_j.route, spec_j.kind)
        if key not in cache:
            cls_i, cls_j = scripted_class(spec_i.kind), scripted_class(spec_j.kind)
            cache[key] = pair_geometry(
                self._route(spec_i.route)[0],
                (cls_i.LENGTH, cls_i.WIDTH),
                self._route(spec_j.route)[0],
                (cls_j.LENGTH, cls_j.WIDTH),
            )
        return cache[key]

    def _draw(self, spec: AgentSpec) -> tuple[float, float, float]:
        """Return ``(start, speed, speed shift)``, randomized from ``np_random`` if asked."""
        start, shift = spec.start, 0.0
        if self.config["randomize"]:
            start += self.np_random.uniform(-spec.start_range, spec.start_range)
            shift = self.np_random.uniform(-spec.speed_range, spec.speed_range)
        return float(start), max(spec.speed + shift, 0.0), float(shift)

    def _reset(self) -> None:
        spec = self._scenario
        network = self._network()
        start, speed, _ = self._draw(spec.ego)
        ego = EgoVehicle(None, self._route(spec.ego.route)[1], start, speed, spec.ego.id)
        scripted = []
        for other in spec.others:
            start, speed, shift = self._draw(other)
            desired = other.speed if other.desired_speed is None else other.desired_speed
            cls = scripted_class(other.kind)
            scripted.append(
                cls(
                    None,
                    self._route(other.route)[1],
                    start,
                    speed,
                    other.id,
                    max(desired + shift, 0.0),
                    other.events,
                )
            )
        specs = {spec.ego.id: spec.ego, **{o.id: o for o in spec.others}}
        geometry: dict[tuple[str, str], PairGeometry] = {}
        ids = list(specs)
        for k, id_i in enumerate(ids):
            for id_j in ids[k + 1 :]:
                seen_i, seen_j = self._pair(specs[id_i], specs[id_j])
                geometry[(id_i, id_j)] = seen_i
                geometry[(id_j, id_i)] = seen_j
        self.road = TrafficRoad(
            network,
            ego,
            scripted,
            geometry,
            yield_to_ego=bool(self.config["others_yield_to_ego"]),
            dt=1.0 / self.config["simulation_frequency"],
            np_random=self.np_random,
        )
        self.controlled_vehicles = [ego]
        self._paths = {spec.ego.id: self._route(spec.ego.route)[0]}
        self._paths.update({o.id: self._route(o.route)[0] for o in spec.others})
        self._start_s = ego.s
        self._acceleration = 0.0
        self._jerk = 0.0
        self._progress = 0.0
        self._goal_reached = False
        self._overlay_state = None  # an overlay shows one state: cleared at every reset
        if self.viewer is not None:
            self.viewer.overlay = type(self.viewer.overlay)()

    # -- stepping --------------------------------------------------------------------------

    def _simulate(self, action: ArrayLike | None = None) -> None:
        ego: EgoVehicle = self.road.ego
        speed, s = ego.speed, ego.s
        super()._simulate(action)
        frequency = self.config["policy_frequency"]
        acceleration = (ego.speed - speed) * frequency
        self._jerk = (acceleration - self._acceleration) * frequency
        self._acceleration = acceleration
        self._progress = (ego.s - s) / (self._scenario.goal - self._start_s)
        self._goal_reached = self._goal_reached or ego.s >= self._scenario.goal

    def _comfort_cost(self) -> float:
        a = self._acceleration / self.config["comfort_acceleration_scale"]
        j = self._jerk / self.config["comfort_jerk_scale"]
        return float(min(0.5 * (a * a + j * j), 1.0))

    def _rewards(self, action: ArrayLike | None = None) -> dict[str, float]:
        return {
            "progress_reward": float(self._progress),
            "collision_reward": float(self.road.ego.crashed),
            "arrival_reward": float(self._goal_reached),
            "comfort_reward": self._comfort_cost(),
        }

    def _reward(self, action: ArrayLike | None = None) -> float:
        rewards = self._rewards(action)
        return float(sum(self.config[name] * value for name, value in rewards.items()))

    def _is_terminated(self) -> bool:
        return bool(self.road.ego.crashed or self._goal_reached)

    def _is_truncated(self) -> bool:
        return bool(self.time >= self.config["duration"] - 1e-9)

    def _info(self, obs: NDArray[np.float32], action: ArrayLike | None = None) -> dict[str, Any]:
        ego: EgoVehicle = self.road.ego
        return {
            "time": float(self.time),
            "speed": float(ego.speed),
            "acceleration": float(self._acceleration),
            "jerk": float(self._jerk),
            "crashed": bool(ego.crashed),
            "goal_reached": bool(self._goal_reached),
            "rewards": self._rewards(action),
            "agent_ids": self._scenario.agent_ids,
        }

    # -- what the filter and the planner see -----------------------------------------------

    def observed_vehicles(self) -> list[Vehicle]:
        """Return the vehicles in observation-row order (the ego first)."""
        return self.road.vehicles

    @property
    def agent_ids(self) -> tuple[str, ...]:
        """Agent ids in observation-row order."""
        return self._scenario.agent_ids

    @property
    def scenario(self) -> ScenarioSpec:
        """The scenario spec of the current episode."""
        return self._scenario

    @property
    def ego_acceleration(self) -> float:
        """The ego's current acceleration [m/s^2]: its speed change over the last policy step."""
        return float(self._acceleration)

    @property
    def ego_desired_speed(self) -> float:
        """The ego's desired speed in this scenario [m/s].

        The ego spec's ``desired_speed``, else its nominal (not randomized) initial speed: a
        property of the scenario, like a speed limit or the others' IDM desired speeds, that
        a planner can drive toward.
        """
        ego = self._scenario.ego
        return float(ego.desired_speed if ego.desired_speed is not None else ego.speed)

    def agents(self) -> tuple[Agent, list[Agent]]:
        """Return ``(ego, others)`` as :class:`rs_gym.Agent`, exactly what the filter takes.

        The paths are the routes sampled at reset (the same objects for the whole episode);
        ``s`` is each vehicle's arc length along its route (for the ego the projection of
        its position), ``speed`` its current speed.
        """
        ego, *others = self.road.vehicles
        return self._agent(ego), [self._agent(v) for v in others]

    def _agent(self, vehicle: EgoVehicle | ScriptedCar) -> Agent:
        kind = getattr(vehicle, "KIND", "car")
        return Agent(
            vehicle.agent_id,
            self._paths[vehicle.agent_id],
            s=float(vehicle.s),
            speed=max(float(vehicle.speed), 0.0),
            length=float(vehicle.LENGTH),
            width=float(vehicle.WIDTH),
            kind=kind,
        )

    def acceleration_to_action(self, acceleration: float) -> NDArray[np.float32]:
        """Return the action that commands ``acceleration`` [m/s^2] (clipped to the limits)."""
        return self.action_type.from_acceleration(acceleration)

    def action_to_acceleration(self, action: ArrayLike) -> float:
        """Return the acceleration [m/s^2] that ``action`` commands."""
        return self.action_type.to_acceleration(action)

    # -- rendering -------------------------------------------------------------------------

    def set_overlay(
        self,
        areas: Mapping[str, shapely.Geometry] | None = None,
        filtered: Iterable[str] = (),
    ) -> None:
        """Show reachability areas and filtered agents on the rendered frames.

        Args:
            areas: Polygon per agent id (e.g. ``ShadowingResult.areas``); None clears them.
            filtered: Ids to mark as filtered (e.g. ``ShadowingResult.filtered``).

        Raises:
            ValueError: If an id is not an agent of the scenario.
        """
        areas = dict(areas or {})
        filtered = tuple(filtered)
        unknown = sorted((set(areas) | set(filtered)) - set(self.agent_ids))
        if unknown:
            raise ValueError(f"set_overlay: unknown agent ids {unknown}; valid: {self.agent_ids}")
        self._overlay_state = (areas, filtered)
        if self.viewer is not None:
            self.viewer.overlay = type(self.viewer.overlay)(areas, filtered)

    def render(self) -> NDArray[np.uint8] | None:
        """Render a frame (``rgb_array``: an ``(H, W, 3)`` uint8 array; ``human``: a window)."""
        if self.render_mode is None:
            return super().render()
        if self.viewer is None:
            self.viewer = OverlayViewer(self)
            if self._overlay_state is not None:
                self.set_overlay(*self._overlay_state)
        return super().render()
