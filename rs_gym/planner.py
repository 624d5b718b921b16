"""The Risk Maps behavior planner: a velocity planner along the ego's path.

Risk Maps (Damerow & Eggert 2014; Puphal et al. 2022; the risk shadowing paper, section III-A)
generates candidate velocity profiles ``v^h`` for the ego along its path and picks the one with
the lowest cost ``C = R - U + O``:

- **Candidates**: from the current speed, hold an acceleration ``a_h`` for ``T_h`` seconds, then
  keep the speed reached; speeds are clipped to ``[0, v_max]`` (``v_max`` is the desired, top
  speed; an ego already faster than ``v_max`` is not made to jump down: its ceiling is its
  current speed; an optional ``speed_margin`` raises the ceiling, and an optional
  ``return_deceleration`` brings a candidate above ``v_max`` back to it after its hold).
  Candidate 0 is "keep the current speed", so exact ties go to it: at ``v_max`` every
  accelerating candidate is clipped to the same profile and "keep speed" wins exactly.
- **Risk R** (survival analysis, :mod:`rs_gym.risk`): every other agent is predicted at
  constant speed along its own path (:func:`rs_gym.prediction.predict_poses`, shared with the
  filter). Its collision rate ``collision_rate * exp(-beta * (gap - d_min))`` grows
  exponentially as the exact footprint gap to the ego shrinks (vehicle rectangles, so a 12 m
  truck is a 12 m truck). A constant-speed prediction is uncertain along the path, so each
  predicted footprint is lengthened by ``2 * speed_uncertainty * speed * t`` along its heading
  (0 for a stopped car, nothing sideways, so neighbours in adjacent lanes stay harmless); with
  ``stretch_along_path`` (beyond the paper, opt-in) the lengthened footprint follows the
  agent's path in pieces instead, so it does not stick out of a curve. A
  loss-of-control rate grows with the ego's lateral acceleration ``v^2 |curvature|`` (the
  path's curvature sampled at each candidate's predicted arc length) above a comfortable
  limit, and a cost-free escape rate discounts far-future events. Each event costs its
  severity ``severity_base + severity_gain * dv^2``, ``dv`` the relative speed of the
  collision (the ego's speed for loss of control).
- **Terminal standing risk** (beyond the paper, opt-in: ``PlannerConfig.terminal_horizon``,
  0 by default, i.e. off; 8 s turns it on): a plan that ends standing or creeping (final speed below
  ``terminal_speed``) leaves the ego where it stopped after the horizon too, and an agent
  that reaches that spot later, beyond the horizon, would be missed. So for such a plan the
  risk goes on over ``terminal_horizon`` more seconds (step ``terminal_dt``): the ego stands
  at its final pose (or creeps on at its final speed), every other agent drives on as
  predicted (constant speed, or each behaviour hypothesis, footprints still lengthened by the
  speed uncertainty), and the collision rate each agent *adds* to the one it had at the end of
  the horizon, ``max(rate(t) - rate(horizon), 0)``, is integrated as above (same rates,
  severities at the relative speed, escape rate), weighted by the probability of reaching the
  end of the horizon without an event. Only what the others' motion brings counts: a scene
  that no longer changes (the ego standing behind a standing car) costs what it cost within
  the horizon, no more. So "stop before the conflict area" beats "stop inside it" when the
  agent that will pass is still beyond the horizon. It is part of each agent's risk
  (``Plan.agent_risk``; the sum is ``Plan.terminal_risk``), for the stopping candidates only
  (those ending in the same state are evaluated once), so it costs a small fraction of a
  plan. Its limit: it knows only the agents in the scene; an agent that appears later (a
  vehicle entering the map) is not foreseen.
- **Braking agents stop** (beyond the paper, ``PlannerConfig.braking_stops``, on in the
  default system; it needs a behaviour model that keeps the observed acceleration): an agent
  whose observed deceleration brings it to a stand within the horizon is predicted by that
  braking alone, its constant-speed hypothesis dropped (:func:`stopping_rows`). A car that
  yields to the ego shows it by braking toward its stop, so the ego and the cars that wait
  for it no longer wait for each other; a car that does not brake (a follower that does not
  react to the ego included) keeps its constant-speed hypothesis, so no yield is assumed
  that is not shown (issue 30; the choice and its limits in :mod:`rs_gym.pipeline`).
- **Utility U**: the distance travelled along the ego's path within the horizon, counted only
  up to the end of the route: ``path.length`` is the goal, and driving beyond it earns nothing;
  speed above ``v_max`` earns nothing either (it is credited as ``v_max``). Each step's
  distance is weighted by the probability that no collision or loss of control has happened
  before (the survival without the escape event): the expected progress. Without risk this is
  exactly the distance; with it, distance "after the crash" earns nothing, so driving into an
  obstacle that the model already finds nearly certain to touch never pays.
- **Comfort O**: weighted integrals of acceleration^2 and jerk^2; the jerk includes the step
  from the ego's current acceleration to the first planned one. Speed above ``v_max`` adds a
  weighted integral of the overspeed^2 (zero unless the ego is already faster than ``v_max``
  or a ``speed_margin`` is set).

The command to apply now is the chosen profile's first step ``(v_1 - v_0) / dt``: the planned
acceleration, except that it never asks for a negative speed (a profile that stops within the
first step commands ``-v_0 / dt``) nor a speed above the ceiling (it is 0 at ``v_max``).

Known limits: beyond the horizon only plans that end standing or creeping are judged (the
terminal standing risk); the prediction is constant speed (no reaction of the others; the speed
uncertainty stands in for it), and the rate of a gap accumulates over time even when nothing
moves, so two vehicles standing less than about 1 m apart already count as a near-certain
contact (the planner then holds still rather than creep on).

Everything is vectorised over candidates x agents x times with numpy. The same planner with the
same :class:`PlannerConfig` is the paper's "baseline" (fed every agent) and "risk shadowing"
(fed the relevant agents only).

Examples:
    >>> from rs_gym.agent import Agent
    >>> from rs_gym.path import Path
    >>> road = Path([[0.0, 0.0], [500.0, 0.0]])
    >>> plan = RiskMapsPlanner().plan(Agent("ego", road, s=0.0, speed=12.0), [])
    >>> plan.index, plan.acceleration
    (0, 0.0)
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rs_gym._validation import check_finite, check_non_negative, check_positive
from rs_gym.agent import Agent, check_agents
from rs_gym.behaviour import CONSTANT_SPEED, BehaviourModel, HypothesisRows
from rs_gym.prediction import predict_poses, time_grid
from rs_gym.risk import (
    collision_severity,
    curve_rate,
    gap_rate,
    rectangle_gap,
    survival_risk,
)

__all__ = [
    "FOLLOWER_ANGLE",
    "Plan",
    "PlannerConfig",
    "RiskMapsPlanner",
    "followers",
    "stopping_rows",
]

_OWNER = "PlannerConfig"
MAX_ARRAY_BYTES = 1e9  # [bytes] largest arrays a config may imply (one plan, one other agent)
_PLAN_ARRAYS = 16  # about this many float arrays of candidates x times per plan
FOLLOWER_ANGLE = 45.0  # [deg] a follower heads within this angle of the ego's path
_FOLLOWER_COS = math.cos(math.radians(FOLLOWER_ANGLE))
_RATE_EXPONENT = 36.0  # exact gaps only where the collision rate exceeds exp(-36) of its peak


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of :class:`RiskMapsPlanner`; the defaults serve every scenario and both systems.

    Costs are in metres of travel (the utility's unit): a cost of 10 is worth driving 10 m less.
    The defaults were chosen once, from the behaviour they produce in the tests, to make a
    careful urban driver (measured with replanning every 0.1 s):

    - nothing at stake: "keep speed" wins exactly (acceleration 0, no oscillation) at
      ``v_max``; below it the ego accelerates gently (1 m/s^2, then 0.5) up to ``v_max``;
    - a stopped car ahead: brakes early and comfortably (1-3 m/s^2), stops about 2 m behind
      it; too close for that, brakes hard (up to 6 m/s^2) rather than touch it;
    - a car about to cross its path: lets it pass (brakes 1-2 m/s^2) and keeps about 3-4 m
      of gap; a crossing car far from any conflict, or a car in the adjacent oncoming lane
      (2.2 m lateral gap): no reaction at all;
    - following a slower car (10 m/s): settles at about 18 m (1.8 s) behind it;
    - a curve: keeps the lateral acceleration below ``lateral_acceleration_max``.

    A contact costs at least ``severity_base`` (500, more than any avoidance manoeuvre: a full
    stop loses at most ``v_max * horizon`` = 96 m of utility plus about 150 of comfort), a
    collision at 12 m/s about 800.

    Attributes:
        v_max: Desired (top) speed [m/s]; 12 m/s (43 km/h) suits urban roads and intersections.
        horizon: Planning horizon [s]; a multiple of ``dt``.
        dt: Time step of the profiles and of the prediction [s].
        accelerations: Held accelerations ``a_h`` of the candidate grid [m/s^2] (0 excluded:
            "keep speed" is always candidate 0).
        hold_times: Durations ``T_h`` for which ``a_h`` is held [s]; afterwards the speed is kept.
        utility_weight: Utility per metre travelled along the path toward the goal [-].
        acceleration_weight: Comfort cost per unit of the integral of acceleration^2
            [m per m^2/s^3].
        jerk_weight: Comfort cost per unit of the integral of jerk^2 [m per m^2/s^5].
        collision_rate: Collision event rate at gap ``d_min`` (the paper's ``1/tau_0``) [1/s].
        collision_beta: Exponential growth of the collision rate per metre of gap lost [1/m].
        d_min: Footprint gap at which the collision rate equals ``collision_rate`` [m].
        severity_base: Cost of any event (contact, loss of control), even at zero relative
            speed [m of travel].
        severity_gain: Cost per (m/s)^2 of relative speed at the collision (of the ego's
            speed for loss of control) [s^2/m].
        curve_rate: Loss-of-control rate at the lateral acceleration limit [1/s].
        curve_beta: Exponential growth of the curve rate per m/s^2 of lateral acceleration
            [s^2/m].
        lateral_acceleration_max: Comfortable lateral acceleration ``v^2 |curvature|``
            [m/s^2]; the curve rate makes the planner stay somewhat below it.
        escape_rate: Rate of the cost-free escape event that discounts far-future risk [1/s].
        speed_uncertainty: Along-path uncertainty of the constant-speed prediction, as a
            fraction of the distance the other agent drives [-]: its footprint is lengthened
            by ``2 * speed_uncertainty * speed * t`` along its heading (0: bare footprints).
        stretch_along_path: Beyond the paper: the lengthened footprint follows the other
            agent's path (pieces of at most ``stretch_piece`` of stretch each, centred on
            the path and heading along it) instead of one straight rectangle along its
            heading, which sticks out of a curve: a turning car 8 s ahead at 10 m/s is
            stretched by 32 m, and a straight rectangle that long reaches about 10 m outside
            a 12 m turn radius, onto whoever waits beside the turn. On a straight path both
            are the same footprint. False (default): the straight rectangle. Measured on
            the dense suite's 67 left turns (seed 1000, both default systems, the other
            routes not run), it is off by default because the straight rectangle's excess was
            keeping the ego back: alone it made the ego more decisive (baseline goal 0.82 ->
            0.90) but more often caught inside the intersection (collisions: baseline
            1 -> 3, shadowing 0 -> 1); with ``terminal_horizon=8`` too, left 1011 and 1018
            no longer collide (baseline goal 0.88), but left 1053 does, in both systems
            (the ego creeps past its stop line into a gap, aborts when the oncoming stream
            speeds up, and stops in the way of a truck still 60 m away;
            ``tests/test_dense_safety``).
        stretch_piece: With ``stretch_along_path``: the most stretch one piece carries [m].
            A piece is straight, ``L + p`` long (``L`` the bare length, ``p`` its share of the
            stretch), so on a curve of radius R its ends leave the footprint swept along the
            path by up to about ``p (2 L + p) / (8 R)`` more than a bare vehicle's (0.54 m
            for a car at the default 4 m and R = 12 m; 0.27 m measured in
            ``tests/test_path_stretch``, against about 10 m for the one straight rectangle).
            Smaller is closer to the curve and costs more pieces.
        speed_margin: How far candidates may exceed ``v_max`` [m/s]; 0 (default) clips them
            to ``[0, v_max]``. With a margin, progress still counts only up to ``v_max`` and
            ``overspeed_weight`` pulls the speed back, so the planner may briefly speed up to
            avoid a risk and then return to ``v_max`` (the paper's baseline in Fig. 5).
        overspeed_weight: Cost per unit of the integral of ``(v - v_max)^2`` above ``v_max``
            [m per m^2/s]; only matters with a ``speed_margin`` or an ego faster than ``v_max``.
        return_deceleration: With a ``speed_margin``: after its hold, a candidate above
            ``v_max`` comes back down to ``v_max`` at this rate [m/s^2] instead of keeping its
            speed, so "speed up to pass first, then return to the desired speed" (the paper's
            Fig. 5 baseline) is one candidate; 0 (default): candidates keep the speed reached.
            Candidate 0 ("keep speed") always keeps it.
        followers_yield: Beyond the paper: an agent following the ego in its lane (behind
            it, heading the same way, within the two half widths of the ego's path) is
            predicted to brake for the ego, as the follower of a rear end must
            (:func:`followers`): it adds no collision risk, so the planner never trades a
            collision ahead for a predicted rear end from behind (a constant-speed follower
            made creeping into a car ahead look cheaper than waiting). False (default): every
            agent at constant speed, the paper's prediction.
        braking_stops: Beyond the paper, with a behaviour model that keeps the observed
            acceleration (``BehaviourModel.keep_acceleration``; ignored without one): an
            agent *seen braking to a stand* (its kept deceleration stops it within the
            horizon) is predicted by that braking, without its constant-speed hypothesis
            (:func:`stopping_rows`). A car that yields shows it: it brakes toward its stop
            before the ego's way, and that is what it is predicted to do, so the ego no longer
            waits for a car that is waiting for it. It assumes no yield that is not shown: a
            car that does not brake keeps its constant-speed hypothesis (a follower that does
            not brake for the ego pushes it, as in the paper), and one that brakes to a stop
            inside the ego's way is predicted standing there. Constant speed already predicts
            a car that has stopped to stay stopped; this predicts a car that is stopping to
            stop. The filter keeps the constant-speed hypothesis (it can only keep more
            agents than the planner needs). False (default): the paper's planner. Issue 30
            (docs/planner.md, "Decisive in crowds").
        terminal_horizon: Beyond the paper: how long a plan that ends standing is taken to
            stand at its final pose after the horizon [s] (the *terminal standing risk*,
            module docstring, :attr:`Plan.terminal_risk`); 0 switches it off (the paper's planner,
            which judges every plan within the horizon only). Default 0 (off). The value to
            turn it on with is 8 s, one more planning horizon: a stopped ego needs a free way
            to leave, and the time it waits for one is of the order of the horizon it plans
            with (the decision's stop check looks two horizons ahead for the same reason,
            ``PipelineConfig.stop_horizon_factor``). Off by default because it did not pay
            for itself: on in both default systems, the 201-episode dense suite (seed 1000)
            kept one baseline collision (left 1011 instead of left 1018) and lost goals
            (baseline 187 -> 183; unseen seeds 5000-5019: 56 -> 53), jerk rose, and the
            shadowing system's false filters grew (0 -> 15 entries in one episode). Left
            1011 fails through the speed-uncertainty stretch, a straight rectangle along a
            turning car's heading that sticks out of its curve; ``stretch_along_path``
            removes that failure and adds another (see there, and
            ``tests/test_dense_safety``).
        terminal_dt: Time step of the terminal standing risk [s]; ``terminal_horizon`` must
            be a multiple of it. Default 1 s: beyond the horizon every other footprint is
            lengthened by at least ``2 * speed_uncertainty * horizon`` = 3.2 s of its own
            travel, so it covers any fixed spot for at least about 3.2 s as it passes, and
            1 s steps sample every pass at least three times (a standing agent adds nothing).
        terminal_speed: A plan whose final speed is below this ends standing or creeping
            [m/s]; its terminal standing risk is judged with the ego going on at that final
            speed. Default 1 m/s: slower, the ego does not clear a conflict area (its own
            4.5 m plus a 3.5 m lane) within the 8 s terminal horizon, so it stays in the way
            of whoever comes; faster plans leave the area by themselves and are judged within
            the horizon only, as before.

    Raises:
        ValueError: If a value is NaN/inf or out of range (naming the field), the horizon is
            not a multiple of ``dt``, or a candidate grid is empty.
    """

    v_max: float = 12.0
    horizon: float = 8.0
    dt: float = 0.1
    accelerations: tuple[float, ...] = (-6.0, -4.0, -3.0, -2.0, -1.0, -0.5, 0.5, 1.0, 2.0, 3.0)
    hold_times: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0, 8.0)
    utility_weight: float = 1.0
    acceleration_weight: float = 1.0
    jerk_weight: float = 0.1
    collision_rate: float = 10.0
    collision_beta: float = 4.0
    d_min: float = 0.0
    severity_base: float = 500.0
    severity_gain: float = 2.0
    curve_rate: float = 0.2
    curve_beta: float = 4.0
    lateral_acceleration_max: float = 3.0
    escape_rate: float = 0.1
    speed_uncertainty: float = 0.2
    stretch_along_path: bool = False
    stretch_piece: float = 4.0
    speed_margin: float = 0.0
    overspeed_weight: float = 1.0
    return_deceleration: float = 0.0
    followers_yield: bool = False
    braking_stops: bool = False
    terminal_horizon: float = 0.0
    terminal_dt: float = 1.0
    terminal_speed: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.followers_yield, bool):
            raise ValueError(
                f"{_OWNER}.followers_yield must be True or False, got {self.followers_yield!r}"
            )
        if not isinstance(self.braking_stops, bool):
            raise ValueError(
                f"{_OWNER}.braking_stops must be True or False, got {self.braking_stops!r}"
            )
        if not isinstance(self.stretch_along_path, bool):
            raise ValueError(
                f"{_OWNER}.stretch_along_path must be True or False, got"
                f" {self.stretch_along_path!r}"
            )
        for name in (
            "v_max",
            "horizon",
            "dt",
            "collision_rate",
            "curve_rate",
            "terminal_dt",
            "stretch_piece",
        ):
            object.__setattr__(self, name, check_positive(f"{_OWNER}.{name}", getattr(self, name)))
        for name in (
            "utility_weight",
            "acceleration_weight",
            "jerk_weight",
            "collision_beta",
            "severity_base",
            "severity_gain",
            "curve_beta",
            "lateral_acceleration_max",
            "escape_rate",
            "speed_uncertainty",
            "speed_margin",
            "overspeed_weight",
            "return_deceleration",
            "terminal_horizon",
            "terminal_speed",
        ):
            value = check_non_negative(f"{_OWNER}.{name}", getattr(self, name))
            object.__setattr__(self, name, value)
        object.__setattr__(self, "d_min", check_finite(f"{_OWNER}.d_min", self.d_min))
        object.__setattr__(self, "accelerations", self._grid("accelerations", positive=False))
        object.__setattr__(self, "hold_times", self._grid("hold_times", positive=True))
        steps = round(self.horizon / self.dt) + 1  # before time_grid allocates them
        size = _PLAN_ARRAYS * 8 * self.n_candidates * steps
        if size > MAX_ARRAY_BYTES:
            raise ValueError(
                f"{_OWNER}: {self.n_candidates} candidates x {steps} time steps need about"
                f" {size / 1e9:.1f} GB of arrays per plan (limit {MAX_ARRAY_BYTES / 1e9:g} GB):"
                " raise dt, shorten the horizon or use fewer candidates"
            )
        time_grid(self.horizon, self.dt, owner=_OWNER)
        if self.terminal_horizon > 0.0:
            steps = round(self.terminal_horizon / self.terminal_dt)
            if steps < 1 or abs(steps * self.terminal_dt - self.terminal_horizon) > (
                1e-6 * self.terminal_horizon
            ):
                raise ValueError(
                    f"{_OWNER}.terminal_horizon ({self.terminal_horizon}) must be a positive"
                    f" multiple of {_OWNER}.terminal_dt ({self.terminal_dt}), or 0 (off)"
                )

    def _grid(self, name: str, *, positive: bool) -> tuple[float, ...]:
        values = getattr(self, name)
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence):
            raise ValueError(f"{_OWNER}.{name} must be a sequence of numbers, got {values!r}")
        if len(values) == 0:
            raise ValueError(
                f"{_OWNER}.{name} is empty: the candidate grid needs at least one value"
                f" (default {getattr(PlannerConfig, name)})"
            )
        check = check_positive if positive else check_finite
        result = tuple(check(f"{_OWNER}.{name}[{k}]", v) for k, v in enumerate(values))
        if not positive and any(v == 0.0 for v in result):
            raise ValueError(
                f"{_OWNER}.{name} must not contain 0: 'keep speed' is always candidate 0"
            )
        return result

    @property
    def times(self) -> NDArray[np.float64]:
        """Planning times ``0, dt, ..., horizon`` [s]."""
        return time_grid(self.horizon, self.dt, owner=_OWNER)

    @property
    def terminal_times(self) -> NDArray[np.float64]:
        """Times ``horizon, horizon + terminal_dt, ..., horizon + terminal_horizon`` [s].

        Empty when the terminal standing risk is off (``terminal_horizon == 0``).
        """
        if self.terminal_horizon == 0.0:
            return np.zeros(0)
        steps = round(self.terminal_horizon / self.terminal_dt)
        times: NDArray[np.float64] = self.horizon + np.arange(steps + 1) * self.terminal_dt
        return times

    @property
    def n_candidates(self) -> int:
        """Number of candidate profiles: ``1 + len(accelerations) * len(hold_times)``."""
        return 1 + len(self.accelerations) * len(self.hold_times)


