"""The filter's safety audit: false filters in a recorded episode (DESIGN section 5).

A *false filter* is an agent that the planner did not see at a decision (it was filtered) and
that comes within ``d_thr`` of the ego within the filter's horizon in the simulated future:
the filter claimed it could not reach the ego, and it did. Judged on the recorded footprints
(:func:`policies.evaluation.records.footprint_gap`), so it covers whatever really happened,
the ego's own reaction included: an agent that would have reached a ego that kept its speed,
but that the ego avoided for another reason, is no false filter.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from policies.evaluation.records import EpisodeRecord, footprint_gap

__all__ = ["FalseFilter", "count_by_reason", "false_filters"]

_TIME_TOL = 1e-9  # [s] steps within the horizon, inclusive


@dataclass(frozen=True)
class FalseFilter:
    """An agent filtered at a decision that then came within ``d_thr`` of the ego.

    Attributes:
        time: Time of the decision that filtered it [s].
        agent: The agent's id.
        reason: Why it was filtered then: ``"shadowed"`` or ``"out_of_reach"``.
        blocker: Whose collision point ended its reachability area (None: the horizon).
        when: The first later time at which it came within ``d_thr`` of the ego [s].
        gap: The footprint distance then [m].
    """

    time: float
    agent: str
    reason: str
    blocker: str | None
    when: float
    gap: float


def false_filters(record: EpisodeRecord) -> list[FalseFilter]:
    """Return every false filter of a recorded episode, in time order.

    Each step's filtered ids (the agents its planner did not see) are checked against the
    recorded steps from that decision up to the filter's horizon (``result.config``): the
    first step at which the agent's footprint is within ``d_thr`` of the ego's makes it a
    false filter of that decision. Steps without a filter result are skipped.

    Args:
        record: The episode, as recorded by :func:`policies.evaluation.rollout.run_episode`.

    Returns:
        The false filters, one per (decision, agent).
    """
    times = record.series("time")
    gaps: dict[tuple[int, str], float] = {}

    def gap(index: int, agent_id: str) -> float:
        key = (index, agent_id)
        if key not in gaps:
            step = record.steps[index]
            other = [a for a in step.others if a.id == agent_id]
            gaps[key] = footprint_gap(step.ego, other) if other else np.inf
        return gaps[key]

    found = []
    for step in record.steps:
        result = step.result
        if result is None or not step.filtered:
            continue
        horizon, d_thr = result.config.horizon, result.config.d_thr
        ahead = np.nonzero((times >= step.time) & (times <= step.time + horizon + _TIME_TOL))[0]
        for agent_id in step.filtered:
            for index in ahead.tolist():
                distance = gap(index, agent_id)
                if distance < d_thr:
                    found.append(
                        FalseFilter(
                            time=step.time,
                            agent=agent_id,
                            reason=result.reason[agent_id],
                            blocker=_main_blocker(result.blocked_by.get(agent_id)),
                            when=float(times[index]),
                            gap=float(distance),
                        )
                    )
                    break
    return found


def _main_blocker(blocker: str | tuple[str | None, ...] | None) -> str | None:
    """The blocker of an agent's area: on its main path for the hypotheses filter's results."""
    return blocker[0] if isinstance(blocker, tuple) else blocker


def count_by_reason(found: Iterable[FalseFilter]) -> dict[str, int]:
    """Return the number of false filters per reason (both reasons always present)."""
    counts = {"shadowed": 0, "out_of_reach": 0}
    for item in found:
        counts[item.reason] += 1
    return counts
