"""Settings of the risk shadowing filter."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rs_gym._validation import (
    MAX_HORIZON,
    MAX_MARGIN,
    MAX_TIME_STEPS,
    check_at_most,
    check_non_negative,
    check_positive,
)
from rs_gym.behaviour import BehaviourModel
from rs_gym.prediction import time_grid

__all__ = ["MAX_ARRAY_BYTES", "REAR_END_RULES", "ShadowingConfig", "check_scene_arrays"]

REAR_END_RULES = ("follower", "both")  # values of ShadowingConfig.rear_end (both: literal)
MAX_ARRAY_BYTES = 1e9  # [bytes] largest arrays one filter call may allocate
# Peak bytes per time step of a filter call, measured (ru_maxrss) on scenes up to 60 agents:
ROW_STEP_BYTES = 96  # per agent (or hypothesis row): poses, their views and copies (40-81 seen)
PAIR_STEP_BYTES = 192  # per candidate pair: its entries and d(t) (186 seen, every pair near)


def scene_array_bytes(rows: int, pairs: int, steps: int) -> int:
    """Return the bytes a filter call's arrays take at most: ``rows`` agents, ``pairs`` pairs.

    Args:
        rows: Predicted agents (or behaviour hypothesis rows) of the call.
        pairs: Pairs of rows whose encounters are measured (0: before they are known).
        steps: Time steps of the prediction (``horizon / dt + 1``).

    Returns:
        The estimate [bytes] (:data:`ROW_STEP_BYTES`, :data:`PAIR_STEP_BYTES`).
    """
    return steps * (ROW_STEP_BYTES * rows + PAIR_STEP_BYTES * pairs)


def check_scene_arrays(where: str, rows: int, pairs: int, steps: int) -> None:
    """Refuse a filter call whose arrays would take more than :data:`MAX_ARRAY_BYTES`.

    The memory guard that counts the real scene: called before the poses (``pairs`` 0) and
    again once the candidate pairs are known, before their entries are allocated. It counts
    the worst case, every candidate pair near at every step (a packed queue): a scene
    whose pairs are mostly culled takes less.

    Args:
        where: The caller, for the message.
        rows: Predicted agents (or behaviour hypothesis rows) of the call.
        pairs: Candidate pairs of rows (0: before they are known).
        steps: Time steps of the prediction.

    Raises:
        ValueError: If :func:`scene_array_bytes` exceeds :data:`MAX_ARRAY_BYTES`.
    """
    size = scene_array_bytes(rows, pairs, steps)
    if size > MAX_ARRAY_BYTES:
        counted = f"{rows} agents (or hypothesis rows)" + (f", {pairs} pairs" if pairs else "")
        raise ValueError(
            f"{where}: {counted} x {steps} time steps need about {size / 1e9:.1f} GB of arrays"
            f" (limit {MAX_ARRAY_BYTES / 1e9:g} GB, rs_gym.config.MAX_ARRAY_BYTES): raise"
            " ShadowingConfig.dt, shorten its horizon, or filter fewer agents"
        )


@dataclass(frozen=True)
class ShadowingConfig:
    """Settings of :func:`rs_gym.risk_shadowing` (the paper's section II).

    Attributes:
        horizon: Prediction horizon of the closest encounter model [s]; a multiple of ``dt``,
            at most ``MAX_HORIZON`` (600 s), with ``horizon / dt`` at most ``MAX_TIME_STEPS``
            (100,000).
        dt: Prediction time step [s].
        d_thr: Collision threshold [m], at most ``MAX_MARGIN`` (50 m): a pair whose
            footprints come closer than this has a collision point; two reachability areas
            closer than this overlap.
        margin: Extra safety margin [m] added around every reachability area (the paper's
            discussion), at most ``MAX_MARGIN`` (50 m); larger margins filter fewer agents.
        rear_end: Who gets the collision point of a rear-end encounter (one agent would run
            into the back of the other, :attr:`rs_gym.Encounter.follower`): ``"follower"``
            (default) only the follower, whose area ends there; the leader does not stop for
            an agent behind it; the paper's preset uses it too, as the rule its text and
            results describe (:meth:`rs_gym.pipeline.PipelineConfig.paper`, issue 31).
            ``"both"``: both agents, the paper's literal equations (every collision point is
            recorded for both agents of the pair), ``PipelineConfig.paper(rear_end="both")``.
            Under ``"both"`` a truck turning in front of a fast car has its area cut at the
            point where the car would hit its back, and may be filtered while it stands in
            the ego's way.
        behaviour: Beyond the paper: the other agents' behaviour model
            (:class:`rs_gym.behaviour.BehaviourModel`, a few constant-acceleration hypotheses
            each): an agent is kept if any of its hypotheses reaches the ego's area, and a
            blocker's collision point ends an area only if every hypothesis of the blocker
            gives it one. None (default): constant speed, the paper's prediction; so is a model
            with every interval zero (same result, computed per hypothesis).
        expiring_shadows: Beyond the paper: a blocker that leaves an agent's way within the
            horizon ends that agent's area only until then; the agent drives on at its speed
            for the rest of the horizon (:func:`rs_gym.reachability.expire_shadows`). False
            (default): the paper's areas, ending at the first collision point. With a
            ``behaviour`` model only :func:`rs_gym.multipath.risk_shadowing_hypotheses`
            supports it (per behaviour row: a blocker crossing the way at any speed it may
            take still leaves it); :func:`rs_gym.risk_shadowing` refuses that combination.

    Raises:
        ValueError: If a value is NaN/inf, not positive (``margin``: negative), above its
            bound (:mod:`rs_gym._validation`), or ``horizon`` is not a multiple of ``dt``,
            ``rear_end`` is not a known rule, or the time grid is so fine that a three-agent
            scene would need more than about 1 GB of arrays. The filter call checks the same
            for its real number of agents (:func:`check_scene_arrays`).
    """

    horizon: float = 8.0
    dt: float = 0.1
    d_thr: float = 1.0
    margin: float = 0.0
    rear_end: str = "follower"
    behaviour: BehaviourModel | None = None
    expiring_shadows: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "horizon", check_positive("ShadowingConfig.horizon", self.horizon))
        object.__setattr__(self, "dt", check_positive("ShadowingConfig.dt", self.dt))
        d_thr = check_positive("ShadowingConfig.d_thr", self.d_thr)
        margin = check_non_negative("ShadowingConfig.margin", self.margin)
        check_at_most("ShadowingConfig.d_thr", d_thr, MAX_MARGIN, "m", "MAX_MARGIN")
        check_at_most("ShadowingConfig.margin", margin, MAX_MARGIN, "m", "MAX_MARGIN")
        object.__setattr__(self, "d_thr", d_thr)
        object.__setattr__(self, "margin", margin)
        if self.rear_end not in REAR_END_RULES:
            raise ValueError(
                f"ShadowingConfig.rear_end must be one of {', '.join(map(repr, REAR_END_RULES))},"
                f" got {self.rear_end!r}"
            )
        if not isinstance(self.expiring_shadows, bool):
            raise ValueError(
                "ShadowingConfig.expiring_shadows must be True or False, got"
                f" {self.expiring_shadows!r}"
            )
        if self.behaviour is not None and not isinstance(self.behaviour, BehaviourModel):
            raise ValueError(
                "ShadowingConfig.behaviour must be a BehaviourModel or None, got"
                f" {type(self.behaviour).__name__}"
            )
        steps = round(self.horizon / self.dt) + 1  # before time_grid allocates them
        size = scene_array_bytes(3, 3, steps)
        if size > MAX_ARRAY_BYTES:
            raise ValueError(
                f"ShadowingConfig: {steps} time steps need about {size / 1e9:.1f} GB of arrays"
                f" for a three-agent scene (limit {MAX_ARRAY_BYTES / 1e9:g} GB): raise dt or"
                " shorten the horizon"
            )
        check_at_most("ShadowingConfig.horizon", self.horizon, MAX_HORIZON, "s", "MAX_HORIZON")
        if steps - 1 > MAX_TIME_STEPS:
            raise ValueError(
                f"ShadowingConfig: horizon / dt = {steps - 1} time steps, more than"
                f" {MAX_TIME_STEPS} (rs_gym._validation.MAX_TIME_STEPS): raise dt or shorten"
                " the horizon"
            )
        time_grid(self.horizon, self.dt, owner="ShadowingConfig")

    @property
    def times(self) -> NDArray[np.float64]:
        """Prediction times ``0, dt, ..., horizon`` [s]."""
        return time_grid(self.horizon, self.dt, owner="ShadowingConfig")
