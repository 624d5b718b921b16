"""The filter's safety audit: false filters in a recorded episode (DESIGN section 5).

A *false filter* is an agent that the planner did not see at a decision (it was filtered) and
that comes within ``d_thr`` of the ego within the filter's horizon in the simulated future:
the filter claimed it could not reach the ego, and it did. Judged on what really happened,
the ego's own reaction included: an agent that would have reached a ego that kept its speed,
but that the ego avoided for another reason, is no false filter.

**On the real bodies.** The gaps are measured between the simulator's vehicle bodies where the
record has them (:attr:`policies.evaluation.records.StepRecord.bodies`, highway-env's
``Vehicle.polygon()``: every rs-gym env), not between the rectangles along the routes that the
filter models: the ego's kinematic bicycle turns 7 to 15 degrees off its route's direction in
the turns (its slip angle), which moves its corners by up to 0.7 m against that rectangle. A
record without bodies (a hand-made one) is judged on the rectangles;
``false_filters(record, on="rectangles")`` gives that audit for any record, for comparison.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from policies.evaluation.records import GAP_MODELS, EpisodeRecord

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


def false_filters(record: EpisodeRecord, *, on: str = "bodies") -> list[FalseFilter]:
    """Return every false filter of a recorded episode, in time order.

    Each step's filtered ids (the agents its planner did not see) are checked against the
    recorded steps from that decision up to the filter's horizon (``result.config``): the
    first step at which the agent's footprint is within ``d_thr`` of the ego's makes it a
    false filter of that decision. Steps without a filter result are skipped.

    Args:
        record: The episode, as recorded by :func:`policies.evaluation.rollout.run_episode`.
        on: What the footprints are (:meth:`policies.evaluation.records.StepRecord.gap_to`):
            ``"bodies"``, the simulator's vehicle bodies where recorded (the audit), or
            ``"rectangles"``, the filter's rectangles along the routes (for comparison).

    Returns:
        The false filters, one per (decision, agent).

    Raises:
        ValueError: If ``on`` is neither.
    """
    if on not in GAP_MODELS:
        raise ValueError(f"on must be one of {', '.join(map(repr, GAP_MODELS))}, got {on!r}")
    times = record.series("time")
    gaps: dict[tuple[int, str], float] = {}

    def gap(index: int, agent_id: str) -> float:
        key = (index, agent_id)
        if key not in gaps:
            gaps[key] = record.steps[index].gap_to(agent_id, on=on)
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
