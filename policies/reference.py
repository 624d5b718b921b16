"""Trivial reference agents."""

from __future__ import annotations

from policies.base import EnvPolicy

__all__ = ["ConstantSpeedPolicy"]


class ConstantSpeedPolicy(EnvPolicy):
    """Keeps the current speed (acceleration 0): the reference that ignores everyone."""

    name = "constant-speed"

    def acceleration(self) -> float:
        """Return 0 m/s^2."""
        return 0.0