@dataclass(frozen=True, eq=False)
class Plan:
    """The result of :meth:`RiskMapsPlanner.plan`: the chosen profile and every candidate's costs.

    All arrays are read-only. Costs are in metres of travel (see :class:`PlannerConfig`).

    Attributes:
        index: Index of the chosen candidate (the argmin of ``cost``; 0 is "keep speed").
        acceleration: The command to apply now [m/s^2]: the chosen profile's first step.
        speeds: The chosen speed profile ``(T,)`` [m/s] at ``times``.
        profiles: Every candidate's speed profile ``(n_candidates, T)`` [m/s].
        risk: Collision plus curve risk per candidate ``(n_candidates,)``.
        utility: Utility per candidate ``(n_candidates,)``.
        comfort: Comfort cost per candidate ``(n_candidates,)``.
        cost: ``risk - utility + comfort`` per candidate ``(n_candidates,)``.
        times: Planning times ``(T,)`` [s].
        candidates: ``(n_candidates, 2)`` held acceleration [m/s^2] and hold time [s] of each
            candidate (``(0, 0)`` for "keep speed").
        agent_ids: Ids of the other agents, in input order.
        agent_risk: Collision risk per candidate and agent ``(n_candidates, n_agents)``.
        curve_risk: Loss-of-control risk per candidate ``(n_candidates,)``.
        min_gap: Smallest predicted gap per candidate and agent ``(n_candidates, n_agents)``
            [m], as the risk model sees it: the other footprints lengthened by the speed
            uncertainty (the bare footprints at t = 0), within the horizon.
        terminal_risk: The part of ``risk`` that is the terminal standing risk, per
            candidate ``(n_candidates,)`` (0 for a plan that does not end standing; see the
            module docstring); ``agent_risk`` includes it.
    """

    index: int
    acceleration: float
    speeds: NDArray[np.float64]
    profiles: NDArray[np.float64]
    risk: NDArray[np.float64]
    utility: NDArray[np.float64]
    comfort: NDArray[np.float64]
    cost: NDArray[np.float64]
    times: NDArray[np.float64]
    candidates: NDArray[np.float64]
    agent_ids: tuple[str, ...] = field(default=())
    agent_risk: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    curve_risk: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    min_gap: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    terminal_risk: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def __repr__(self) -> str:
        a_h, t_h = self.candidates[self.index]
        return (
            f"Plan(index={self.index}, acceleration={self.acceleration:.3f}, "
            f"a_h={a_h:g}, T_h={t_h:g}, cost={self.cost[self.index]:.3f}, "
            f"risk={self.risk[self.index]:.3f}, utility={self.utility[self.index]:.3f}, "
            f"comfort={self.comfort[self.index]:.3f})"
        )


