"""Behaviour models beyond constant velocity: a few constant-acceleration hypotheses per agent.

The paper predicts every agent at constant speed and names that as its main limitation: a car
queued behind a truck "stays" queued for the whole horizon, a truck that may speed up away
"surely" blocks the car behind it. A :class:`BehaviourModel` gives every other agent an
acceleration interval and samples it at its ends, as constant-acceleration *hypotheses*
(:class:`Hypothesis`): constant speed always; a standing agent may pull away; a moving agent
may brake and may speed up; an agent that accelerates or brakes now may keep doing so
(``keep_acceleration``: its observed :attr:`rs_gym.Agent.acceleration`, the one hypothesis
taken from what the agent shows rather than from a fixed interval). Speeds stay in
``[0, cap]``. Two hypotheses count for the agent's own reach only, never against its shadow
over others: the speed-up with ``speed_up_blocks=False``, and ``free_pull_away``, the
pull-away of a standing agent that ``queued_only`` keeps standing (the default filter's, in
:class:`rs_gym.pipeline.PipelineConfig`).

How the method uses them (polynomial in the number of agents: no joint hypotheses are
enumerated; with K hypotheses per agent the closest encounters are K^2 times as many):

- **filter** (:func:`rs_gym.risk_shadowing` with ``ShadowingConfig.behaviour``): every pair
  of hypotheses of two different agents gets its closest encounter. An agent is kept if ANY
  of its hypotheses reaches the ego's area: its area runs to the furthest end over its
  hypotheses. A blocker's collision point ends a hypothesis' area only if the blocker SURELY
  stays in its way: every hypothesis of the blocker gives that hypothesis a collision point;
  the area then ends at the furthest of those points (where the blocker stops it at the
  latest). The ego keeps one hypothesis, constant speed (its own future is the planner's).
- **planner** (``RiskMapsPlanner.plan(..., behaviour=...)``): every hypothesis of an agent is
  predicted, and at each time the agent's collision rate is that of its closest hypothesis
  (the smallest gap; the relative speed of that hypothesis): one vehicle, counted once.

With ``BehaviourModel()`` (every interval zero) every agent has the one constant-speed
hypothesis, and both equal the paper's method exactly.

Worked example: a truck turns slowly (1.5 m/s) at an intersection; a car stands queued behind
it. Constant speed: the standing car's area is its footprint (it goes nowhere), so it is out
of reach. With ``BehaviourModel(pull_away=2.0)`` the car may pull away at 2 m/s^2 up to 3 m/s;
that hypothesis runs into the truck's back, and the truck (1.5 m/s, may speed up by 2 m/s at
1 m/s^2, may brake) is in its way under each of its hypotheses, so the car's area ends behind
the truck: the car is still filtered, now as *shadowed* (alone with the ego it would reach
it). Had the truck been able to clear the car's way within the horizon under one of its
hypotheses, the car's pulling-away hypothesis would have run on, and the car would be kept.

Second example, the kept acceleration: a car has just pulled away from its hold line, 9 m
before the ego's way (1 m/s, 2 m/s^2). At constant speed it drives 4 m in a 4 s horizon and is
out of reach; with ``BehaviourModel(keep_acceleration=True)`` its second hypothesis holds
2 m/s^2 up to ``keep_speed`` and drives 20 m, across the ego's way, so the car is kept (and
the planner waits for it). A car standing at the same line (acceleration 0) keeps the one
constant-speed hypothesis: it stays out of reach, and the ego is not made to wait for every
car that might start.

Examples:
    >>> from rs_gym.examples import straight_path
    >>> from rs_gym.agent import Agent
    >>> model = BehaviourModel(pull_away=2.0, pull_away_speed=3.0, brake=4.0)
    >>> road = straight_path((0.0, 0.0), (100.0, 0.0))
    >>> [h.acceleration for h in model.hypotheses(Agent("car", road, s=10.0, speed=0.0))]
    [0.0, 2.0]
    >>> [h.acceleration for h in model.hypotheses(Agent("car", road, s=10.0, speed=9.0))]
    [0.0, -4.0]
    >>> kept = BehaviourModel(keep_acceleration=True, keep_speed=12.0)
    >>> car = Agent("car", road, s=10.0, speed=1.0, acceleration=2.0)
    >>> [(h.acceleration, h.cap) for h in kept.hypotheses(car)]
    [(0.0, 1.0), (2.0, 12.0)]
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from rs_gym._validation import check_non_negative
from rs_gym.agent import Agent
from rs_gym.footprint import agent_footprints, path_bands

__all__ = [
    "BehaviourModel",
    "Hypothesis",
    "HypothesisRows",
    "hypothesis_arclength",
    "queued_agents",
]

ROW_SEPARATOR = "\x1f"  # row ids: "<agent id>\x1f<row index>"


def queued_agents(
    agents: Sequence[Agent],
    *,
    stopped: float,
    queue_gap: float,
    d_thr: float,
    skip: int = 0,
) -> set[str]:
    """Return the ids of the *queued* agents: standing, with another agent just ahead.

    Queued: slower than ``stopped``, with another agent (not one of the first ``skip``, the
    ego) within ``d_thr`` of the ``queue_gap`` metres of its path in front of its front bumper,
    as wide as the agent. It waits for that agent and will pull away when it goes; an agent
    standing with a free way ahead (a truck at a stop line) or waiting for the ego may wait
    for a reason the ego cannot see.

    Args:
        agents: The scene.
        stopped: Speed below which an agent stands [m/s].
        queue_gap: Length of the way ahead that is checked [m].
        d_thr: Distance that counts as "in the way" [m].
        skip: The first ``skip`` agents are never queued and never count as ahead.
    """
    candidates = [a for a in agents[skip:] if a.speed < stopped]
    others = list(agents[skip:])
    if not candidates or len(others) < 2:
        return set()
    bodies = agent_footprints(others)
    fronts = np.array([a.s + 0.5 * a.length for a in candidates])
    ways = path_bands(candidates, fronts, fronts + queue_gap, [0.5 * a.width for a in candidates])
    found = set()
    for agent, way in zip(candidates, ways, strict=True):
        ahead = [body for other, body in zip(others, bodies, strict=True) if other is not agent]
        if np.any(shapely.distance(way, ahead) < d_thr):
            found.add(agent.id)
    return found


@dataclass(frozen=True)
class Hypothesis:
    """One constant-acceleration motion of an agent along its path.

    Attributes:
        acceleration: Held acceleration [m/s^2] (0: constant speed).
        cap: The speed at which the acceleration ends [m/s]: the top speed when speeding up,
            0 when braking (the agent then stands), the current speed at constant speed.
        blocks: Whether the filter judges the agent as a blocker under this hypothesis too
            (``BehaviourModel.speed_up_blocks``); False: it counts for the agent's own reach
            only. Every constant-speed hypothesis blocks.
    """

    acceleration: float
    cap: float
    blocks: bool = True


CONSTANT_SPEED = 0.0  # the acceleration of the paper's hypothesis


@dataclass(frozen=True)
class BehaviourModel:
    """An acceleration interval per agent, sampled at its ends (module docstring).

    Attributes:
        pull_away: A standing agent (slower than ``stopped``) may pull away at this
            acceleration [m/s^2]; 0: it stays.
        pull_away_speed: ... up to this speed [m/s].
        brake: A moving agent may brake at this deceleration [m/s^2] (a positive number)
            down to a stop; 0: it does not.
        speed_up: A moving agent may speed up at this acceleration [m/s^2]; 0: it does not.
        speed_gain: ... by at most this much [m/s].
        stopped: An agent slower than this counts as standing [m/s].
        queued_only: Only a *queued* standing agent may pull away (:func:`queued_agents`:
            another agent stands just ahead of it, which it waits for); one standing with a
            free way ahead keeps constant speed. False: every standing agent may.
        queue_gap: The way ahead checked for ``queued_only`` [m].
        keep_acceleration: An agent that accelerates or brakes now (``|Agent.acceleration|``
            at least ``keep_min``) may keep doing so: speeding up to ``keep_speed`` (a car
            pulling away from a hold line), braking to a stop. The observed acceleration
            replaces the constant-speed guess of a fixed interval where the agent shows what
            it does; False: ``Agent.acceleration`` is ignored.
        keep_speed: The speed at which a kept positive acceleration ends [m/s] (an agent
            already faster keeps its speed).
        keep_min: Smaller accelerations count as steady driving [m/s^2].
        free_pull_away: A standing agent that may not pull away under ``pull_away`` (with
            ``queued_only``: one with a free way ahead, e.g. a car waiting at its hold line for
            a gap) may pull away at this acceleration [m/s^2] up to ``pull_away_speed``, for
            its own reach only: it never counts as a blocker under this hypothesis (its
            shadow over others is judged on its other hypotheses). 0 (default): it stands.
            Meant for the filter alone (:attr:`rs_gym.pipeline.PipelineConfig.filter_pull_away`):
            the filter must not drop a waiting car that may start into the ego, the planner
            must not wait for every car that might.
        speed_up_blocks: Whether the filter also judges an agent as a *blocker* under its
            ``speed_up`` hypothesis (True, default: a blocker shadows only if it surely
            blocks, its speed-up included). False: the speed-up counts for the agent's own
            reach only, and its shadow over others is judged on its other hypotheses: an
            agent held up behind a slow truck may speed up when the truck lets it, but the
            truck's own possible speed-up does not lift its shadow (what the planner, which
            takes no speed-up, expects of it). Only the filter reads it.
        top_speed: No hypothesis speeds up beyond this [m/s] (a vehicle's top speed: e.g. the
            highest target speed of a highway-env ``DiscreteMetaAction``, which its speed
            controller never exceeds); it caps ``speed_gain``, ``pull_away_speed``,
            ``free_pull_away`` and ``keep_speed``, and an agent already at it gets no
            speed-up nor pull-away hypothesis. None (default): no cap beyond those.

    Raises:
        ValueError: If a value is negative, NaN/inf or not a number (naming the field), or a
            non-zero acceleration comes with a zero speed (``pull_away_speed``,
            ``speed_gain``).
    """

    pull_away: float = 0.0
    pull_away_speed: float = 3.0
    brake: float = 0.0
    speed_up: float = 0.0
    speed_gain: float = 2.0
    stopped: float = 0.5
    queued_only: bool = False
    queue_gap: float = 10.0
    keep_acceleration: bool = False
    keep_speed: float = 12.0
    keep_min: float = 0.2
    free_pull_away: float = 0.0
    speed_up_blocks: bool = True
    top_speed: float | None = None

    def __post_init__(self) -> None:
        for name in (
            "pull_away",
            "pull_away_speed",
            "brake",
            "speed_up",
            "speed_gain",
            "stopped",
            "queue_gap",
            "keep_speed",
            "keep_min",
            "free_pull_away",
        ):
            value = check_non_negative(f"BehaviourModel.{name}", getattr(self, name))
            object.__setattr__(self, name, value)
        if self.top_speed is not None:
            top = check_non_negative("BehaviourModel.top_speed", self.top_speed)
            object.__setattr__(self, "top_speed", top)
        for name in ("queued_only", "keep_acceleration", "speed_up_blocks"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(
                    f"BehaviourModel.{name} must be True or False, got {getattr(self, name)!r}"
                )
        if (self.pull_away > 0 or self.free_pull_away > 0) and (
            self.pull_away_speed <= self.stopped
        ):
            raise ValueError(
                f"BehaviourModel.pull_away_speed ({self.pull_away_speed}) must exceed stopped"
                f" ({self.stopped}) when pull_away or free_pull_away is set"
            )
        if self.speed_up > 0 and self.speed_gain == 0:
            raise ValueError("BehaviourModel.speed_gain must be > 0 when speed_up is set")

    @property
    def is_constant_speed(self) -> bool:
        """True when every agent keeps the one constant-speed hypothesis (the paper)."""
        return (
            self.pull_away == 0
            and self.brake == 0
            and self.speed_up == 0
            and not self.keep_acceleration
            and self.free_pull_away == 0
        )

    def hypotheses(self, agent: Agent, *, queued: bool = True) -> tuple[Hypothesis, ...]:
        """Return the agent's hypotheses, constant speed first.

        Args:
            agent: The agent.
            queued: Whether it is queued (matters with ``queued_only``).
        """
        found = [Hypothesis(CONSTANT_SPEED, agent.speed)]
        a = agent.acceleration
        if self.keep_acceleration and abs(a) >= max(self.keep_min, 1e-9):
            keep = self._capped(self.keep_speed)
            if a > 0.0 and agent.speed < keep:
                found.append(Hypothesis(a, keep))
            elif a < 0.0 and agent.speed > 0.0:
                found.append(Hypothesis(a, 0.0))
        if agent.speed < self.stopped:
            top = self._capped(self.pull_away_speed)
            if top <= agent.speed:  # standing at its top speed (top_speed 0)
                return tuple(found)
            if self.pull_away > 0 and (queued or not self.queued_only):
                found.append(Hypothesis(self.pull_away, top))
            elif self.free_pull_away > 0:
                found.append(Hypothesis(self.free_pull_away, top, False))
            return tuple(found)
        if self.brake > 0:
            found.append(Hypothesis(-self.brake, 0.0))
        top = self._capped(agent.speed + self.speed_gain)
        if self.speed_up > 0 and top > agent.speed:
            found.append(Hypothesis(self.speed_up, top, self.speed_up_blocks))
        return tuple(found)

    def _capped(self, speed: float) -> float:
        """``speed`` limited to ``top_speed`` (if set)."""
        return speed if self.top_speed is None else min(speed, self.top_speed)

    def rows(
        self,
        agents: Sequence[Agent],
        *,
        fixed: int = 0,
        queued: Collection[str] | None = None,
        d_thr: float = 1.0,
        fixed_behaviour: BehaviourModel | None = None,
    ) -> HypothesisRows:
        """Return every hypothesis of ``agents`` as :class:`HypothesisRows`.

        Args:
            agents: The agents.
            fixed: The first ``fixed`` agents keep the constant-speed hypothesis only (the
                ego), or ``fixed_behaviour``'s hypotheses; they are never queued nor count
                as ahead of a queued agent.
            queued: With ``queued_only``: the ids of the queued agents (e.g. judged on the
                whole scene when ``agents`` is a part of it); None: judged among ``agents``
                (:func:`queued_agents` with ``d_thr``).
            d_thr: Distance that counts as "in the way" for the queue test [m].
            fixed_behaviour: The model of the first ``fixed`` agents (e.g. an ego whose
                speed the filter cannot know); None: constant speed.
        """
        if self.queued_only and self.pull_away > 0 and queued is None:
            queued = queued_agents(
                agents, stopped=self.stopped, queue_gap=self.queue_gap, d_thr=d_thr, skip=fixed
            )
        queued = set(queued or ())
        owner, acceleration, cap, blocks = [], [], [], []
        for k, agent in enumerate(agents):
            if k >= fixed:
                options = self.hypotheses(agent, queued=agent.id in queued)
            elif fixed_behaviour is None:
                options = (Hypothesis(CONSTANT_SPEED, agent.speed),)
            else:
                options = fixed_behaviour.hypotheses(agent)
            for hypothesis in options:
                owner.append(k)
                acceleration.append(hypothesis.acceleration)
                cap.append(hypothesis.cap)
                blocks.append(hypothesis.blocks)
        s = np.array([agents[k].s for k in owner], dtype=float)
        speed = np.array([agents[k].speed for k in owner], dtype=float)
        rows = HypothesisRows(
            ids=tuple(f"{agents[k].id}{ROW_SEPARATOR}{r}" for r, k in enumerate(owner)),
            owner=np.array(owner, dtype=np.intp),
            s=s,
            speed=speed,
            acceleration=np.array(acceleration, dtype=float),
            cap=np.array(cap, dtype=float),
            blocks=None if all(blocks) else np.array(blocks, dtype=bool),
        )
        return rows


@dataclass(frozen=True, eq=False)
class HypothesisRows:
    """The behaviour hypotheses of a scene as rows, grouped by agent.

    Attributes:
        ids: Row ids (agent id, a separator, row index), as the encounters name them.
        owner: ``(rows,)`` index of each row's agent in the scene.
        s: ``(rows,)`` start arc lengths [m].
        speed: ``(rows,)`` start speeds [m/s].
        acceleration: ``(rows,)`` held accelerations [m/s^2].
        cap: ``(rows,)`` speeds at which the accelerations end [m/s].
        blocks: ``(rows,)`` whether the filter judges each row as a blocker too
            (:attr:`Hypothesis.blocks`); None: every row does (see :attr:`blocking`).
    """

    ids: tuple[str, ...]
    owner: NDArray[np.intp]
    s: NDArray[np.float64]
    speed: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    cap: NDArray[np.float64]
    blocks: NDArray[np.bool_] | None = None

    @property
    def blocking(self) -> NDArray[np.bool_]:
        """``(rows,)`` whether each row counts as a blocker (all True unless ``blocks``)."""
        if self.blocks is None:
            return np.ones(len(self.ids), dtype=bool)
        return self.blocks

    def arclength(self, times: ArrayLike) -> NDArray[np.float64]:
        """Return every row's arc lengths ``(rows, T)`` at ``times``."""
        return hypothesis_arclength(self.s, self.speed, self.acceleration, self.cap, times)

    def travelled(self, times: ArrayLike) -> NDArray[np.float64]:
        """Return every row's distance from its start ``(rows, T)`` at ``times`` [m]."""
        return hypothesis_arclength(
            np.zeros_like(self.s), self.speed, self.acceleration, self.cap, times
        )

    def speeds(self, times: ArrayLike) -> NDArray[np.float64]:
        """Return every row's speed ``(rows, T)`` at ``times`` [m/s]."""
        t = np.asarray(times, dtype=float)[None, :]
        v, a, c = (x[:, None] for x in (self.speed, self.acceleration, self.cap))
        speeds: NDArray[np.float64] = v + a * np.minimum(t, _hold_time(v, a, c))
        return speeds

    @property
    def starts(self) -> NDArray[np.intp]:
        """Index of every agent's first row (rows are grouped by agent)."""
        return np.searchsorted(self.owner, np.arange(int(self.owner.max()) + 1))

    def restrict(self, keep: Sequence[int]) -> HypothesisRows:
        """Return the rows of the agents ``keep`` (scene indices), owners renumbered 0, 1, ..."""
        mask = np.isin(self.owner, keep)
        renumber = {old: new for new, old in enumerate(keep)}
        owner = np.array([renumber[k] for k in self.owner[mask].tolist()], dtype=np.intp)
        ids = tuple(key for key, m in zip(self.ids, mask.tolist(), strict=True) if m)
        return HypothesisRows(
            ids,
            owner,
            self.s[mask],
            self.speed[mask],
            self.acceleration[mask],
            self.cap[mask],
            None if self.blocks is None else self.blocks[mask],
        )


