"""Summary statistics of per-episode metrics: means, spreads and confidence intervals."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Summary", "summarize", "wilson_interval"]

Z_95 = 1.959963984540054  # two-sided 95 % quantile of the standard normal


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Return the Wilson score interval of a binomial rate (95 % by default).

    Unlike the normal approximation it stays inside [0, 1] and is informative at 0 or
    ``trials`` successes (e.g. 0 collisions in 100 episodes gives [0, 0.037]).

    Args:
        successes: Number of events, ``0 <= successes <= trials``.
        trials: Number of trials, >= 0 (0 gives ``(nan, nan)``).
        z: Normal quantile of the confidence level.

    Returns:
        ``(low, high)``.

    Raises:
        ValueError: If the counts are inconsistent.

    Examples:
        >>> low, high = wilson_interval(0, 100)
        >>> low, round(high, 3)
        (0.0, 0.037)
    """
    if trials < 0 or not 0 <= successes <= max(trials, 0):
        raise ValueError(f"need 0 <= successes <= trials, got {successes} of {trials}")
    if trials == 0:
        return math.nan, math.nan
    p = successes / trials
    denom = 1.0 + z**2 / trials
    centre = (p + z**2 / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z**2 / (4 * trials**2)) / denom
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return low, high


@dataclass(frozen=True)
class Summary:
    """Summary of one metric over episodes.

    Attributes:
        name: Metric name.
        n: Number of episodes with a defined (non-NaN) value.
        mean: Mean (for a boolean metric: the rate).
        std: Sample standard deviation (ddof 1; NaN below two values).
        median: Median.
        ci_low: Lower end of the 95 % interval: Wilson for rates, mean +- 1.96 standard errors
            otherwise.
        ci_high: Upper end of the 95 % interval.
        is_rate: Whether the metric is boolean (a rate).
    """

    name: str
    n: int
    mean: float
    std: float
    median: float
    ci_low: float
    ci_high: float
    is_rate: bool


def _summary(name: str, values: Sequence[float | int | bool]) -> Summary:
    is_rate = len(values) > 0 and all(isinstance(v, (bool, np.bool_)) for v in values)
    arr = np.asarray(values, dtype=float)
    arr = arr[np.isfinite(arr)]
    n = int(arr.size)
    if n == 0:
        return Summary(name, 0, math.nan, math.nan, math.nan, math.nan, math.nan, is_rate)
    mean = float(arr.mean())
    std = float(arr.std(ddof=1)) if n > 1 else math.nan
    if is_rate:
        low, high = wilson_interval(int(arr.sum()), n)
    elif n > 1:
        half = Z_95 * std / math.sqrt(n)
        low, high = mean - half, mean + half
    else:
        low = high = math.nan
    return Summary(name, n, mean, std, float(np.median(arr)), low, high, is_rate)


def summarize(rows: Sequence[Mapping[str, float | int | bool]]) -> dict[str, Summary]:
    """Summarize every numeric or boolean column of per-episode rows.

    Args:
        rows: One mapping per episode (e.g.
            :meth:`policies.evaluation.metrics.EpisodeMetrics.as_dict`); non-numeric columns
            are skipped, NaN values ignored.

    Returns:
        ``{column: Summary}`` in the column order of the first row.
    """
    if not rows:
        return {}
    result = {}
    for key in rows[0]:
        values = [row[key] for row in rows]
        if all(
            isinstance(v, (bool, int, float, np.bool_, np.integer, np.floating)) for v in values
        ):
            result[key] = _summary(key, values)
    return result