class RiskMapsPlanner:
    """Risk Maps velocity planner: the candidate with the lowest ``risk - utility + comfort`` wins.

    The planner holds no state between calls: every :meth:`plan` starts from the scene it is
    given, so the same instance serves any number of egos and scenes.

    Args:
        config: Planner settings; ``None`` for the defaults of :class:`PlannerConfig`.

    Raises:
        ValueError: If ``config`` is not a :class:`PlannerConfig`.

    Examples:
        >>> from rs_gym.agent import Agent
        >>> from rs_gym.path import Path
        >>> road = Path([[0.0, 0.0], [500.0, 0.0]])
        >>> ego = Agent("ego", road, s=0.0, speed=12.0)
        >>> stopped = Agent("car", road, s=40.0, speed=0.0)
        >>> RiskMapsPlanner().plan(ego, [stopped]).acceleration < -1.0
        True
    """

    def __init__(self, config: PlannerConfig | None = None) -> None:
        if config is None:
            config = PlannerConfig()
        if not isinstance(config, PlannerConfig):
            raise ValueError(
                f"RiskMapsPlanner: config must be a PlannerConfig or None, got"
                f" {type(config).__name__}"
            )
        self._config = config
        self._times = config.times
        grid = [(a, t) for a in config.accelerations for t in config.hold_times]
        self._candidates = np.array([(0.0, 0.0), *grid], dtype=float)
        self._held = np.minimum(self._times[None, :], self._candidates[:, 1:])
        self._terminal_times = config.terminal_times
        for array in (self._times, self._candidates, self._held, self._terminal_times):
            array.setflags(write=False)

    def __repr__(self) -> str:
        return f"RiskMapsPlanner({self._config!r})"

    @property
    def config(self) -> PlannerConfig:
        """The planner's settings (read-only)."""
        return self._config

    @property
    def times(self) -> NDArray[np.float64]:
        """Planning times ``0, dt, ..., horizon`` [s] (read-only)."""
        return self._times

    @property
    def candidates(self) -> NDArray[np.float64]:
        """``(n_candidates, 2)`` held acceleration [m/s^2] and hold time [s]; row 0 keeps speed."""
        return self._candidates

    def profiles(self, speed: float) -> NDArray[np.float64]:
        """Return the candidate speed profiles ``(n_candidates, T)`` from ``speed`` [m/s].

        Each holds its acceleration for its hold time and then keeps the speed reached,
        clipped to ``[0, max(v_max + speed_margin, speed)]``; with a ``return_deceleration``,
        one above ``v_max`` after its hold comes back down to ``v_max`` at that rate.
        """
        cfg = self._config
        ceiling = max(cfg.v_max + cfg.speed_margin, speed)
        profiles: NDArray[np.float64] = np.clip(
            speed + self._candidates[:, :1] * self._held, 0.0, ceiling
        )
        if cfg.return_deceleration > 0.0:
            # after its hold, a candidate above v_max comes back down to it (row 0 keeps speed)
            after = np.maximum(self._times[None, :] - self._candidates[1:, 1:], 0.0)
            above = profiles[1:] > cfg.v_max
            back = np.maximum(profiles[1:] - cfg.return_deceleration * after, cfg.v_max)
            profiles[1:] = np.where(above, back, profiles[1:])
        return profiles

    def plan(
        self,
        ego: Agent,
        others: Sequence[Agent],
        *,
        acceleration: float = 0.0,
        behaviour: BehaviourModel | None = None,
        queued: Collection[str] | None = None,
    ) -> Plan:
        """Plan the ego's velocity along its path.

        Args:
            ego: The ego agent (its ``path``, ``s``, ``speed``, ``length`` and ``width``).
            others: The other agents to consider (all of them for the baseline, the relevant
                ones with risk shadowing). The result does not depend on their order.
            acceleration: The ego's current acceleration [m/s^2], so the first jerk counts.
            behaviour: Beyond the paper: the others' behaviour model
                (:mod:`rs_gym.behaviour`): every hypothesis of an agent is predicted, and at
                each time the agent's collision rate is that of its closest hypothesis (one
                vehicle, counted once). None: constant speed.
            queued: With a ``queued_only`` behaviour: the ids of the queued agents, judged on
                the whole scene (the planner may see only part of it); None: judged among
                ``others``.

        Returns:
            The :class:`Plan`.

        Raises:
            ValueError: If the scene is invalid (see :func:`rs_gym.agent.check_agents`) or
                ``acceleration`` is not finite.
        """
        others = check_agents(ego, others)
        acceleration = check_finite("RiskMapsPlanner.plan: acceleration", acceleration)
        cfg = self._config
        profiles = self.profiles(ego.speed)
        travelled = _cumulative_distance(profiles, cfg.dt)
        with np.errstate(over="ignore", invalid="ignore"):  # refused below if it overflows
            comfort = _comfort(profiles, acceleration, cfg)
        # Sorted by id, so the sums (hence the argmin) are bitwise independent of input order.
        order = np.array(sorted(range(len(others)), key=lambda k: others[k].id), dtype=int)
        ranked = [others[k] for k in order]
        yielding = followers(ego, ranked) if cfg.followers_yield else np.zeros(len(ranked), bool)
        agent_risk, curve_risk, no_event, min_gap, terminal = self._risk(
            ego,
            [a for a, y in zip(ranked, yielding, strict=True) if not y],
            profiles,
            ego.s + travelled,
            behaviour,
            queued,
        )
        if np.any(yielding):  # followers brake for the ego: no risk, their gap now
            full_risk = np.zeros((len(profiles), len(ranked)))
            full_risk[:, ~yielding] = agent_risk
            full_gap = np.empty((len(profiles), len(ranked)))
            full_gap[:, ~yielding] = min_gap
            behind = [a for a, y in zip(ranked, yielding, strict=True) if y]
            full_gap[:, yielding] = _initial_gap(ego, behind)
            agent_risk, min_gap = full_risk, full_gap
        utility = cfg.utility_weight * _progress(ego, profiles, no_event, cfg)
        risk = agent_risk.sum(axis=1) + curve_risk
        cost = risk - utility + comfort
        if np.isnan(cost).any() or not np.isfinite(cost).any():
            bad = "NaN" if np.isnan(cost).any() else "inf"
            raise ValueError(
                f"RiskMapsPlanner.plan: candidate costs are {bad} (risk {risk[0]:.3g}, utility"
                f" {utility[0]:.3g}, comfort {comfort[0]:.3g} for 'keep speed'), so no plan"
                f" can be chosen: check acceleration ({acceleration!r} m/s^2) and the"
                " PlannerConfig weights for values too large for float arithmetic"
            )
        index = int(np.argmin(cost))
        inverse = np.argsort(order)
        agent_risk, min_gap = agent_risk[:, inverse], min_gap[:, inverse]
        arrays = (profiles, risk, utility, comfort, cost, agent_risk, curve_risk, min_gap, terminal)
        for array in arrays:
            array.setflags(write=False)
        return Plan(
            index=index,
            acceleration=float((profiles[index, 1] - profiles[index, 0]) / cfg.dt),
            speeds=profiles[index],
            profiles=profiles,
            risk=risk,
            utility=utility,
            comfort=comfort,
            cost=cost,
            times=self._times,
            candidates=self._candidates,
            agent_ids=tuple(a.id for a in others),
            agent_risk=agent_risk,
            curve_risk=curve_risk,
            min_gap=min_gap,
            terminal_risk=terminal,
        )

    def _risk(
        self,
        ego: Agent,
        others: Sequence[Agent],
        profiles: NDArray[np.float64],
        arclength: NDArray[np.float64],
        behaviour: BehaviourModel | None = None,
        queued: Collection[str] | None = None,
    ) -> tuple[NDArray[np.float64], ...]:
        """Return ``(agent_risk, curve_risk, no_event, min_gap, terminal)`` of every candidate.

        Shapes: ``(C, N)``, ``(C,)``, ``(C, K)`` (see :func:`rs_gym.risk.survival_risk`),
        ``(C, N)`` and ``(C,)``, for C candidates, N others and K steps. ``agent_risk``
        includes the terminal standing risk, whose sum over the agents is ``terminal``.
        """
        cfg = self._config
        # Step k covers (t_{k-1}, t_k]; its rates are sampled at its end, t_1 ... t_K.
        speed, arc = profiles[:, 1:], arclength[:, 1:]
        ego_xy = ego.path.position(arc)  # (C, K, 2)
        ego_dir = ego.path.direction(arc)
        lateral = np.square(speed) * np.abs(ego.path.curvature(arc))
        c_rate = curve_rate(
            lateral, rate=cfg.curve_rate, beta=cfg.curve_beta, limit=cfg.lateral_acceleration_max
        )
        c_sev = collision_severity(speed, base=cfg.severity_base, gain=cfg.severity_gain)
        rows = None
        if others:
            if behaviour is not None:
                rows = behaviour.rows(others, queued=queued)
                if cfg.braking_stops:  # an agent braking to a stand is predicted to stop
                    rows = stopping_rows(rows, others, cfg.horizon)
            gap, rel_speed = _gaps(ego, others, self._times[1:], ego_xy, ego_dir, speed, cfg, rows)
            rates = gap_rate(gap, rate=cfg.collision_rate, beta=cfg.collision_beta, d_min=cfg.d_min)
            sev = collision_severity(rel_speed, base=cfg.severity_base, gain=cfg.severity_gain)
            min_gap = np.minimum(gap.min(axis=-1), _initial_gap(ego, others))
        else:
            rates = sev = np.zeros((len(profiles), 0, speed.shape[1]))
            min_gap = np.zeros((len(profiles), 0))
        agent_risk, curve_risk, no_event = survival_risk(
            rates, sev, c_rate, c_sev, escape_rate=cfg.escape_rate, dt=cfg.dt
        )
        terminal = np.zeros(len(profiles))
        if others and self._terminal_times.size:
            standing = np.flatnonzero(profiles[:, -1] < cfg.terminal_speed)
            if standing.size:
                # survival to the end of the horizon, the escape event included
                survived = no_event[standing, -1] * math.exp(-cfg.escape_rate * cfg.horizon)
                extra = survived[:, None] * self._terminal_risk(
                    ego, others, arclength[standing, -1], profiles[standing, -1], rows
                )
                agent_risk[standing] += extra
                terminal[standing] = extra.sum(axis=1)
        return agent_risk, curve_risk, no_event, min_gap, terminal

    def _terminal_risk(
        self,
        ego: Agent,
        others: Sequence[Agent],
        final: NDArray[np.float64],
        final_speed: NDArray[np.float64],
        rows: HypothesisRows | None,
    ) -> NDArray[np.float64]:
        """Terminal standing risk ``(S, N)`` of S plans ending at arc lengths ``final``.

        Conditional on reaching the end of the horizon without an event (the caller weights it
        with that survival): over ``terminal_times`` the ego goes on from its final pose at its
        final speed ``final_speed`` (below ``terminal_speed``: it stands or creeps) while
        every other agent (each behaviour hypothesis) drives on as predicted; the rate each
        adds to what it already had at the horizon, ``max(rate(t) - rate(horizon), 0)``, is
        integrated with the survival analysis of :func:`rs_gym.risk.survival_risk` (its
        escape rate included), at the severity of the relative speed. Plans that end in the
        same state share one evaluation.
        """
        cfg = self._config
        # one evaluation per distinct final state (arc length, speed): one for a standing ego
        order = np.lexsort((final_speed, final))
        arc_end, speed_end = final[order], final_speed[order]
        first = np.ones(len(order), dtype=bool)
        first[1:] = (arc_end[1:] != arc_end[:-1]) | (speed_end[1:] != speed_end[:-1])
        inverse = np.empty(len(order), dtype=np.intp)
        inverse[order] = np.cumsum(first) - 1
        states = np.stack([arc_end[first], speed_end[first]], axis=1)
        times = self._terminal_times
        ego_speed = np.broadcast_to(states[:, 1:], (len(states), len(times)))
        arc = states[:, :1] + ego_speed * (times - times[0])
        ego_xy, ego_dir = ego.path.position(arc), ego.path.direction(arc)
        gap, rel_speed = _gaps(ego, others, times, ego_xy, ego_dir, ego_speed, cfg, rows)
        rates = gap_rate(gap, rate=cfg.collision_rate, beta=cfg.collision_beta, d_min=cfg.d_min)
        added = np.maximum(rates[..., 1:] - rates[..., :1], 0.0)  # (U, N, M)
        sev = collision_severity(rel_speed[..., 1:], base=cfg.severity_base, gain=cfg.severity_gain)
        risk, _, _ = survival_risk(
            added, sev, None, None, escape_rate=cfg.escape_rate, dt=cfg.terminal_dt
        )
        found: NDArray[np.float64] = risk[inverse]
        return found


