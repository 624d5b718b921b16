"""Input checks shared by the data model, the filter and the planner.

Every check raises :class:`ValueError` naming the offending field, so bad input fails at the
API boundary with a readable message instead of deep inside numpy or shapely.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["check_finite", "check_non_negative", "check_positive"]


def check_finite(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number.

    Args:
        name: Field name used in the error message.
        value: The value to check.

    Returns:
        The value converted to ``float``.

    Raises:
        ValueError: If the value is not a real number or is NaN/inf.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    result = float(value)
    if not math.isfinite(result):
        raise ValueError(f"{name} must be finite, got {result}")
    return result


def check_positive(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not finite and strictly positive.

    Args:
        name: Field name used in the error message.
        value: The value to check.

    Returns:
        The value converted to ``float``.

    Raises:
        ValueError: If the value is not finite or not > 0.
    """
    result = check_finite(name, value)
    if result <= 0.0:
        raise ValueError(f"{name} must be > 0, got {result}")
    return result


def check_non_negative(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not finite and >= 0.

    Args:
        name: Field name used in the error message.
        value: The value to check.

    Returns:
        The value converted to ``float``.

    Raises:
        ValueError: If the value is not finite or negative.
    """
    result = check_finite(name, value)
    if result < 0.0:
        raise ValueError(f"{name} must be >= 0, got {result}")
    return result
