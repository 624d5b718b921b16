"""Settings of the risk shadowing filter."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rs_gym._validation import check_non_negative, check_positive
from rs_gym.prediction import time_grid

__all__ = ["ShadowingConfig"]


@dataclass(frozen=True)
class ShadowingConfig:
    """Settings of :func:`rs_gym.risk_shadowing` (the paper's section II).

    Attributes:
        horizon: Prediction horizon of the closest encounter model [s]; a multiple of ``dt``.
        dt: Prediction time step [s].
        d_thr: Collision threshold [m]: a pair whose footprints come closer than this has a
            collision point; two reachability areas closer than this overlap.
        margin: Extra safety margin [m] added around every reachability area (the paper's
            discussion); larger margins filter fewer agents.
        expiring_shadows: Beyond the paper: a blocker that leaves an agent's way within the
            horizon ends that agent's area only until then; the agent drives on at its speed
            for the rest of the horizon (:func:`rs_gym.reachability.expire_shadows`). False
            (default): the paper's areas, ending at the first collision point.

    Raises:
        ValueError: If a value is NaN/inf, not positive (``margin``: negative), or ``horizon``
            is not a multiple of ``dt``.
    """

    horizon: float = 8.0
    dt: float = 0.1
    d_thr: float = 1.0
    margin: float = 0.0
    expiring_shadows: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "horizon", check_positive("ShadowingConfig.horizon", self.horizon))
        object.__setattr__(self, "dt", check_positive("ShadowingConfig.dt", self.dt))
        object.__setattr__(self, "d_thr", check_positive("ShadowingConfig.d_thr", self.d_thr))
        object.__setattr__(
            self, "margin", check_non_negative("ShadowingConfig.margin", self.margin)
        )
        if not isinstance(self.expiring_shadows, bool):
            raise ValueError(
                "ShadowingConfig.expiring_shadows must be True or False, got"
                f" {self.expiring_shadows!r}"
            )
        time_grid(self.horizon, self.dt, owner="ShadowingConfig")

    @property
    def times(self) -> NDArray[np.float64]:
        """Prediction times ``0, dt, ..., horizon`` [s]."""
        return time_grid(self.horizon, self.dt, owner="ShadowingConfig")