def stopping_rows(rows: HypothesisRows, agents: Sequence[Agent], horizon: float) -> HypothesisRows:
    """Return ``rows`` without the constant-speed row of every agent seen braking to a stand.

    An agent *brakes to a stand* when one of its rows is the kept deceleration of
    :attr:`rs_gym.behaviour.BehaviourModel.keep_acceleration` (the agent's own observed
    ``Agent.acceleration``, negative, capped at speed 0; not a fixed ``brake`` interval) and
    that deceleration stops it within ``horizon`` (``speed <= |a| * horizon``).
    Such an agent keeps that row (and any other but constant speed); every other agent keeps
    all its rows. See :attr:`PlannerConfig.braking_stops`.

    Args:
        rows: The behaviour model's hypotheses of ``agents``.
        agents: The agents (``rows.owner`` indexes them).
        horizon: The planning horizon [s].

    Returns:
        The rows, with those constant-speed rows dropped (``rows`` itself when none is).
    """
    observed = np.array([agents[k].acceleration for k in rows.owner.tolist()], dtype=float)
    stops = (rows.acceleration < 0.0) & (rows.cap == 0.0) & (rows.acceleration == observed)
    stops &= rows.speed <= -rows.acceleration * horizon
    if not stops.any():
        return rows
    stopping = np.zeros(int(rows.owner.max()) + 1, dtype=bool)
    stopping[rows.owner[stops]] = True
    keep = ~(stopping[rows.owner] & (rows.acceleration == CONSTANT_SPEED))
    ids = tuple(key for key, k in zip(rows.ids, keep.tolist(), strict=True) if k)
    return HypothesisRows(
        ids,
        rows.owner[keep],
        rows.s[keep],
        rows.speed[keep],
        rows.acceleration[keep],
        rows.cap[keep],
        None if rows.blocks is None else rows.blocks[keep],
    )


