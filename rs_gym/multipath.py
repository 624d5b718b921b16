"""Risk shadowing when other agents may take one of several paths (beyond the paper).

The paper assumes one driving path per agent and names more as a limitation (section IV-C):
"It is possible to consider multiple path options for one agent by applying risk shadowing on
each path and only filtering out another agent if it is obstructed on all its paths." Here an
agent may come with several path hypotheses (e.g. straight on, turn left, turn right at the
next intersection). An agent is filtered only if it cannot reach the ego in EVERY joint
hypothesis: for every path it may take, and whichever path each potential blocker takes (a
blocker that might turn away must not be trusted to block). This is exact for that rule and
conservative (it never filters an agent that some combination of paths lets reach the ego),
at the price of one :func:`rs_gym.risk_shadowing` call per combination of hypotheses.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

from rs_gym.agent import Agent
from rs_gym.config import ShadowingConfig
from rs_gym.shadowing import ShadowingResult, risk_shadowing

__all__ = ["MultiPathResult", "risk_shadowing_multipath"]

MAX_COMBINATIONS = 512  # default cap on the joint hypotheses evaluated


@dataclass(frozen=True)
class MultiPathResult:
    """What risk shadowing found over every joint path hypothesis.

    Attributes:
        filtered: Ids of the other agents filtered in every combination, in input order.
        relevant: Ids of the other agents kept in at least one combination, in input order.
        combinations: Per combination, the hypothesis index chosen for every other agent.
        results: The :class:`rs_gym.ShadowingResult` of every combination (same order).
        witness: Per relevant agent, the index of the first combination in which it is kept:
            ``results[witness[id]].explain(id)`` says how it reaches the ego.
    """

    filtered: tuple[str, ...]
    relevant: tuple[str, ...]
    combinations: tuple[dict[str, int], ...]
    results: tuple[ShadowingResult, ...]
    witness: dict[str, int]


def _hypotheses(k: int, entry: Agent | Sequence[Agent]) -> tuple[Agent, ...]:
    options = (entry,) if isinstance(entry, Agent) else tuple(entry)
    if not options:
        raise ValueError(f"others[{k}] has no path hypothesis: give an Agent or a non-empty list")
    for option in options:
        if not isinstance(option, Agent):
            raise ValueError(
                f"others[{k}] must be an Agent or a sequence of Agents, found"
                f" {type(option).__name__}"
            )
    if len({option.id for option in options}) != 1:
        ids = sorted({option.id for option in options})
        raise ValueError(f"others[{k}]: the hypotheses of one agent must share its id, got {ids}")
    return options


def risk_shadowing_multipath(
    ego: Agent,
    others: Sequence[Agent | Sequence[Agent]],
    config: ShadowingConfig | None = None,
    *,
    max_combinations: int = MAX_COMBINATIONS,
) -> MultiPathResult:
    """Filter the agents that cannot reach the ego whatever path each other agent takes.

    Args:
        ego: The ego agent (its own path is its plan: one path).
        others: Per other agent, an :class:`Agent` (one path) or a non-empty sequence of
            Agents with the same id, one per path hypothesis (speed and position may differ).
        config: Filter settings; defaults to ``ShadowingConfig()``.
        max_combinations: Largest number of joint hypotheses to evaluate.

    Returns:
        The :class:`MultiPathResult`.

    Raises:
        ValueError: On invalid agents, hypotheses of one agent with different ids, or more
            joint hypotheses than ``max_combinations``.

    Example:
        >>> from rs_gym.examples import straight_path, truck_example
        >>> ego, (car, truck) = truck_example()
        >>> swerve = Agent("car", straight_path((-60.0, 0.0), (0.0, -16.0)), s=0.0, speed=16.0)
        >>> risk_shadowing_multipath(ego, [[car], truck]).filtered
        ('car',)
        >>> risk_shadowing_multipath(ego, [[car, swerve], truck]).filtered
        ()
    """
    if isinstance(others, (str, bytes, Agent)) or not isinstance(others, Sequence):
        raise ValueError(
            f"others must be a sequence of Agents or of hypothesis lists, got"
            f" {type(others).__name__}"
        )
    options = [_hypotheses(k, entry) for k, entry in enumerate(others)]
    count = 1
    for agent_options in options:
        count *= len(agent_options)
    if count > max_combinations:
        raise ValueError(
            f"{count} joint path hypotheses exceed max_combinations={max_combinations};"
            " prune unlikely paths or raise max_combinations"
        )
    ids = [agent_options[0].id for agent_options in options]
    combinations, results = [], []
    for choice in itertools.product(*(range(len(o)) for o in options)):
        scene = [options[k][index] for k, index in enumerate(choice)]
        results.append(risk_shadowing(ego, scene, config))
        combinations.append(dict(zip(ids, choice, strict=True)))
    witness: dict[str, int] = {}
    for index, result in enumerate(results):
        for key in result.relevant:
            witness.setdefault(key, index)
    return MultiPathResult(
        filtered=tuple(key for key in ids if key not in witness),
        relevant=tuple(key for key in ids if key in witness),
        combinations=tuple(combinations),
        results=tuple(results),
        witness=witness,
    )