def _hold_time(
    speed: NDArray[np.float64], acceleration: NDArray[np.float64], cap: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Return how long each motion holds its acceleration until its speed reaches ``cap`` [s]."""
    moving = acceleration != 0.0
    ratio = (cap - speed) / np.where(moving, acceleration, 1.0)
    return np.where(moving, np.maximum(ratio, 0.0), 0.0)


def hypothesis_arclength(
    s: ArrayLike,
    speed: ArrayLike,
    acceleration: ArrayLike,
    cap: ArrayLike,
    times: ArrayLike,
) -> NDArray[np.float64]:
    """Return the arc lengths ``(rows, T)`` of constant-acceleration motions at ``times``.

    Each row starts at ``s`` with ``speed`` and holds ``acceleration`` until its speed reaches
    ``cap`` (braking: 0), then keeps that speed; with ``acceleration`` 0 it is exactly the
    constant-speed prediction ``s + speed * t``.
    """
    s, v, a, c = (np.asarray(x, dtype=float)[:, None] for x in (s, speed, acceleration, cap))
    t = np.asarray(times, dtype=float)[None, :]
    t_end = _hold_time(v, a, c)
    held = np.minimum(t, t_end)
    arclength: NDArray[np.float64] = s + v * t + a * (0.5 * held * held + t_end * (t - held))
    return arclength