def followers(ego: Agent, others: Sequence[Agent]) -> NDArray[np.bool_]:
    """Return which of ``others`` follow the ego in its lane (``(N,)`` booleans).

    A follower's centre projects onto the ego's path behind the ego's rear bumper, within the
    two half widths of the path sideways, and it heads within ``FOLLOWER_ANGLE`` of the path
    there: it drives behind the ego in its lane, and a rear end would be its to avoid.
    """
    if not others:
        return np.zeros(0, dtype=bool)
    xy = np.array([a.position for a in others])
    heading = np.array([a.path.direction(a.s) for a in others])
    along = np.atleast_1d(ego.path.project(xy))
    lateral = np.hypot(*(xy - ego.path.position(along)).T)
    aligned = np.einsum("ij,ij->i", heading, ego.path.direction(along)) >= _FOLLOWER_COS
    width = np.array([a.width for a in others])
    behind = along < ego.s - 0.5 * ego.length
    found: NDArray[np.bool_] = behind & (lateral < 0.5 * (ego.width + width)) & aligned
    return found


def _cumulative_distance(profiles: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """Distance travelled since t = 0 by every profile ``(C, T)`` (trapezoidal rule)."""
    steps = 0.5 * dt * (profiles[:, 1:] + profiles[:, :-1])
    cumulative: NDArray[np.float64] = np.concatenate(
        [np.zeros((len(profiles), 1)), np.cumsum(steps, axis=1)], axis=1
    )
    return cumulative


def _progress(
    ego: Agent, profiles: NDArray[np.float64], no_event: NDArray[np.float64], cfg: PlannerConfig
) -> NDArray[np.float64]:
    """Expected distance covered toward the goal ``ego.path.length`` per profile ``(C,)``.

    Speed above ``v_max`` earns no progress (``v_max`` is the desired speed), nothing counts
    beyond the goal, and each step's progress counts with the probability that no collision
    or loss of control has happened by its end (no progress after a crash, so driving into an
    obstacle that is already almost certain to be hit never pays).
    """
    credited = _cumulative_distance(np.minimum(profiles, cfg.v_max), cfg.dt)
    goal = ego.path.length
    progress = np.minimum(ego.s + credited, goal) - min(ego.s, goal)
    expected: NDArray[np.float64] = (np.diff(progress, axis=1) * no_event).sum(axis=1)
    return expected


def _comfort(
    profiles: NDArray[np.float64], acceleration: float, cfg: PlannerConfig
) -> NDArray[np.float64]:
    """Weighted integrals of acceleration^2, jerk^2 (from ``acceleration``) and overspeed^2."""
    accel = np.diff(profiles, axis=1) / cfg.dt
    jerk = np.diff(accel, axis=1, prepend=acceleration) / cfg.dt
    overspeed = np.maximum(profiles[:, 1:] - cfg.v_max, 0.0)
    comfort: NDArray[np.float64] = cfg.dt * (
        cfg.acceleration_weight * np.square(accel).sum(axis=1)
        + cfg.jerk_weight * np.square(jerk).sum(axis=1)
        + cfg.overspeed_weight * np.square(overspeed).sum(axis=1)
    )
    return comfort


def _gaps(
    ego: Agent,
    others: Sequence[Agent],
    times: NDArray[np.float64],
    ego_xy: NDArray[np.float64],
    ego_dir: NDArray[np.float64],
    ego_speed: NDArray[np.float64],
    cfg: PlannerConfig,
    rows: HypothesisRows | None = None,
    *,
    travelled: NDArray[np.float64] | None = None,
    speeds: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Footprint gaps and relative speeds ``(C, N, K)`` of the ego's candidates to every agent.

    With behaviour ``rows`` every hypothesis is predicted, and each agent's gap is the
    smallest over its hypotheses, with the largest relative speed among those attaining it.

    Every other footprint is lengthened by ``2 * speed_uncertainty * speed * t`` along its
    heading (centre unchanged): a constant-speed prediction is uncertain along the path, not
    across it. The gap is exact where the bounding circles come close enough for the rate to
    matter; farther, the bounding-circle gap (a lower bound of the exact one) is used, where
    the rate is below ``collision_rate * exp(-_RATE_EXPONENT)`` anyway.
    """
    if rows is not None:
        gap, rel_speed = _gaps(
            ego,
            [others[k] for k in rows.owner.tolist()],
            times,
            ego_xy,
            ego_dir,
            ego_speed,
            cfg,
            travelled=rows.travelled(times),
            speeds=rows.speeds(times),
        )
        starts = rows.starts
        closest = np.minimum.reduceat(gap, starts, axis=1)
        attains = np.where(gap == closest[:, rows.owner], rel_speed, -np.inf)
        return closest, np.maximum.reduceat(attains, starts, axis=1)
    if travelled is None:
        arc, xy, direction = predict_poses(others, times)  # (N, K, 2)
        speed = np.array([a.speed for a in others])[None, :, None]
        stretch = 2.0 * cfg.speed_uncertainty * speed * times
    else:
        if speeds is None:
            raise ValueError("_gaps needs the hypotheses' speeds with their travelled distances")
        arc = np.array([a.s for a in others])[:, None] + travelled
        _, xy, direction = predict_poses(others, times, arc)
        speed = speeds[None]
        stretch = 2.0 * cfg.speed_uncertainty * travelled[None]
    bare = np.array([a.length for a in others])[None, :, None]
    length = bare + stretch  # (1, N, K)
    width = np.broadcast_to(np.array([a.width for a in others])[None, :, None], length.shape)
    rel_v = ego_speed[:, None, :, None] * ego_dir[:, None] - speed[..., None] * direction[None]
    rel_speed = np.hypot(rel_v[..., 0], rel_v[..., 1])
    offset = ego_xy[:, None] - xy[None]
    centre = np.hypot(offset[..., 0], offset[..., 1])
    pieces = None
    if cfg.stretch_along_path:
        pieces = _path_pieces(others, arc, direction, stretch[0], bare[0], cfg)
    radius = 0.5 * np.hypot(length, width)  # the one straight rectangle's circle
    if pieces is not None:
        radius = np.where(pieces.bent[None], pieces.radius[None], radius)
    gap = centre - (0.5 * math.hypot(ego.length, ego.width) + radius)
    cutoff = cfg.d_min + _RATE_EXPONENT / cfg.collision_beta if cfg.collision_beta > 0 else np.inf
    c, n, k = np.nonzero(gap < cutoff)
    if pieces is not None and c.size:
        bent = pieces.bent[n, k]
        if bent.any():
            cb, nb, kb = c[bent], n[bent], k[bent]
            gap[cb, nb, kb] = _piece_gaps(
                ego, ego_xy[cb, kb], ego_dir[cb, kb], pieces, nb, kb, cutoff
            )
            c, n, k = c[~bent], n[~bent], k[~bent]
    if c.size:
        gap[c, n, k] = rectangle_gap(
            ego_xy[c, k],
            ego_dir[c, k],
            ego.length,
            ego.width,
            xy[n, k],
            direction[n, k],
            length[0, n, k],
            width[0, n, k],
        )
    return np.maximum(gap, 0.0), rel_speed


def _piece_gaps(
    ego: Agent,
    ego_xy: NDArray[np.float64],
    ego_dir: NDArray[np.float64],
    pieces: _Pieces,
    n: NDArray[np.intp],
    k: NDArray[np.intp],
    cutoff: float,
) -> NDArray[np.float64]:
    """Gaps of E ego poses to the pieced footprints of agents ``n`` at steps ``k`` (``(E,)``).

    The smallest gap over the pieces; exact for the pieces whose bounding circle comes within
    ``cutoff``, the bounding-circle gap (a lower bound) for the others, as in :func:`_gaps`.
    """
    length = pieces.length[n, k][:, None]  # (E, 1)
    width = pieces.width[n][:, None]
    offset = ego_xy[:, None] - pieces.xy[n, k]  # (E, M, 2)
    gap = np.hypot(offset[..., 0], offset[..., 1]) - (
        0.5 * math.hypot(ego.length, ego.width) + 0.5 * np.hypot(length, width)
    )
    near = np.nonzero(gap < cutoff)
    if near[0].size:
        e, m = near
        gap[near] = rectangle_gap(
            ego_xy[e],
            ego_dir[e],
            ego.length,
            ego.width,
            pieces.xy[n[e], k[e], m],
            pieces.direction[n[e], k[e], m],
            length[e, 0],
            width[e, 0],
        )
    found: NDArray[np.float64] = gap.min(axis=1)
    return found


@dataclass(frozen=True)
class _Pieces:
    """A stretched footprint as pieces along the agent's path (:func:`_path_pieces`).

    Attributes:
        xy: Piece centres ``(N, K, M, 2)`` [m].
        direction: Piece headings ``(N, K, M, 2)``: the path's direction at each centre.
        length: Piece length ``(N, K)`` [m]: the bare length plus one M-th of the stretch.
        bent: ``(N, K)``: whether the path turns within the stretched footprint (some piece
            heads otherwise than the centre); only these need the pieces, elsewhere the one
            straight rectangle is the same footprint.
        radius: ``(N, K)`` [m]: a circle about the predicted centre that holds every piece
            (used where the footprint is bent).
        width: ``(N,)`` [m]: the agents' widths.
    """

    xy: NDArray[np.float64]
    direction: NDArray[np.float64]
    length: NDArray[np.float64]
    bent: NDArray[np.bool_]
    radius: NDArray[np.float64]
    width: NDArray[np.float64]


def _path_pieces(
    others: Sequence[Agent],
    arc: NDArray[np.float64],
    heading: NDArray[np.float64],
    stretch: NDArray[np.float64],
    bare: NDArray[np.float64],
    cfg: PlannerConfig,
) -> _Pieces:
    """Split every stretched footprint into M pieces that follow the agent's path.

    The uncertain footprint covers the arc lengths ``[l - L/2 - u, l + L/2 + u]`` of the
    agent's path (``l`` its predicted centre, ``L`` its bare length, ``2u`` the stretch). Its
    centre range ``[l - u, l + u]`` is cut into M equal parts; piece m is the footprint
    centred at the middle of part m, on the path there, lengthened by the part's width
    ``2u / M``. On a straight stretch of path the pieces tile the one long rectangle exactly;
    on a curve they follow it instead of sticking out along the heading (a 32 m straight
    rectangle of a turning car reaches 10 m beyond a 12 m radius). ``M`` is the smallest
    count that keeps every piece's extension within ``cfg.stretch_piece``.
    """
    count = max(1, math.ceil(float(stretch.max(initial=0.0)) / cfg.stretch_piece))
    n_agents, steps = arc.shape
    part = stretch / count  # (N, K)
    fractions = (np.arange(count) + 0.5) / count - 0.5  # (M,) in (-1/2, 1/2)
    centres = arc[..., None] + stretch[..., None] * fractions  # (N, K, M)
    _, xy, direction = predict_poses(
        others, np.zeros(steps * count), centres.reshape(n_agents, steps * count)
    )
    xy = xy.reshape(n_agents, steps, count, 2)
    direction = direction.reshape(n_agents, steps, count, 2)
    ahead = np.einsum("nkmi,nki->nkm", direction, heading)
    bent = (count > 1) & np.any(ahead < 1.0 - 1e-12, axis=-1)
    # every piece centre lies within (u - part/2) of the centre, along the path or closer
    widths = np.array([a.width for a in others])
    radius = 0.5 * (stretch - part) + 0.5 * np.hypot(bare + part, widths[:, None])
    return _Pieces(xy, direction, bare + part, bent, radius, widths)


def _initial_gap(ego: Agent, others: Sequence[Agent]) -> NDArray[np.float64]:
    """Exact footprint gaps ``(N,)`` between the ego and every agent now (t = 0)."""
    _, xy, direction = predict_poses(others, np.zeros(1))
    return rectangle_gap(
        ego.position,
        ego.path.direction(ego.s),
        ego.length,
        ego.width,
        xy[:, 0],
        direction[:, 0],
        np.array([a.length for a in others]),
        np.array([a.width for a in others]),
    )
