"""The common environment: a scenario spec on a road network, on highway-env's ``AbstractEnv``.

:class:`RouteEnv` holds everything the intersection and following environments share: config
validation, building the scene from a :class:`~envs.scenarios.ScenarioSpec`, the spaces,
rewards, termination, ``info``, :meth:`RouteEnv.agents` for the filter and the planner, and
rendering with the risk shadowing overlay. Subclasses give the road network, the built-in
scenarios, the default config and the docs.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import fields
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import shapely
from highway_env import utils
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.kinematics import Vehicle
from numpy.typing import ArrayLike, NDArray

from envs.ego import DEFAULT_HORIZON, ego_speed_model
from envs.interactions import PairGeometry, pair_geometry
from envs.rendering import OverlayViewer
from envs.road import route_lanes, route_points
from envs.scenarios import AgentSpec, ScenarioSpec, ScriptedEvent, resolve_scenario
from envs.spaces import AccelerationAction, AgentRowsObservation, TargetSpeedAction
from envs.track import Track
from envs.traffic import TrafficRoad
from envs.vehicles import MAX_SPEED, EgoVehicle, ScriptedCar, scripted_class
from rs_gym import Agent, Path
from rs_gym.behaviour import BehaviourModel

__all__ = ["EPISODE_KEYS", "REWARD_TERMS", "RouteEnv"]

#: [m] How far before its route's first point an agent may start (the route runs on straight
#: behind it: the crowded scenes queue cars there, up to 61 m).
MAX_START_BEFORE = 200.0
REWARD_TERMS = ("progress_reward", "collision_reward", "arrival_reward", "comfort_reward")
# highway-env keys that these environments do not use (their own spaces and vehicles), with
# what to use instead (the message of the ValueError when a user sets one).
_UNUSED_BASE_KEYS = {
    "observation": (
        "the observation is fixed (one row per agent, see the env docstring); configure it with"
        " observation_center, observation_position_scale, observation_speed_scale and"
        " observation_flatten"
    ),
    "action": (
        "the action is always the ego's acceleration, Box(-1, 1, (1,)); set its limits with"
        " acceleration_range"
    ),
    "other_vehicles_type": (
        "the other agents are scripted (envs.vehicles.ScriptedCar, Truck); describe them in"
        " scenario"
    ),
    "show_trajectories": "trajectories are not drawn; use env.unwrapped.set_overlay()",
}
#: Config keys fixed for an episode: a change takes effect at the next ``reset()``.
EPISODE_KEYS = (
    "scenario",
    "randomize",
    "others_yield_to_ego",
    "simulation_frequency",
    "policy_frequency",
    "acceleration_range",
    "observation_center",
    "observation_position_scale",
    "observation_speed_scale",
    "observation_flatten",
    "neighbour_vehicles_connected_lanes",
)
# Keys the viewer reads when it is created: a change makes reset() close the viewer, so that
# the next render() opens one with the new values.
_VIEWER_KEYS = ("screen_width", "screen_height", "scaling", "centering_position")
_EVENT_FIELDS = tuple(f.name for f in fields(ScriptedEvent))


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_pair(value: Any) -> bool:
    """Whether ``value`` is two finite real numbers (a tuple, list or array)."""
    if isinstance(value, (str, bytes, Mapping)):
        return False
    try:
        items = list(value)
    except TypeError:
        return False
    return len(items) == 2 and all(_is_number(v) and math.isfinite(v) for v in items)


def _same(a: Any, b: Any) -> bool:
    """Equality of two config values that tolerates arrays (no ambiguous truth value)."""
    if a is b:
        return True
    if type(a) is not type(b):
        return False
    try:
        return bool(a == b)
    except (TypeError, ValueError):
        try:
            return bool(np.array_equal(np.asarray(a), np.asarray(b)))
        except (TypeError, ValueError):
            return False


def _snapshot(config: Mapping[str, Any]) -> dict[str, Any]:
    """Copy a config to detect later changes (a frozen ScenarioSpec is kept as it is)."""
    return {k: v if isinstance(v, ScenarioSpec) else copy.deepcopy(v) for k, v in config.items()}


def _check_event_mappings(value: Any) -> None:
    """Check the ``events`` of a scenario mapping before the spec dataclasses see them.

    ``AgentSpec`` turns every entry into a ``ScriptedEvent(**entry)``: a number or a mapping
    with the wrong fields would fail there with a ``TypeError`` that names no field.
    """
    if not isinstance(value, Mapping):
        return
    agents = [("ego", value.get("ego"))]
    others = value.get("others")
    if isinstance(others, Sequence) and not isinstance(others, (str, bytes)):
        agents += [(f"others[{k}]", other) for k, other in enumerate(others)]
    for where, agent in agents:
        if not isinstance(agent, Mapping) or "events" not in agent:
            continue
        who = f"scenario spec: agent {agent.get('id', where)!r} ({where})"
        events = agent["events"]
        if isinstance(events, (str, bytes, Mapping)) or not isinstance(events, Sequence):
            raise ValueError(
                f"{who}: events must be a list of ScriptedEvent or mappings with fields"
                f" {', '.join(_EVENT_FIELDS)}, got {events!r}"
            )
        for k, event in enumerate(events):
            if isinstance(event, ScriptedEvent):
                continue
            if not isinstance(event, Mapping):
                raise ValueError(
                    f"{who}: events[{k}] must be a ScriptedEvent or a mapping with fields"
                    f" {', '.join(_EVENT_FIELDS)}, got {event!r}"
                )
            keys = set(event)
            if keys != set(_EVENT_FIELDS):
                unknown, missing = (
                    sorted(keys - set(_EVENT_FIELDS)),
                    sorted(set(_EVENT_FIELDS) - keys),
                )
                raise ValueError(
                    f"{who}: events[{k}] needs exactly the fields {', '.join(_EVENT_FIELDS)}"
                    f" (unknown: {unknown}, missing: {missing})"
                )


class RouteEnv(AbstractEnv):
    """Base of the rs-gym environments (see :class:`envs.intersection.IntersectionEnv`).

    Input checks (each a ``ValueError`` that names the field, and where it can the fix):

    - actions (:meth:`step`): one finite number, shape ``(1,)`` or a scalar; NaN/inf, other
      shapes, ``None``, strings and booleans raise. Finite values outside ``[-1, 1]`` are
      clipped, with a ``UserWarning`` once per episode (:class:`envs.spaces.AccelerationAction`).
    - every config key of :meth:`default_config`: its type and range; unknown keys, and the
      highway-env keys these envs do not use (``observation``, ``action``,
      ``other_vehicles_type``, ``show_trajectories``), with what to use instead;
      ``manual_control=True`` is refused (no keyboard mapping for an acceleration).
    - custom scenarios: every route against the road network; a start (plus its
      ``start_range``) beyond the end of the route; a speed, desired speed or scripted-event
      target (plus ``speed_range``) above :data:`envs.vehicles.MAX_SPEED` (40 m/s); ``events``
      entries that are not ``ScriptedEvent`` or mappings of its fields; and, at every reset,
      agents whose footprints overlap at their (possibly randomized) starts, naming both. A
      start before the route's first node is allowed (the vehicle stands on the straight
      extension and drives onto the map).
    - the reset seed: None or an integer >= 0.

    highway-env conventions: ``env.unwrapped.config[key] = value`` then ``reset()`` works like
    ``configure()``: the changed config is validated at the next ``reset()`` (or ``step()``)
    and applied, the scenario, the spaces and (for a new screen size or scaling) the viewer
    rebuilt. Keys in :data:`EPISODE_KEYS` apply from the next reset, the others at once.
    The vehicles have ``lane_index``, ``lane`` and ``route`` (derived from their arc length,
    see :class:`envs.vehicles.OnRoute`), so ``lane_distance_to``, ``road.close_vehicles_to``
    and ``road.neighbour_vehicles`` work; :meth:`simplify` keeps every agent. Pickling and
    ``deepcopy`` leave the viewer out.
    """

    SCENARIOS: ClassVar[Mapping[str, ScenarioSpec]] = {}
    #: The config key that takes a scenario name (:func:`rs_gym.registration.scenario_key`).
    SCENARIO_KEY: ClassVar[str] = "scenario"
    # An instance attribute with a class default, as gymnasium declares it (not a ClassVar):
    # update_metadata gives each instance its own dict and never mutates this one.
    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self, config: dict[str, Any] | None = None, render_mode: str | None = None
    ) -> None:
        """Build the env (highway-env's ``AbstractEnv``), refusing an unknown render mode.

        Raises:
            ValueError: If ``render_mode`` is not None, ``"human"`` or ``"rgb_array"``.
        """
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            modes = ", ".join(repr(m) for m in self.metadata["render_modes"])
            raise ValueError(f"unknown render_mode {render_mode!r}; valid: None, {modes}")
        super().__init__(config, render_mode)

    # AbstractEnv's attributes that this class assigns (highway-env does not declare them).
    # road: a TrafficRoad (the dense env's: a FlowRoad); None before the first reset.
    road: Road
    time: float  # [s] since the reset
    viewer: OverlayViewer | None
    # Box(-1, 1, (1,)) for the acceleration; Discrete for the dense env's meta-action
    action_space: gym.spaces.Box | gym.spaces.Discrete
    action_type: AccelerationAction | TargetSpeedAction
    observation_space: gym.spaces.Box
    _overlay_state: tuple[dict[str, shapely.Geometry], tuple[str, ...]] | None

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

        The whole merged configuration is validated before anything is applied. Keys that
        define an episode (:data:`EPISODE_KEYS`: the scenario, the frequencies, the spaces)
        take effect at the next ``reset()``; the others (reward weights, ``duration``,
        rendering) at once.

        highway-env's convention of writing ``env.unwrapped.config[key] = value`` directly
        works too: the next ``reset()`` (or ``step()``, for a write during an episode)
        validates the changed configuration the same way and applies it.

        Args:
            config: Keys to change; every key must be one of :meth:`default_config`'s.

        Raises:
            ValueError: On an unknown key (the message lists the valid ones), an unknown
                scenario name, an invalid scenario spec or an invalid value (the message
                names the key).
        """
        config = dict(config or {})
        merged = {**self.config, **config}
        spec = self._validate(merged)
        super().configure(config)
        self._accept(spec)

    def _accept(self, spec: ScenarioSpec) -> None:
        """Record a validated config (and its scenario) as the one to use at the next reset."""
        self._checked_config = _snapshot(self.config)
        self._next_scenario = spec
        if getattr(self, "road", None) is None:  # no episode yet (highway-env's __init__)
            self._scenario = spec

    def _config_changed(self) -> bool:
        checked = getattr(self, "_checked_config", None)
        if checked is None or len(checked) != len(self.config):
            return True
        for key, value in self.config.items():  # once per step: a plain loop, identity first
            old = checked.get(key, checked)
            if value is not old and (old is checked or not _same(value, old)):
                return True
        return False

    def _check_config(self) -> None:
        """Validate ``self.config`` again if it was written to directly since the last check."""
        if self._config_changed():
            self._accept(self._validate(self.config))

    def _validate(self, config: Mapping[str, Any]) -> ScenarioSpec:
        """Validate a complete configuration and return its scenario spec.

        Raises:
            ValueError: Naming the first invalid key (and, for a scenario, the agent and its
                field).
        """
        name = type(self).__name__
        valid = self.default_config()
        unused = sorted(set(config) & set(_UNUSED_BASE_KEYS))
        if unused:
            key = unused[0]
            raise ValueError(
                f"{name}: config key {key!r} is a highway-env key that rs-gym environments do"
                f" not use: {_UNUSED_BASE_KEYS[key]}"
            )
        unknown = sorted(set(config) - set(valid))
        if unknown:
            raise ValueError(
                f"{name}: unknown config keys {unknown}; valid: " + ", ".join(sorted(valid))
            )
        missing = sorted(set(valid) - set(config))
        if missing:
            raise ValueError(
                f"{name}: config keys {missing} are missing (deleted from env.config?); restore"
                f" them, e.g. from {name}.default_config()"
            )
        sim, policy = config["simulation_frequency"], config["policy_frequency"]
        if not (_is_int(sim) and _is_int(policy) and 0 < policy <= sim):
            raise ValueError(
                f"{name}: simulation_frequency and policy_frequency must be positive integers"
                f" with policy <= simulation, got {sim!r}, {policy!r}"
            )
        if sim % policy:
            raise ValueError(
                f"{name}: policy_frequency ({policy}) must divide simulation_frequency ({sim})"
            )
        lowest = self._min_policy_frequency(config)
        if policy < lowest:
            raise ValueError(
                f"{name}: policy_frequency must be >= {lowest} Hz"
                f"{self._policy_frequency_hint(config)}, got {policy}"
            )
        a_range = config["acceleration_range"]
        if not _is_pair(a_range) or not a_range[0] < 0.0 < a_range[1]:
            raise ValueError(
                f"{name}: acceleration_range must be (a_min, a_max), finite numbers with"
                f" a_min < 0 < a_max, got {a_range!r}"
            )
        positive = (
            "duration",
            "observation_position_scale",
            "observation_speed_scale",
            "comfort_acceleration_scale",
            "comfort_jerk_scale",
            "scaling",
        )
        numeric = (*REWARD_TERMS,)
        for key in positive + numeric:
            value = config[key]
            ok = _is_number(value) and math.isfinite(value) and (key in numeric or value > 0)
            if not ok:
                kind = "a finite number" if key in numeric else "a positive finite number"
                raise ValueError(f"{name}: {key} must be {kind}, got {value!r}")
        for key in ("screen_width", "screen_height"):
            if not (_is_int(config[key]) and config[key] > 0):
                raise ValueError(
                    f"{name}: {key} must be a positive integer [px], got {config[key]!r}"
                )
        for key, none_ok in (
            ("observation_center", False),
            ("centering_position", False),
            ("view_center", True),
        ):
            value = config[key]
            if not ((none_ok and value is None) or _is_pair(value)):
                allowed = "None or " if none_ok else ""
                raise ValueError(
                    f"{name}: {key} must be {allowed}(x, y), two finite numbers, got {value!r}"
                )
        for key in (
            "randomize",
            "others_yield_to_ego",
            "observation_flatten",
            "render_agent",
            "real_time_rendering",
            "neighbour_vehicles_connected_lanes",
            "manual_control",
        ):
            if not isinstance(config[key], (bool, np.bool_)):
                raise ValueError(f"{name}: {key} must be a bool, got {config[key]!r}")
        offscreen = config["offscreen_rendering"]
        if not (offscreen is None or isinstance(offscreen, (bool, np.bool_))):
            raise ValueError(
                f"{name}: offscreen_rendering must be None or a bool, got {offscreen!r}"
            )
        if config["manual_control"]:
            raise ValueError(
                f"{name}: manual_control=True is not supported: highway-env's keyboard control"
                " knows only its own action types, and the ego would keep its last command;"
                " leave it False and send accelerations with step()"
            )
        return self._validate_scenario(config)

    def _min_policy_frequency(self, config: Mapping[str, Any]) -> int:
        """Return the lowest ``policy_frequency`` [Hz] the config allows (a hook).

        5 Hz: the action is an acceleration held for the whole policy step, so a slower
        policy would hold a command for longer than a driver would (and the comfort metrics
        are computed at the policy rate). A subclass whose action is tracked by a controller
        every simulation frame (the dense env's discrete meta-action) allows less.
        """
        return 5

    def _policy_frequency_hint(self, config: Mapping[str, Any]) -> str:
        """Return what to add to the message of a too low ``policy_frequency`` (a hook)."""
        return ""

    def _validate_scenario(self, config: Mapping[str, Any]) -> ScenarioSpec:
        """Validate ``config["scenario"]`` and return its spec.

        A hook: the dense intersection builds its ego-only spec from its own keys instead.

        Raises:
            ValueError: Naming the agent and its field.
        """
        _check_event_mappings(config["scenario"])
        spec = resolve_scenario(config["scenario"], self.SCENARIOS)
        for agent in (spec.ego, *spec.others):
            self._check_agent(spec, agent)
        return spec

    def _check_agent(self, spec: ScenarioSpec, agent: AgentSpec) -> None:
        """Check an agent of a spec against the env's road and speed bound."""
        where = f"{type(self).__name__}: scenario {spec.name!r}, agent {agent.id!r}"
        try:
            path = self._route(agent.route)[0]
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        if agent.start - agent.start_range < -MAX_START_BEFORE:
            raise ValueError(
                f"{where}: start ({agent.start} m - start_range {agent.start_range} m) lies"
                f" more than {MAX_START_BEFORE:g} m before the beginning of its route"
                f" ({' -> '.join(agent.route)}; a route runs on straight behind its first"
                " point, where queues may start); use a start within that"
            )
        if agent.start + agent.start_range > path.length:
            raise ValueError(
                f"{where}: start ({agent.start} m + start_range {agent.start_range} m) lies"
                f" beyond the end of its route ({path.length:.1f} m along"
                f" {' -> '.join(agent.route)}); use a start within the route"
            )
        speeds = [("speed", agent.speed + agent.speed_range)]
        if agent.desired_speed is not None:
            speeds.append(("desired_speed", agent.desired_speed + agent.speed_range))
        speeds += [
            (f"events[{k}].until_speed", event.until_speed) for k, event in enumerate(agent.events)
        ]
        for field, value in speeds:
            if value > MAX_SPEED:
                extra = f" (with speed_range {agent.speed_range})" if agent.speed_range else ""
                raise ValueError(
                    f"{where}: {field} {value} m/s{extra} exceeds the bound of {MAX_SPEED:g} m/s"
                    " (envs.vehicles.MAX_SPEED, highway-env's Vehicle.MAX_SPEED)"
                )

    def _check_spawn(self, spec: ScenarioSpec, vehicles: Sequence[Vehicle]) -> None:
        """Raise if two vehicles overlap at reset (they would crash in the first frame)."""
        positions = np.array([v.position for v in vehicles])
        radius = np.array([v.diagonal / 2 for v in vehicles])
        distance = np.linalg.norm(positions[:, None] - positions[None], axis=-1)
        close = np.argwhere(np.triu(distance <= radius[:, None] + radius[None], k=1))
        zero = np.zeros(2)
        for i, j in close:
            a, b = vehicles[i], vehicles[j]
            if not utils.are_polygons_intersecting(a.polygon(), b.polygon(), zero, zero)[0]:
                continue
            hint = (
                " (randomize=True: reduce their start_range, or move them apart)"
                if self.config["randomize"]
                else "; move their starts apart"
            )
            raise ValueError(
                f"{type(self).__name__}: scenario {spec.name!r}: agents {a.agent_id!r} (at"
                f" {a.s:.2f} m along its route) and {b.agent_id!r} (at {b.s:.2f} m along its"
                f" route) overlap at reset{hint}"
            )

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
        self.action_type = self._make_action_type()
        self.observation_type = self._make_observation_type()
        # keep the space objects while they do not change, so a seeded action space stays
        # seeded across resets (highway-env rebuilds them twice per reset)
        action_space, observation_space = self.action_type.space(), self.observation_type.space()
        if self.action_space != action_space:
            self.action_space = action_space
        if self.observation_space != observation_space:
            self.observation_space = observation_space

    def _make_action_type(self) -> AccelerationAction | TargetSpeedAction:
        """Return the action type of the config (a hook): the ego's acceleration here."""
        return AccelerationAction(self, self.config["acceleration_range"])

    def _make_observation_type(self) -> AgentRowsObservation:
        """Return the observation type of the config (a hook): the agent rows, absolute."""
        return AgentRowsObservation(
            self,
            n_rows=self._observation_rows(),
            center=self.config["observation_center"],
            position_scale=self.config["observation_position_scale"],
            speed_scale=self.config["observation_speed_scale"],
            flatten=self.config["observation_flatten"],
        )

    def _observation_rows(self) -> int:
        """Return the observation's row count: one per agent of the scenario, ego first."""
        return len(self._scenario.agent_ids)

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

        The configuration is validated again if it changed since the last check (also by
        direct writes to ``env.unwrapped.config``), and the scenario, the spaces and the
        viewer are rebuilt from it. If the observation space changes (another scenario with
        another number of agents, ``observation_flatten``), ``env.observation_space`` and
        wrappers that forward it (``gym.make``'s, :class:`rs_gym.wrappers.RiskShadowingObservation`)
        show the new space, but wrappers that copied the space when they were built
        (``FlattenObservation``, ``FrameStackObservation``, vector envs, a trained model) still
        hold the old one: rebuild them after such a change.

        Args:
            seed: Seed of ``np_random`` (the only source of randomness): None or an integer
                >= 0.
            options: ``{"config": {...}}`` reconfigures the env first.

        Returns:
            ``(observation, info)``.

        Raises:
            ValueError: On an invalid seed, an invalid configuration (naming the key) or a
                scenario whose agents overlap at their (possibly randomized) starts (naming
                both).
        """
        if seed is not None and not (_is_int(seed) and seed >= 0):
            raise ValueError(
                f"reset(seed={seed!r}): seed must be None or an integer >= 0 (gymnasium seeds"
                " numpy's generator, which takes no negative seeds)"
            )
        if options is not None and not (
            isinstance(options, Mapping) and set(options) <= {"config"}
        ):
            raise ValueError(
                f"reset(options={options!r}): options must be None or a dict with at most the"
                ' key "config" (a dict of config keys to change), e.g. options={"config":'
                ' {"duration": 30}}'
            )
        gym.Env.reset(self, seed=None if seed is None else int(seed), options=options)
        if options and "config" in options:
            self.configure(options["config"])
        self._check_config()
        self._scenario = self._next_scenario
        self._frequencies = (
            int(self.config["simulation_frequency"]),
            int(self.config["policy_frequency"]),
        )
        self._refresh_viewer()
        self.update_metadata()
        self.define_spaces()
        self.time = self.steps = 0
        self.done = False
        self._events = (False, False)  # (collision, arrival) on the latest step: none yet
        try:
            self._reset()
        except ValueError:
            self.road = None  # no half-built episode: step() asks for a new reset
            raise
        obs = self.observation_type.observe()
        info = self._info(obs)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def _refresh_viewer(self) -> None:
        """Close the viewer if a key it reads at creation changed (reopened by render())."""
        if self.viewer is None:
            return
        created = getattr(self, "_viewer_config", None)
        if created is None or any(
            not _same(self.config[k], created[k]) for k in (*_VIEWER_KEYS, "offscreen_rendering")
        ):
            self.viewer.close()
            self.viewer = None

    def _route(self, route: tuple[str, ...]) -> tuple[Path, Track]:
        cache = self.__dict__.setdefault("_route_cache", {})
        if route not in cache:
            network = self._network()
            path = Path(route_points(network, route))
            cache[route] = (path, Track(path, route_lanes(network, route, path)))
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
        self._check_spawn(spec, [ego, *scripted])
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
            neighbour_vehicles_connected_lanes=bool(
                self.config["neighbour_vehicles_connected_lanes"]
            ),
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

    def step(
        self, action: ArrayLike
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Apply an action for one policy step (highway-env's ``step``, with checks).

        Args:
            action: The ego's acceleration command (see
                :class:`envs.spaces.AccelerationAction`: one finite number, clipped into
                ``[-1, 1]`` with a warning once per episode).

        Returns:
            ``(observation, reward, terminated, truncated, info)``.

        Raises:
            ValueError: If the action is not one finite number (the message names the
                action), or ``env.unwrapped.config`` was changed to an invalid value.
        """
        if self.road is None:
            raise RuntimeError(
                f"{type(self).__name__}.step(): no episode (the last reset() failed); call reset()"
            )
        self.action_type.check(action, warn=True)
        self._check_config()
        self.time += 1 / self._frequencies[1]
        # arrival and collision are paid once, on the step they happen (a step() after the
        # episode ended without reset() pays neither again)
        ended = (bool(self.road.ego.crashed), bool(self._goal_reached))
        self._simulate(action)
        self._events = (
            bool(self.road.ego.crashed) and not ended[0],
            bool(self._goal_reached) and not ended[1],
        )
        obs = self.observation_type.observe()
        reward = self._reward(action)
        terminated = self._is_terminated()
        truncated = self._is_truncated()
        info = self._info(obs, action)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def _simulate(self, action: ArrayLike | None = None) -> None:
        """Run the frames of one policy step (highway-env's ``_simulate``).

        The frequencies are the episode's (fixed at reset), so that a config write during an
        episode cannot desynchronise the frames from the road's time step.
        """
        ego: EgoVehicle = self.road.ego
        speed, s = ego.speed, ego.s
        simulation, frequency = self._frequencies
        frames = int(simulation // frequency)
        for frame in range(frames):
            if action is not None and self.steps % frames == 0:
                self.action_type.act(action)
            self.road.act()
            self.road.step(1 / simulation)
            self.steps += 1
            if frame < frames - 1:  # the last frame is rendered by render() as usual
                self._automatic_rendering()
        self.enable_auto_render = False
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
            "collision_reward": float(self._events[0]),
            "arrival_reward": float(self._events[1]),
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

    def __getstate__(self) -> dict[str, Any]:
        """Pickle without the viewer (pygame surfaces), as ``deepcopy`` does in highway-env.

        The unpickled env renders again with a new viewer on its next ``render()``.
        """
        state = self.__dict__.copy()
        state["viewer"] = None
        state["_record_video_wrapper"] = None
        return state

    def change_vehicles(self, vehicle_class_path: str) -> RouteEnv:
        """Not supported: the other agents are scripted along their routes.

        highway-env's ``change_vehicles`` replaces every other vehicle by
        ``vehicle_class.create_from(v)`` (e.g. an ``IDMVehicle``), which drops the route
        (``track``), the scripted behaviour of :class:`envs.traffic.TrafficRoad` and the agent
        ids the filter and the observation rows rely on.

        Raises:
            NotImplementedError: Always, naming what to do instead.
        """
        raise NotImplementedError(
            f"{type(self).__name__}.change_vehicles({vehicle_class_path!r}) is not supported:"
            " the other agents are scripted vehicles on their routes (envs.vehicles.ScriptedCar,"
            " driven by envs.traffic.TrafficRoad); change their behaviour through the scenario"
            " (config['scenario'] / ScenarioSpec) or the traffic config instead"
        )

    def simplify(self) -> RouteEnv:
        """Return a copy of the environment (highway-env's ``simplify``, keeping every agent).

        highway-env's version keeps only the vehicles within ``PERCEPTION_DISTANCE`` and
        re-sorts them by lane distance; here the observation has one row per scenario agent
        in scenario order (``info["agent_ids"]``), so removing or reordering vehicles would
        break that mapping. The scenes are small: the copy keeps all of them, in order.
        """
        return copy.deepcopy(self)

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
        its position), ``speed`` its current speed and ``acceleration`` the one applied over
        the last simulation frame (what a behaviour model with ``keep_acceleration`` keeps).
        """
        ego, *others = self.road.vehicles
        return self._agent(ego), [self._agent(v) for v in others]

    def ego_speed_model(self, horizon: float = DEFAULT_HORIZON) -> BehaviourModel:
        """Return the speed hypotheses that bound every motion a policy can give the ego.

        :func:`envs.ego.ego_speed_model` (the one rule, shared with the stock envs): the
        action type's hardest acceleration and braking and its top speed. What
        :class:`rs_gym.wrappers.RiskShadowingObservation` reads for its default, sound ego.

        Args:
            horizon: The filter's horizon [s] (an ego without a top speed gains at most
                ``speed_up * horizon`` within it).
        """
        return ego_speed_model(self, horizon=horizon)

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
            acceleration=float(vehicle.applied_acceleration),
            body_margin=float(getattr(vehicle, "body_margin", 0.0)),  # the ego's slant
        )

    def acceleration_to_action(
        self, acceleration: float
    ) -> NDArray[np.float32] | NDArray[np.int64]:
        """Return the action that commands ``acceleration`` [m/s^2] (clipped to the limits).

        With the dense env's discrete action, the index (a 0-d integer array) of the target
        speed nearest to the one at which its controller commands ``acceleration`` now.
        """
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
        valid = self._overlay_ids()
        unknown = sorted((set(areas) | set(filtered)) - set(valid))
        if unknown:
            raise ValueError(f"set_overlay: unknown agent ids {unknown}; valid: {valid}")
        self._overlay_state = (areas, filtered)
        if self.viewer is not None:
            self.viewer.overlay = type(self.viewer.overlay)(areas, filtered)

    def _overlay_ids(self) -> tuple[str, ...]:
        """Ids that :meth:`set_overlay` accepts: the agents of the scenario."""
        return self.agent_ids

    def render(self) -> NDArray[np.uint8] | None:
        """Render a frame (``rgb_array``: an ``(H, W, 3)`` uint8 array; ``human``: a window)."""
        if self.render_mode is None:
            return super().render()
        if self.viewer is None:
            self.viewer = OverlayViewer(self)
            self._viewer_config = _snapshot(
                {k: self.config[k] for k in (*_VIEWER_KEYS, "offscreen_rendering")}
            )
            if self._overlay_state is not None:
                self.set_overlay(*self._overlay_state)
        return super().render()
