"""Comfort, jerk and safety metrics of one episode, from the ego's recorded time series."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rs_gym._validation import check_non_negative

__all__ = ["ACCEL_DEADBAND", "EpisodeMetrics", "episode_metrics", "sign_changes"]

ACCEL_DEADBAND = 0.1  # [m/s^2] accelerations within +-this count as "no acceleration"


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
        filtered_fraction: Fraction of (step, other agent) entries that were filtered.
        duration: Time from the first to the last sample [s].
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
    filtered_fraction: float
    duration: float

    def as_dict(self) -> dict[str, float | int | bool]:
        """Return the metrics as a flat dict (for CSV/JSON)."""
        return asdict(self)


def sign_changes(values: ArrayLike, deadband: float = ACCEL_DEADBAND) -> int:
    """Count sign switches of ``values``, ignoring entries with ``|value| <= deadband``.

    Example:
        >>> sign_changes([0.5, 0.05, -0.5, -0.05, 0.5, 0.2])
        2
    """
    arr = np.asarray(values, dtype=float)
    signs = np.sign(arr[np.abs(arr) > deadband])
    return int(np.count_nonzero(signs[1:] != signs[:-1]))


def _series(name: str, values: ArrayLike | None, length: int) -> NDArray[np.float64] | None:
    if values is None:
        return None
    arr = np.asarray(values, dtype=float)
    if arr.shape[:1] != (length,):
        raise ValueError(f"{name} must have one entry per time sample ({length}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return arr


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
    filtered: ArrayLike | None = None,
    deadband: float = ACCEL_DEADBAND,
) -> EpisodeMetrics:
    """Compute the metrics of one episode.

    Args:
        time: ``(T,)`` sample times [s], strictly increasing, T >= 1.
        speed: ``(T,)`` ego speed [m/s].
        acceleration: ``(T,)`` ego acceleration [m/s^2].
        collided: Whether the ego collided.
        goal_reached: Whether the ego reached its goal (then ``time_to_goal = time[-1]``).
        jerk: ``(T,)`` ego jerk [m/s^3]; by default the finite difference of
            ``acceleration`` over ``time`` (T - 1 values).
        gap: ``(T,)`` footprint distance to the nearest other agent [m]; NaN ``min_gap`` if
            omitted.
        filtered: ``(T, n_others)`` booleans, True where an agent was filtered (``(T,)`` for
            one other agent); NaN ``filtered_fraction`` if omitted.
        deadband: Deadband of ``accel_sign_changes`` [m/s^2].

    Returns:
        The :class:`EpisodeMetrics`.

    Raises:
        ValueError: If a series has the wrong length, holds NaN/inf, or ``time`` does not
            increase strictly.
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
    flags = None if filtered is None else np.asarray(filtered, dtype=bool)
    if flags is not None and flags.shape[:1] != (len(t),):
        raise ValueError(
            f"filtered must have one row per time sample ({len(t)}), got {flags.shape}"
        )
    duration = float(t[-1] - t[0])
    mean_speed = float(np.trapezoid(v, t) / duration) if duration > 0 else float(v[0])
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
        filtered_fraction=float(np.mean(flags)) if flags is not None and flags.size else math.nan,
        duration=duration,
    )
