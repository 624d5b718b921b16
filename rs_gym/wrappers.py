"""Gymnasium wrapper that applies risk shadowing to an environment's observations.

This is the only module of ``rs_gym`` that imports gymnasium. It works on any environment
whose unwrapped env offers ``agents() -> (ego, others)`` as :class:`rs_gym.Agent` objects and
reports ``info["agent_ids"]`` (the agent id of every observation row, ego first), with one
row per agent and its presence flag in column 0, as a ``(rows, features)`` array or flattened
row by row to ``(rows * features,)`` (the rs-gym environments do all of this). An env without
``agents()`` (a stock highway-env env) can be wrapped by passing the two readings as callables,
``RiskShadowingObservation(env, agents=..., row_ids=...)``; ``envs.stock.wrap(env)`` does so for
highway-env's ``Kinematics`` observations.

Wrapper order: "an all-zero row means absent" and the presence column (1 present, 0 blanked)
hold for the observations this wrapper returns; a wrapper placed after it (outside it) that
shifts or rescales values breaks them. ``NormalizeObservation(RiskShadowingObservation(env))``
subtracts a running mean, so the blanked rows become non-zero and filtered agents look present.
The rs-gym observations are already scaled into ``[-1, 1]`` (``observation_position_scale``,
``observation_speed_scale``), so the recommended stack has no normaliser:

- ``RiskShadowingObservation(env)`` directly on the ``gym.make`` env; ``FlattenObservation``
  may go on either side, ``FrameStackObservation`` outside (this wrapper needs agent rows);
- if you must normalise, normalise INSIDE, ``RiskShadowingObservation(NormalizeObservation(env))``:
  blanked rows are then exact zeros, but a normalised presence column no longer reads 1 for a
  present agent (a constant column normalises to about 0), so read presence from
  ``info["filtered"]``, which is the truth in every order.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, Literal, Protocol, SupportsFloat, cast, get_args

import gymnasium as gym
import numpy as np

from rs_gym.agent import Agent
from rs_gym.behaviour import BehaviourModel
from rs_gym.config import ShadowingConfig
from rs_gym.multipath import HypothesesResult, risk_shadowing_hypotheses
from rs_gym.pipeline import PipelineConfig
from rs_gym.shadowing import ShadowingResult, risk_shadowing

__all__ = [
    "BLANK_MODES",
    "CONSTANT_SPEED_EGO",
    "BlankMode",
    "RiskShadowingObservation",
    "sound_config",
]

#: Which agents' rows the wrapper blanks (its ``blank`` argument).
BlankMode = Literal["filtered", "out_of_reach", "random"]
BLANK_MODES: tuple[str, ...] = get_args(BlankMode)
#: ``ego_behaviour`` of the paper's ego: constant speed along its path (a planner that follows
#: its own plan; not a learned policy, see :class:`RiskShadowingObservation`).
CONSTANT_SPEED_EGO = "constant_speed"


def sound_config() -> ShadowingConfig:
    """Return the filter settings of the wrapper's sound default.

    The hand-written agent's filter (:meth:`rs_gym.pipeline.PipelineConfig.default`: its
    rear-end rule and its filter behaviour model, ``PipelineConfig.filter_behaviour``: queued
    agents pull away, observed accelerations are kept, moving agents may speed up, waiting ones
    pull away), so the wrapper and the agent share one definition of "what can reach the ego";
    plus ``expiring_shadows``: a policy may wait at its stop line for longer than the agent's
    plans do, and a car held up by a truck drives on once the truck has left its way (the
    agent's stop check does the same when its plan stops).
    """
    pipeline = PipelineConfig.default()
    assert pipeline.filter is not None  # the default system filters
    return dataclasses.replace(
        pipeline.filter, behaviour=pipeline.filter_behaviour, expiring_shadows=True
    )


class _SupportsAgents(Protocol):
    """An unwrapped environment that offers its agents (checked in the wrapper's ``__init__``)."""

    def agents(self) -> tuple[Agent, Sequence[Agent]]:
        """Return ``(ego, others)`` as :class:`rs_gym.Agent` objects."""
        ...


class _SupportsEgoModel(Protocol):
    """An unwrapped environment that bounds what any policy can do to its ego's speed."""

    def ego_speed_model(self, horizon: float = ...) -> BehaviourModel:
        """Return the ego's speed hypotheses (``envs.ego.ego_speed_model``)."""
        ...


class RiskShadowingObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Blank the observation rows of the agents that risk shadowing filters out.

    After every ``reset`` and ``step`` the wrapper filters ``env.unwrapped.agents()`` and sets
    the rows of the filtered agents to zero (presence 0, every feature 0), as if those agents
    were not there. The ego's row is never touched. ``info["filtered"]`` lists the filtered
    ids (in observation-row order) and ``last_result`` keeps the filter's result for plots,
    overlays and the audit. The observation space is unchanged (an all-zero row must be
    inside it).

    **Sound for any policy (the default, ``ego_behaviour="auto"``).** The policy reading the
    observation is unknown to the filter: it may stop, wait at its stop line and then
    accelerate as hard as the env allows. So the ego is not predicted at constant speed. Its
    hypotheses come from the env's action space (``env.unwrapped.ego_speed_model()``, i.e.
    :func:`envs.ego.ego_speed_model`, the same rule as for stock highway-env envs): full
    acceleration from the current speed up to the top speed, full braking, constant speed.
    The ego's area runs to the furthest of them and is never cut at a collision point
    (:func:`rs_gym.multipath.risk_shadowing_hypotheses` with ``ego_stops=False``: a policy may
    wait until a blocker has left and drive on), so it holds every position the ego can reach
    within the horizon, whatever the actions. The other agents get the hand-written agent's
    filter model (:func:`sound_config`). An agent blanked by this wrapper cannot come within
    ``d_thr`` of the ego under its hypotheses, however the policy drives (property test:
    ``tests/test_wrapper_soundness.py``). ``ego_behaviour`` may also be a
    :class:`rs_gym.behaviour.BehaviourModel` of the ego given by hand.

    **The paper's ego (``ego_behaviour="constant_speed"``,** :data:`CONSTANT_SPEED_EGO`): the
    ego at its current speed and its area cut at its first collision point, every other
    agent at constant speed (``ShadowingConfig()`` unless ``config`` says otherwise),
    :func:`rs_gym.risk_shadowing` (with a config that combines a behaviour model with
    expiring shadows, which that function does not lift, the hypotheses filter with the ego
    at constant speed). That is the paper's filter, meant for a planner that
    follows its own plan (the hand-written agent re-runs it at its plan's top speed). It is
    NOT sound for a learned policy: measured on the dense intersection, a policy that stands
    at its stop line saw 99 % of the crossing and oncoming vehicles near the junction
    blanked (README, RL section).

    With ``blank="out_of_reach"`` only the agents filtered for the reason ``"out_of_reach"``
    (filtered even alone with the ego) are blanked; shadowed agents (filtered only because a
    third agent's collision point ends their reachability area) stay visible. This is a
    pairwise reach filter, the ablation without the group interactions. ``info["filtered"]``
    and ``last_result`` are the same in both modes (the filter's full verdict);
    ``last_blanked`` holds the ids whose rows were blanked at the last ``reset``/``step``,
    i.e. what the policy did not see.

    With ``blank="random"`` (the matched random mask, a control for RL comparisons) the
    wrapper blanks as many observed rows as ``"filtered"`` would, but chosen uniformly at
    random among the observed other agents: the same amount of hidden information, without
    the filter's choice. The draws come from the wrapper's own generator, seeded by
    ``reset(seed=...)`` (the env's own random stream is not touched, so the traffic is the
    same as in the other modes).

    Args:
        env: The environment to wrap.
        config: Settings of the filter; defaults to :func:`sound_config` (and to
            ``ShadowingConfig()`` with ``ego_behaviour="constant_speed"``).
        blank: Which rows to blank: ``"filtered"`` (default, every filtered agent),
            ``"out_of_reach"`` (only the agents out of reach even alone with the ego) or
            ``"random"`` (as many observed rows as ``"filtered"``, at random).
        ego_behaviour: What the ego may do: ``"auto"`` (default: the bounds of the env's
            action space, read once here from ``env.unwrapped.ego_speed_model``), a
            :class:`rs_gym.behaviour.BehaviourModel`, or ``"constant_speed"`` (the paper's).
        agents: Optional callable returning ``(ego, others)`` for the current state, used
            instead of ``env.unwrapped.agents()`` (for envs without that method, e.g. stock
            highway-env envs through ``envs.stock``). Called once per ``reset``/``step``,
            after the inner env has returned.
        row_ids: Optional callable returning the agent id of every observation row (``None``
            for an empty row), used instead of ``info["agent_ids"]``; when given, the wrapper
            also writes that list to ``info["agent_ids"]``. Neither callable is recorded in
            the env spec's constructor arguments (they belong to one env instance).

    Attributes:
        ego_behaviour: The ego's model (None: constant speed, the paper's ego).

    Raises:
        ValueError: If the environment does not offer ``agents()`` (and no ``agents``
            callable is given), its observation space is not a 1-D or 2-D ``Box`` that
            contains all-zero rows, ``blank`` is not one of :data:`BLANK_MODES`, or
            ``ego_behaviour="auto"`` on an env that does not bound its ego
            (no ``ego_speed_model``).

    Examples:
        >>> import gymnasium as gym
        >>> import rs_gym
        >>> from rs_gym.wrappers import RiskShadowingObservation
        >>> paper = RiskShadowingObservation(
        ...     gym.make("rs_gym/intersection-v0"), ego_behaviour="constant_speed"
        ... )
        >>> obs, info = paper.reset(seed=0)
        >>> "car" in info["filtered"]  # the truck shadows the fast car
        True
        >>> float(abs(obs[info["agent_ids"].index("car")]).sum())
        0.0
        >>> reach = RiskShadowingObservation(
        ...     gym.make("rs_gym/intersection-v0"), blank="out_of_reach",
        ...     ego_behaviour="constant_speed",
        ... )
        >>> obs, info = reach.reset(seed=0)
        >>> reach.last_result.reason["car"], "car" in info["filtered"]  # shadowed: kept
        ('shadowed', True)
        >>> float(obs[info["agent_ids"].index("car")][0])  # present
        1.0
        >>> sound = RiskShadowingObservation(gym.make("rs_gym/intersection-v0"))
        >>> obs, info = sound.reset(seed=0)  # the ego may do anything: the truck still
        >>> info["filtered"], sound.last_result.reason["car"]  # holds the car back
        (['car'], 'shadowed')
    """

    def __init__(
        self,
        env: gym.Env,
        config: ShadowingConfig | None = None,
        *,
        blank: BlankMode = "filtered",
        ego_behaviour: BehaviourModel | Literal["auto", "constant_speed"] = "auto",
        agents: Callable[[], tuple[Agent, Sequence[Agent]]] | None = None,
        row_ids: Callable[[], Sequence[str | None]] | None = None,
    ) -> None:
        if blank not in BLANK_MODES:
            raise ValueError(
                f"unknown blank mode {blank!r}; valid: {', '.join(repr(m) for m in BLANK_MODES)}"
            )
        gym.utils.RecordConstructorArgs.__init__(
            self, config=config, blank=blank, ego_behaviour=ego_behaviour
        )
        gym.ObservationWrapper.__init__(self, env)
        self._agents_fn = agents
        self._row_ids_fn = row_ids
        if agents is None and not callable(getattr(env.unwrapped, "agents", None)):
            unwrapped = type(env.unwrapped)
            made_from = getattr(env.spec, "id", None)
            ids = sorted(k for k in gym.registry if k.startswith("rs_gym/"))
            raise ValueError(
                f"{unwrapped.__module__}.{unwrapped.__qualname__}"
                + (f" (made from {made_from!r})" if made_from else "")
                + " has no agents() method: RiskShadowingObservation needs"
                " env.unwrapped.agents() -> (ego, others) as rs_gym.Agent objects. Wrap an"
                " rs-gym environment: gym.make() one of "
                + ", ".join(repr(k) for k in ids)
                + " (after `import rs_gym`), not a stock highway-env id such as"
                " 'intersection-v0'; for a stock highway-env env use envs.stock.wrap(env), or"
                " pass agents= and row_ids= callables"
            )
        space = env.observation_space
        if not isinstance(space, gym.spaces.Box) or len(space.shape) not in (1, 2):
            raise ValueError(
                "RiskShadowingObservation needs a Box observation space of agent rows,"
                f" (rows, features) or flattened, got {space}"
            )
        if not (np.all(space.low <= 0.0) and np.all(space.high >= 0.0)):
            raise ValueError("the observation space must contain all-zero rows (blanked agents)")
        constant = isinstance(ego_behaviour, str) and ego_behaviour == CONSTANT_SPEED_EGO
        if config is None:
            config = ShadowingConfig() if constant else sound_config()
        if not isinstance(config, ShadowingConfig):
            raise ValueError(
                f"config must be a ShadowingConfig or None, got {type(config).__name__}"
            )
        self.config = config
        self.ego_behaviour: BehaviourModel | None = (
            None if constant else self._resolve_ego(env, ego_behaviour, config)
        )
        self.blank: BlankMode = blank
        self.last_result: ShadowingResult | HypothesesResult | None = None
        self.last_blanked: tuple[str, ...] = ()
        self._row_ids: list[str | None] = []
        self._mask_rng = np.random.default_rng()

    @staticmethod
    def _resolve_ego(env: gym.Env, ego_behaviour: Any, config: ShadowingConfig) -> BehaviourModel:
        """The ego's model: given, or ``"auto"`` from the env (fails closed without one)."""
        if isinstance(ego_behaviour, BehaviourModel):
            return ego_behaviour
        if not (isinstance(ego_behaviour, str) and ego_behaviour == "auto"):
            raise ValueError(
                "ego_behaviour must be 'auto', 'constant_speed' or a"
                f" rs_gym.behaviour.BehaviourModel, got {ego_behaviour!r}"
            )
        model = getattr(env.unwrapped, "ego_speed_model", None)
        if not callable(model):
            raise ValueError(
                f"ego_behaviour='auto': {type(env.unwrapped).__name__} has no"
                " ego_speed_model(horizon) bounding what a policy can do to its ego; pass"
                " ego_behaviour= a rs_gym.behaviour.BehaviourModel of the ego's speed bounds"
                " (for a stock highway-env env use envs.stock.wrap, which reads them from its"
                " action type), or ego_behaviour='constant_speed' for a planner that follows"
                " its own plan"
            )
        result = cast("_SupportsEgoModel", env.unwrapped).ego_speed_model(config.horizon)
        if not isinstance(result, BehaviourModel):
            raise ValueError(
                f"{type(env.unwrapped).__name__}.ego_speed_model() must return a"
                f" rs_gym.behaviour.BehaviourModel, got {type(result).__name__}"
            )
        return result

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the environment, filter, and return the blanked observation."""
        obs, info = self.env.reset(seed=seed, options=options)
        if seed is not None:
            self._mask_rng = np.random.default_rng(seed)
        return self.observation(self._filter(obs, info)), self._annotate(info)

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the environment, filter, and return the blanked observation."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        obs = self.observation(self._filter(obs, info))
        return obs, reward, terminated, truncated, self._annotate(info)

    def _check_rows(self, obs: np.ndarray) -> None:
        """Check the row ids against the observation's rows, 2-D or flattened.

        One id per row, and every row's presence column (column 0) agrees with its id: nonzero
        for a row with an agent id, zero for a ``None`` row. A flattened observation has no
        row count of its own, so this is what catches ids that split it at the wrong width
        (7 ids for 3 rows of 7 features would blank the wrong entries).

        Raises:
            ValueError: If the ids do not match the rows, naming the counts or the first row
                whose presence disagrees with its id.
        """
        shape = np.shape(obs)
        count = len(self._row_ids)
        if len(shape) == 2 and shape[0] != count:
            raise ValueError(
                f"{count} row ids (info['agent_ids'] or row_ids=) for an"
                f" observation of {shape[0]} rows: give one id per row (None for an empty row)"
            )
        size = int(np.size(obs))
        if count == 0 or size % count:
            raise ValueError(
                f"observation of shape {shape} does not split into {count} agent rows"
                " (info['agent_ids'] or row_ids=): give one id per row (None for an empty row)"
            )
        present = np.reshape(obs, (count, size // count))[:, 0] != 0
        for k, key in enumerate(self._row_ids):
            if present[k] != (key is not None):
                what = (
                    "has an agent id but presence 0" if key is not None else "is None but present"
                )
                raise ValueError(
                    f"row {k} of the observation {what} ({count} row ids for shape {shape}):"
                    " the row ids (info['agent_ids'] or row_ids=) must name every row in order,"
                    " one per row of the unflattened observation, presence in column 0"
                )

    def _filter(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if self._row_ids_fn is not None:
            self._row_ids = list(self._row_ids_fn())
        else:
            ids = info.get("agent_ids")
            if ids is None:
                raise ValueError(
                    "info['agent_ids'] is missing: RiskShadowingObservation needs the agent id"
                    " of every observation row"
                )
            self._row_ids = list(ids)
        self._check_rows(obs)
        ego, others = self._agents() if self._agents_fn is None else self._agents_fn()
        result: ShadowingResult | HypothesesResult
        config = self.config
        if self.ego_behaviour is None and not (config.behaviour and config.expiring_shadows):
            result = risk_shadowing(ego, others, config)
        else:  # the ego's hypotheses, or lifted stops under a behaviour model
            result = self._hypotheses_filter(ego, others)
        self.last_result = result
        if self.blank == "random":
            self.last_blanked = self._random_rows(set(result.filtered))
            return obs
        hidden = set(self.hidden(result))
        self.last_blanked = tuple(key for key in self._row_ids if key is not None and key in hidden)
        return obs

    def _hypotheses_filter(
        self, ego: Agent | Sequence[Agent], others: Sequence[Agent | Sequence[Agent]]
    ) -> HypothesesResult:
        """:func:`rs_gym.multipath.risk_shadowing_hypotheses` with this wrapper's ego.

        With an ego model the ego's area is never cut (``ego_stops=False``): the soundness
        rule, shared by the stock adapter's wrapper (its lane-change hypotheses).
        """
        return risk_shadowing_hypotheses(
            ego,
            others,
            self.config,
            ego_behaviour=self.ego_behaviour,
            ego_stops=self.ego_behaviour is None,
        )

    def _random_rows(self, filtered: set[str]) -> tuple[str, ...]:
        """As many observed other rows as the filter blanks, drawn at random (row order)."""
        observed = [key for key in self._row_ids[1:] if key is not None]
        count = sum(key in filtered for key in observed)
        if not count:
            return ()
        picked = set(self._mask_rng.choice(len(observed), size=count, replace=False).tolist())
        return tuple(key for k, key in enumerate(observed) if k in picked)

    def hidden(self, result: ShadowingResult | HypothesesResult) -> tuple[str, ...]:
        """Return the ids of ``result``'s agents this wrapper hides, in ``result.filtered`` order.

        Every filtered agent, or with ``blank="out_of_reach"`` only those out of reach; observed
        or not (:attr:`last_blanked` keeps the observed ones). With ``blank="random"`` the
        rows are a random draw, not a function of ``result``: the latest draw
        (:attr:`last_blanked`).
        """
        if self.blank == "random":
            return self.last_blanked
        if self.blank == "filtered" or not result.filtered:
            return result.filtered
        out_of_reach = set(result.out_of_reach)  # the reasons are computed lazily: only here
        return tuple(key for key in result.filtered if key in out_of_reach)

    def _agents(self) -> tuple[Agent, Sequence[Agent]]:
        # __init__ checked that the unwrapped env has agents(); gym.Env does not declare it.
        return cast("_SupportsAgents", self.env.unwrapped).agents()

    def _annotate(self, info: dict[str, Any]) -> dict[str, Any]:
        filtered = set(self.last_result.filtered) if self.last_result else set()
        info = dict(info)
        if self._row_ids_fn is not None:
            info["agent_ids"] = list(self._row_ids)
        info["filtered"] = [key for key in self._row_ids if key in filtered]
        return info

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """Return ``observation`` with the rows of the blanked agents set to zero.

        The blanked agents are the filtered ones, or with ``blank="out_of_reach"`` those of
        them that are out of reach (:attr:`last_blanked`).
        """
        if not self.last_blanked:
            return observation
        hidden = set(self.last_blanked)
        rows = [k for k, key in enumerate(self._row_ids) if key in hidden]
        blanked = np.array(observation, copy=True)  # its rows were checked (_check_rows)
        blanked.reshape(len(self._row_ids), -1)[rows] = 0
        return blanked
