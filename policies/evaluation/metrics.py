"""Comfort, jerk and safety metrics of one episode, from the ego's recorded time series."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rs_gym._validation import check_non_negative

__all__ = [
    "ACCEL_DEADBAND",
    "FREEZE_TIME",
    "STANDING_SPEED",
    "EpisodeMetrics",
    "episode_metrics",
    "longest_standing",
    "sign_changes",
]

ACCEL_DEADBAND = 0.1  # [m/s^2] accelerations within +-this count as "no acceleration"
STANDING_SPEED = 0.1  # [m/s] the ego is *standing* at a sample whose speed is below this
FREEZE_TIME = 5.0  # [s] a time-out with a standing stretch longer than this is a freeze


@dataclass(frozen=True)
class EpisodeMetrics:
    """The metrics of one episode (NaN where undefined, e.g. ``time_to_goal`` without goal).

    Attributes:
        collided: Whether the ego collided.
        goal_reached: Whether the ego reached the end of its route.
        time_to_goal: Time of the last sample when the goal was reached [s], else NaN.
        rms_jerk: Root mean square of the jerk [m/s^3].
        max_abs_jerk: Largest absolute jerk [m/s^3].
        rms_accel: Root mean square of the acceleration [m/s^2].
        max_abs_accel: Largest absolute acceleration [m/s^2].
        accel_sign_changes: Number of switches between accelerating and braking, ignoring
            accelerations within the deadband (:func:`sign_changes`).
        min_gap: Smallest footprint distance to any other agent over the episode [m].
        mean_speed: Time average of the speed [m/s] (trapezoidal).
        shadowed_fraction: Fraction of (step, other agent) entries in which the agent was
            filtered as *shadowed* (a third agent's collision point hid it; it would be relevant
            alone with the ego). Entries: every step times every other agent seen in the
            episode (an agent absent at a step is an entry that is not filtered). 0 for a
            system without the filter (it sees every agent); NaN without other agents.
        out_of_reach_fraction: The same for agents filtered as *out of reach* (filtered even
            alone with the ego). ``shadowed_fraction + out_of_reach_fraction`` is the fraction
            of entries the planner did not see.
        duration: Time from the first to the last sample [s].
        present_per_decision: Mean over the recorded decisions (every sample) of the number
            of other agents *present* at that decision: the ``others`` the filter received
            there (for a system without the filter: the agents it saw). Unlike the fractions
            above it does not depend on how many agents came and went over the episode.
            NaN when the presence was not given.
        shadowed_per_decision: Mean over the decisions of the number of agents filtered as
            shadowed at that decision (0 without the filter; NaN when the shadowed flags were
            not given).
        out_of_reach_per_decision: Mean over the decisions of the number of agents filtered
            as out of reach at that decision (0 without the filter; NaN when not given).
        relevant_per_decision: Mean over the decisions of the number of present agents the
            planner saw: present minus shadowed minus out of reach (an agent the filter
            dropped but the policy's plan check kept counts as relevant; without the filter
            it equals ``present_per_decision``). The four are per-decision means, so
            ``present = shadowed + out_of_reach + relevant`` holds for them too.
        standing_time: The longest stretch of consecutive samples at which the ego stood
            (speed below :data:`STANDING_SPEED`, 0.1 m/s) [s]: from the first to the last
            sample of the stretch (:func:`longest_standing`), so one standing sample is 0 s.
        frozen: The episode is a *freeze*: it timed out (ended neither in a collision nor at
            the goal: the env's time limit) and the ego stood for more than
            :data:`FREEZE_TIME` (5 s) at a stretch, i.e. ``standing_time > FREEZE_TIME``.
            Consecutive, not total, standing time: a planner that waits 3 s at each of two
            stop lines and then runs out of time has not frozen; one that waited 6 s in a
            row for a gap that never came has. The summary's rate of it is the freeze rate.
    """

    collided: bool
    goal_reached: bool
    time_to_goal: float
    rms_jerk: float
    max_abs_jerk: float
    rms_accel: float
    max_abs_accel: float
    accel_sign_changes: int
    min_gap: float
    mean_speed: float
    shadowed_fraction: float
    out_of_reach_fraction: float
    duration: float
    present_per_decision: float = math.nan
    shadowed_per_decision: float = math.nan
    out_of_reach_per_decision: float = math.nan
    relevant_per_decision: float = math.nan
    standing_time: float = math.nan
    frozen: bool = False

    def as_dict(self) -> dict[str, float | int | bool]:
        """Return the metrics as a flat dict (for CSV/JSON)."""
        return asdict(self)


def sign_changes(values: ArrayLike, deadband: float = ACCEL_DEADBAND) -> int:
    """Count sign switches of ``values``, ignoring entries with ``|value| <= deadband``.

    Examples:
        >>> sign_changes([0.5, 0.05, -0.5, -0.05, 0.5, 0.2])
        2
    """
    arr = np.asarray(values, dtype=float)
    signs = np.sign(arr[np.abs(arr) > deadband])
    return int(np.count_nonzero(signs[1:] != signs[:-1]))


def longest_standing(
    time: ArrayLike, speed: ArrayLike, standing_speed: float = STANDING_SPEED
) -> float:
    """Return the longest stretch of consecutive samples with ``speed < standing_speed`` [s].

    A stretch lasts from its first to its last sample (a single standing sample: 0 s);
    0 when the ego never stood.

    Examples:
        >>> longest_standing([0.0, 1.0, 2.0, 3.0, 4.0, 5.0], [5.0, 0.0, 0.05, 0.0, 3.0, 0.0])
        2.0
    """
    t = np.asarray(time, dtype=float)
    standing = np.asarray(speed, dtype=float) < standing_speed
    best, start = 0.0, None
    for k, still in enumerate(standing.tolist()):
        if still:
            start = k if start is None else start
            best = max(best, float(t[k] - t[start]))
        else:
            start = None
    return best


@overload
def _series(name: str, values: ArrayLike, length: int) -> NDArray[np.float64]: ...
@overload
def _series(name: str, values: None, length: int) -> None: ...
def _series(name: str, values: ArrayLike | None, length: int) -> NDArray[np.float64] | None:
    if values is None:
        return None
    arr = np.asarray(values, dtype=float)
    if arr.shape[:1] != (length,):
        raise ValueError(f"{name} must have one entry per time sample ({length}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return arr


def _flags(name: str, values: ArrayLike | None, length: int) -> NDArray[np.bool_] | None:
    if values is None:
        return None
    arr = np.asarray(values)
    if arr.shape[:1] != (length,):
        raise ValueError(f"{name} must have one row per time sample ({length}), got {arr.shape}")
    if arr.dtype != bool:
        raise ValueError(f"{name} must hold booleans, got dtype {arr.dtype}")
    return arr


def _fraction(flags: NDArray[np.bool_] | None) -> float:
    return float(np.mean(flags)) if flags is not None and flags.size else math.nan


def _per_decision(flags: NDArray[np.bool_] | None) -> float:
    """Mean over the samples of the number of True entries per sample (NaN if omitted)."""
    if flags is None:
        return math.nan
    return float(np.mean(flags.reshape(len(flags), -1).sum(axis=1)))


def _rms(values: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def _max_abs(values: NDArray[np.float64]) -> float:
    return float(np.max(np.abs(values))) if values.size else math.nan


def episode_metrics(
    time: ArrayLike,
    speed: ArrayLike,
    acceleration: ArrayLike,
    *,
    collided: bool,
    goal_reached: bool,
    jerk: ArrayLike | None = None,
    gap: ArrayLike | None = None,
    shadowed: ArrayLike | None = None,
    out_of_reach: ArrayLike | None = None,
    present: ArrayLike | None = None,
    deadband: float = ACCEL_DEADBAND,
) -> EpisodeMetrics:
    """Compute the metrics of one episode.

    Args:
        time: ``(T,)`` sample times [s], strictly increasing, T >= 1.
        speed: ``(T,)`` ego speed [m/s].
        acceleration: ``(T,)`` ego acceleration [m/s^2].
        collided: Whether the ego collided.
        goal_reached: Whether the ego reached its goal (then ``time_to_goal = time[-1]``).
            An episode with neither timed out; it is ``frozen`` if the ego stood longer
            than :data:`FREEZE_TIME` at a stretch (see :class:`EpisodeMetrics`).
        jerk: ``(T,)`` ego jerk [m/s^3]; by default the finite difference of
            ``acceleration`` over ``time`` (T - 1 values).
        gap: ``(T,)`` footprint distance to the nearest other agent [m]; NaN ``min_gap`` if
            omitted.
        shadowed: ``(T, n_others)`` booleans, True where an agent was filtered as shadowed
            (``(T,)`` for one other agent); NaN ``shadowed_fraction`` if omitted.
        out_of_reach: ``(T, n_others)`` booleans, True where an agent was filtered as out of
            reach; NaN ``out_of_reach_fraction`` if omitted. Where both are given they have
            the same shape and no entry is True in both.
        present: ``(T, n_others)`` booleans, True where an agent was present at the decision
            (among the others the filter received; the same columns as ``shadowed`` and
            ``out_of_reach``, which may be True only where it is); NaN
            ``present_per_decision`` and ``relevant_per_decision`` if omitted. The
            per-decision counts of shadowed and out-of-reach agents need only their own
            matrix; ``relevant`` counts an omitted one as nothing filtered.
        deadband: Deadband of ``accel_sign_changes`` [m/s^2].

    Returns:
        The :class:`EpisodeMetrics`.

    Raises:
        ValueError: If a series has the wrong length, holds NaN/inf, ``time`` does not
            increase strictly, an entry is both shadowed and out of reach, or an entry is
            filtered but not present.
    """
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"time must be a non-empty 1-D array, got shape {t.shape}")
    t = _series("time", t, len(t))
    if np.any(np.diff(t) <= 0.0):
        raise ValueError("time must increase strictly")
    deadband = check_non_negative("deadband", deadband)
    v = _series("speed", speed, len(t))
    a = _series("acceleration", acceleration, len(t))
    if jerk is None:
        j = np.diff(a) / np.diff(t)
    else:
        j = _series("jerk", jerk, len(t))
    gaps = _series("gap", gap, len(t))
    hidden = _flags("shadowed", shadowed, len(t))
    far = _flags("out_of_reach", out_of_reach, len(t))
    if hidden is not None and far is not None:
        if hidden.shape != far.shape:
            raise ValueError(
                f"shadowed and out_of_reach must have the same shape, got {hidden.shape} and"
                f" {far.shape}"
            )
        if np.any(hidden & far):
            raise ValueError("shadowed and out_of_reach must not both be True for an entry")
    here = _flags("present", present, len(t))
    relevant = None
    if here is not None:
        relevant = here.copy()
        for name, flags in (("shadowed", hidden), ("out_of_reach", far)):
            if flags is None:
                continue
            if flags.shape != here.shape:
                raise ValueError(
                    f"present and {name} must have the same shape, got {here.shape} and"
                    f" {flags.shape}"
                )
            if np.any(flags & ~here):
                raise ValueError(f"{name} must be True only where present is True")
            relevant &= ~flags
    duration = float(t[-1] - t[0])
    mean_speed = float(np.trapezoid(v, t) / duration) if duration > 0 else float(v[0])
    standing = longest_standing(t, v)
    return EpisodeMetrics(
        collided=bool(collided),
        goal_reached=bool(goal_reached),
        time_to_goal=float(t[-1]) if goal_reached else math.nan,
        rms_jerk=_rms(j),
        max_abs_jerk=_max_abs(j),
        rms_accel=_rms(a),
        max_abs_accel=_max_abs(a),
        accel_sign_changes=sign_changes(a, deadband),
        min_gap=float(np.min(gaps)) if gaps is not None else math.nan,
        mean_speed=mean_speed,
        shadowed_fraction=_fraction(hidden),
        out_of_reach_fraction=_fraction(far),
        duration=duration,
        present_per_decision=_per_decision(here),
        shadowed_per_decision=_per_decision(hidden),
        out_of_reach_per_decision=_per_decision(far),
        relevant_per_decision=_per_decision(relevant),
        standing_time=standing,
        frozen=bool(not collided and not goal_reached and standing > FREEZE_TIME),
    )
