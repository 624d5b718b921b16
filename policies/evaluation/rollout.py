"""Running one episode of a policy in an rs-gym environment and recording it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, cast

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import rs_gym  # noqa: F401  (registers the environments)
from policies.base import SceneEnv
from policies.evaluation.records import EpisodeRecord
from policies.reference import ConstantSpeedPolicy
from policies.risk_maps import RiskMapsPolicy
from rs_gym.multipath import FilterResult
from rs_gym.registration import SHORT_NAMES, make, scenario_key
from rs_gym.shadowing import risk_shadowing
from rs_gym.wrappers import RiskShadowingObservation

__all__ = [
    "POLICIES",
    "SB3_PREFIX",
    "EpisodeSpec",
    "Predictor",
    "make_env",
    "make_policy",
    "run_episode",
    "simulator_bodies",
]


class Predictor(Protocol):
    """Anything with stable-baselines3's ``predict`` (hand-written agents, trained models)."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Return ``(action, state)``."""


#: The hand-written policies by name: the default system (``risk-maps``, ``risk-maps-shadowing``),
#: the paper's system (``...-paper``, :meth:`RiskMapsPolicy.paper`) and a reference.
POLICIES: dict[str, Callable[[gym.Env], Predictor]] = {
    "risk-maps": lambda env: RiskMapsPolicy(env, shadowing=False),
    "risk-maps-shadowing": lambda env: RiskMapsPolicy(env, shadowing=True),
    "risk-maps-paper": lambda env: RiskMapsPolicy.paper(env, shadowing=False),
    "risk-maps-shadowing-paper": lambda env: RiskMapsPolicy.paper(env, shadowing=True),
    "constant-speed": ConstantSpeedPolicy,
}


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode to run: where, with what, from which seed.

    Attributes:
        env: Short env name (``"intersection"``, ``"following"``, ``"dense"``) or a full
            gymnasium id.
        scenario: Scenario name of that env (for ``"dense"``: the ego route).
        policy: Policy name (a key of :data:`POLICIES`, or ``sb3:RUN_DIR`` for a trained
            model).
        seed: Reset seed.
        randomize: Perturb the scenario's starts and speeds (drawn from the seed).
        others_yield_to_ego: The scripted agents react to the ego too (default: they ignore
            it, and the ego alone must avoid them).
    """

    env: str
    scenario: str
    policy: str
    seed: int
    randomize: bool = False
    others_yield_to_ego: bool = False

    @property
    def env_id(self) -> str:
        """The gymnasium id."""
        return SHORT_NAMES.get(self.env, self.env)


SB3_PREFIX = "sb3:"


def make_env(spec: EpisodeSpec, render_mode: str | None = None) -> gym.Env:
    """Build the environment of an episode.

    For a trained model (``policy = "sb3:RUN_DIR"``) the observation settings the run was
    trained with are applied, and the env is wrapped as it was in training (e.g. with
    :class:`rs_gym.wrappers.RiskShadowingObservation`); see :mod:`policies.sb3`.
    """
    config: dict[str, Any] = {
        scenario_key(spec.env_id): spec.scenario,
        "randomize": spec.randomize,
        "others_yield_to_ego": spec.others_yield_to_ego,
    }
    run_dir = spec.policy[len(SB3_PREFIX) :] if spec.policy.startswith(SB3_PREFIX) else None
    if run_dir is not None:
        from policies import sb3

        config.update(sb3.observation_config(run_dir))
    env = make(spec.env_id, config=config, render_mode=render_mode)
    if run_dir is not None:
        env = sb3.wrap_for_run(env, run_dir)
    return env


def make_policy(name: str, env: gym.Env, *, trust_run: bool = False) -> Predictor:
    """Build the policy called ``name`` for ``env``: a key of :data:`POLICIES` or ``sb3:RUN``.

    Raises:
        ValueError: If the name is unknown (the message lists the valid ones).
    """
    if name.startswith(SB3_PREFIX):
        from policies import sb3

        return sb3.load_policy(name[len(SB3_PREFIX) :], env, trust=trust_run)
    if name not in POLICIES:
        raise ValueError(
            f"unknown policy {name!r}; valid: {', '.join(POLICIES)}, or {SB3_PREFIX}RUN_DIR"
        )
    return POLICIES[name](env)


def run_episode(
    spec: EpisodeSpec,
    *,
    policy: Predictor | None = None,
    env: gym.Env | None = None,
    frames: list[np.ndarray] | None = None,
    trust_run: bool = False,
) -> EpisodeRecord:
    """Run one episode and record every decision step.

    Args:
        spec: The episode.
        policy: The policy to drive (default: ``make_policy(spec.policy, env)``).
        env: The environment (default: ``make_env(spec)``; with ``frames``, an ``rgb_array``
            one).
        frames: If given, an ``rgb_array`` frame per step is appended, with the filter's
            reachability areas and filtered agents drawn when the policy keeps a
            ``last_result``.
        trust_run: For an ``sb3:RUN_DIR`` policy: load pickled content of its model file
            that cannot be rebuilt from the run's settings (``--trust-run``; default: such a
            file is refused, see :func:`policies.sb3.load_policy`).

    Returns:
        The :class:`policies.evaluation.records.EpisodeRecord`: one step per decision,
        starting at the reset state, plus the final state (filtered there too when the policy
        filters), and how the episode ended.
    """
    env = env if env is not None else make_env(spec, "rgb_array" if frames is not None else None)
    if policy is None:
        policy = make_policy(spec.policy, env, trust_run=trust_run)
    record = EpisodeRecord(spec.policy, spec.scenario, spec.seed)

    def add(info: dict[str, Any], state: tuple[FilterResult | None, tuple[str, ...]]) -> None:
        ego, others = cast(SceneEnv, env.unwrapped).agents()
        record.add(
            bodies=simulator_bodies(env),
            time=info["time"],
            speed=info["speed"],
            acceleration=info["acceleration"],
            jerk=info["jerk"],
            ego=ego,
            others=others,
            result=state[0],
            filtered=state[1],
        )

    observation, info = env.reset(seed=spec.seed)
    episode_start = True
    while True:
        action, _ = policy.predict(observation, episode_start=episode_start, deterministic=True)
        episode_start = False
        state = _filter_state(env, policy)
        add(info, state)
        if frames is not None:
            if state[0] is not None:
                cast(SceneEnv, env.unwrapped).set_overlay(state[0].areas, state[1])
            frames.append(cast(np.ndarray, env.render()))  # an rgb_array env: one frame
        observation, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    add(info, _filter_state(env, policy, final=True))
    record.collided = bool(info["crashed"])
    record.goal_reached = bool(info["goal_reached"])
    env.close()
    return record


def simulator_bodies(env: gym.Env) -> dict[str, NDArray[np.float64]] | None:
    """Return every vehicle's real footprint as the simulator has it, by agent id.

    The ``(4, 2)`` corners of highway-env's ``Vehicle.polygon()`` (its position and heading:
    the body the env's collision check uses) of each vehicle on the road that carries an
    ``agent_id`` (every vehicle of the rs-gym envs); None for an env without a road or
    without such ids (then the audit falls back to the filter's rectangles).
    """
    road = getattr(env.unwrapped, "road", None)
    vehicles = getattr(road, "vehicles", None)
    if not vehicles:
        return None
    bodies = {}
    for vehicle in vehicles:
        key = getattr(vehicle, "agent_id", None)
        if not isinstance(key, str):
            return None
        bodies[key] = np.array(vehicle.polygon()[:4], dtype=float)
    return bodies


def _filter_state(
    env: gym.Env, policy: Predictor, final: bool = False
) -> tuple[FilterResult | None, tuple[str, ...]]:
    """Return what the filter saw now and which agents the policy did not see.

    A trained model sees the filter through :class:`RiskShadowingObservation` (always
    current): the agents it did not see are the rows the wrapper blanked (``last_blanked``,
    with ``blank="out_of_reach"`` the out-of-reach ones only; an agent beyond the observed
    rows is not seen either way, so it is not counted as filtered). A hand-written
    agent keeps the result of its last decision and the ids its planner did not see
    (``last_filtered``, which its plan check may make smaller than the filter's); at the
    ``final`` state, after the last step, the filter runs once more with the agent's settings
    (there is no plan to check there).
    """
    layer = env
    while isinstance(layer, gym.Wrapper):
        if isinstance(layer, RiskShadowingObservation):
            return layer.last_result, layer.last_blanked if layer.last_result else ()
        layer = layer.env
    result = getattr(policy, "last_result", None)
    if result is None:
        return None, ()
    if final:
        ego, others = cast(SceneEnv, env.unwrapped).agents()
        result = risk_shadowing(ego, others, result.config)
        return result, result.filtered
    return result, tuple(getattr(policy, "last_filtered", result.filtered))
