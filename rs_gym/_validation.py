"""Input checks shared by the data model, the filter and the planner.

Every check raises :class:`ValueError` naming the offending field, so bad input fails at the
API boundary with a readable message instead of deep inside numpy or shapely.

Representable bounds. Beyond being finite, the inputs of the filter and the planner are bounded
so that no intermediate can overflow: with every coordinate within :data:`MAX_COORDINATE`, arc
lengths within :data:`MAX_ARC_LENGTH`, sizes within :data:`MAX_SIZE`, speeds within
:data:`MAX_SPEED`, horizons within :data:`MAX_HORIZON` and margins / thresholds within
:data:`MAX_MARGIN`, every position the filter predicts lies within about 1.2e7 m and every
squared distance within about 1e15 m^2, far from float overflow (1.8e308) and with rounding
well below a millimetre. Each bound is generous for any real traffic scene; a value beyond one
is refused with the bound stated. Values that get past the checks anyway (a frozen field set
with ``object.__setattr__``) make the filter fail closed (:func:`rs_gym.risk_shadowing`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "MAX_ARC_LENGTH",
    "MAX_COORDINATE",
    "MAX_HORIZON",
    "MAX_MARGIN",
    "MAX_SIZE",
    "MAX_SPEED",
    "MAX_TIME_STEPS",
    "check_at_most",
    "check_finite",
    "check_non_negative",
    "check_positive",
    "unrepresentable",
]

MAX_COORDINATE = 1e6  # [m] largest |x|, |y| of a path point (1000 km from the origin)
MAX_ARC_LENGTH = 1e7  # [m] largest path length and |s| of an agent along its path
MAX_SIZE = 100.0  # [m] largest length / width of an agent (a long road train is 50 m)
MAX_SPEED = 150.0  # [m/s] largest speed of an agent (540 km/h)
MAX_HORIZON = 600.0  # [s] largest prediction horizon of the filter (10 minutes)
MAX_TIME_STEPS = 100_000  # largest horizon / dt of the filter's time grid
MAX_MARGIN = 50.0  # [m] largest ShadowingConfig.margin and d_thr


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


def check_at_most(name: str, value: float, bound: float, unit: str, constant: str) -> float:
    """Return ``value``, or raise if it exceeds ``bound`` (a representable bound).

    Args:
        name: Field name used in the error message.
        value: The (finite) value to check.
        bound: The largest value allowed.
        unit: Unit of the value and the bound, for the message (e.g. ``"m"``).
        constant: Name of the module constant holding the bound, for the message.

    Returns:
        ``value``.

    Raises:
        ValueError: If ``value > bound``.
    """
    if value > bound:
        raise ValueError(
            f"{name} must be <= {bound:g} {unit} (rs_gym._validation.{constant}), got {value:g}"
        )
    return value


def unrepresentable(agent: Any) -> str | None:
    """Return why an agent's fields lie outside the representable bounds, or None.

    The filter's fail-closed test (:func:`rs_gym.risk_shadowing`): every
    :class:`rs_gym.Agent` is checked when it is built, so only a field set past the checks
    (``object.__setattr__`` on the frozen dataclass) is found here. NaN fails every test.

    Args:
        agent: An :class:`rs_gym.Agent`.

    Returns:
        A short description naming the field and its bound, or None when the agent is fine.
    """
    s, speed, length, width = agent.s, agent.speed, agent.length, agent.width
    if (
        abs(s) <= MAX_ARC_LENGTH
        and 0.0 <= speed <= MAX_SPEED
        and 0.0 < length <= MAX_SIZE
        and 0.0 < width <= MAX_SIZE
    ):
        return None
    if not abs(s) <= MAX_ARC_LENGTH:
        return f"s {s!r} outside [-{MAX_ARC_LENGTH:g}, {MAX_ARC_LENGTH:g}] m"
    if not 0.0 <= speed <= MAX_SPEED:
        return f"speed {speed!r} outside [0, {MAX_SPEED:g}] m/s"
    field, value = ("length", length) if not 0.0 < length <= MAX_SIZE else ("width", width)
    return f"{field} {value!r} outside (0, {MAX_SIZE:g}] m"
