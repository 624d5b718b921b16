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

from collections.abc import Callable, Sequence
from typing import Any, Literal, Protocol, SupportsFloat, cast, get_args

import gymnasium as gym
import numpy as np

from rs_gym.agent import Agent
from rs_gym.config import ShadowingConfig
from rs_gym.shadowing import ShadowingResult, _check_single_path, risk_shadowing

__all__ = ["BLANK_MODES", "BlankMode", "RiskShadowingObservation"]

#: Which agents' rows the wrapper blanks (its ``blank`` argument).
BlankMode = Literal["filtered", "out_of_reach"]
BLANK_MODES: tuple[str, ...] = get_args(BlankMode)


class _SupportsAgents(Protocol):
    """An unwrapped environment that offers its agents (checked in the wrapper's ``__init__``)."""

    def agents(self) -> tuple[Agent, Sequence[Agent]]:
        """Return ``(ego, others)`` as :class:`rs_gym.Agent` objects."""
        ...


class RiskShadowingObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Blank the observation rows of the agents that risk shadowing filters out.

    After every ``reset`` and ``step`` the wrapper runs :func:`rs_gym.risk_shadowing` on
    ``env.unwrapped.agents()`` and sets the rows of the filtered agents to zero (presence 0,
    every feature 0), as if those agents were not there. The ego's row is never touched.
    ``info["filtered"]`` lists the filtered ids (in observation-row order) and
    ``last_result`` keeps the :class:`rs_gym.ShadowingResult` for plots and overlays. The
    observation space is unchanged (an all-zero row must be inside it).

    With ``blank="out_of_reach"`` only the agents filtered for the reason ``"out_of_reach"``
    (filtered even alone with the ego, :attr:`rs_gym.ShadowingResult.out_of_reach`) are
    blanked; shadowed agents (filtered only because a third agent's collision point ends
    their reachability area) stay visible. This is a pairwise reach filter, the ablation
    without the group interactions. ``info["filtered"]`` and ``last_result`` are the same in
    both modes (the filter's full verdict); ``last_blanked`` holds the ids whose rows were
    blanked at the last ``reset``/``step``, i.e. what the policy did not see.

    Args:
        env: The environment to wrap.
        config: Settings of the filter; defaults to ``ShadowingConfig()``.
        blank: Which rows to blank: ``"filtered"`` (default, every filtered agent) or
            ``"out_of_reach"`` (only the agents out of reach even alone with the ego).
        agents: Optional callable returning ``(ego, others)`` for the current state, used
            instead of ``env.unwrapped.agents()`` (for envs without that method, e.g. stock
            highway-env envs through ``envs.stock``). Called once per ``reset``/``step``,
            after the inner env has returned.
        row_ids: Optional callable returning the agent id of every observation row (``None``
            for an empty row), used instead of ``info["agent_ids"]``; when given, the wrapper
            also writes that list to ``info["agent_ids"]``. Neither callable is recorded in
            the env spec's constructor arguments (they belong to one env instance).

    Raises:
        ValueError: If the environment does not offer ``agents()`` (and no ``agents``
            callable is given), its observation space is not a 1-D or 2-D ``Box`` that
            contains all-zero rows, or ``blank`` is not one of :data:`BLANK_MODES`.

    Example:
        >>> import gymnasium as gym
        >>> import rs_gym
        >>> from rs_gym.wrappers import RiskShadowingObservation
        >>> env = RiskShadowingObservation(gym.make("rs_gym/intersection-v0"))
        >>> obs, info = env.reset(seed=0)
        >>> "car" in info["filtered"]  # the truck shadows the fast car
        True
        >>> float(abs(obs[info["agent_ids"].index("car")]).sum())
        0.0
        >>> reach = RiskShadowingObservation(
        ...     gym.make("rs_gym/intersection-v0"), blank="out_of_reach"
        ... )
        >>> obs, info = reach.reset(seed=0)
        >>> reach.last_result.reason["car"], "car" in info["filtered"]  # shadowed: kept
        ('shadowed', True)
        >>> float(obs[info["agent_ids"].index("car")][0])  # present
        1.0
    """

    def __init__(
        self,
        env: gym.Env,
        config: ShadowingConfig | None = None,
        *,
        blank: BlankMode = "filtered",
        agents: Callable[[], tuple[Agent, Sequence[Agent]]] | None = None,
        row_ids: Callable[[], Sequence[str | None]] | None = None,
    ) -> None:
        if blank not in BLANK_MODES:
            raise ValueError(
                f"unknown blank mode {blank!r}; valid: {', '.join(repr(m) for m in BLANK_MODES)}"
            )
        gym.utils.RecordConstructorArgs.__init__(self, config=config, blank=blank)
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
        self.config = ShadowingConfig() if config is None else config
        self._check_config(self.config)
        self.blank: BlankMode = blank
        self.last_result: ShadowingResult | None = None
        self.last_blanked: tuple[str, ...] = ()
        self._row_ids: list[str | None] = []

    def _check_config(self, config: ShadowingConfig) -> None:
        """Refuse, at construction, a config that this wrapper's filter cannot run.

        :func:`rs_gym.risk_shadowing` does not combine ``behaviour`` with
        ``expiring_shadows``; a subclass with another filter overrides this.
        """
        if isinstance(config, ShadowingConfig):
            _check_single_path(config, "RiskShadowingObservation(config=...)")

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the environment, filter, and return the blanked observation."""
        obs, info = self.env.reset(seed=seed, options=options)
        return self.observation(self._filter(obs, info)), self._annotate(info)

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the environment, filter, and return the blanked observation."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        obs = self.observation(self._filter(obs, info))
        return obs, reward, terminated, truncated, self._annotate(info)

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
        ego, others = self._agents() if self._agents_fn is None else self._agents_fn()
        self.last_result = result = risk_shadowing(ego, others, self.config)
        hidden = set(self.hidden(result))
        self.last_blanked = tuple(key for key in self._row_ids if key is not None and key in hidden)
        return obs

    def hidden(self, result: ShadowingResult) -> tuple[str, ...]:
        """Return the ids of ``result``'s agents this wrapper hides, in ``result.filtered`` order.

        Every filtered agent, or with ``blank="out_of_reach"`` only those out of reach; observed
        or not (:attr:`last_blanked` keeps the observed ones).
        """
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
        blanked = np.array(observation, copy=True)
        if blanked.size % len(self._row_ids):
            raise ValueError(
                f"observation of shape {blanked.shape} does not split into"
                f" {len(self._row_ids)} agent rows (info['agent_ids'])"
            )
        blanked.reshape(len(self._row_ids), -1)[rows] = 0
        return blanked
