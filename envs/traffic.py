"""The road that runs the scripted agents' reactive longitudinal behaviour.

Every frame, each scripted agent's acceleration is the IDM (intelligent driver model) toward
its desired speed, with these leaders, the most restrictive one winning:

- a vehicle ahead on a shared stretch of the route (gap bumper to bumper, its speed);
- the entry of a conflict zone (a crossing, merge or split with another route) that the agent
  must leave to the other vehicle, as a standing obstacle. An agent inside a zone never
  yields; one outside yields when the other vehicle is inside (however hard it must brake),
  else, if it can still stop (with ``MAX_DECEL``), when the other cannot, or when both will
  occupy the zone at overlapping times (constant speed, at least :data:`V_FLOOR`, plus
  :data:`TIME_BUFFER`) and the other arrives first (ties: spec order). Both sides compute
  the same priority, so one of them yields; this is what makes the obstructed car wait for
  the truck.

Scripted events override the IDM's free-road term (see :class:`envs.scenarios.ScriptedEvent`).
By default nobody reacts to the ego; with ``yield_to_ego`` the ego counts as a vehicle too and
always has the priority (the scripted agents cannot know what the policy will do).

The arrival-order priority above suits the scripted scenes, but continuous traffic breaks it:
vehicles that stand in one conflict zone while yielding at the next lock each other in a cycle
(left turns and north-south crossers, see :mod:`envs.crowded`), and the centre-line corridors
miss a 12 m truck's swing on the 9 m right turn. :class:`FlowRoad` (the dense intersection,
:mod:`envs.dense`) runs continuous flows with reserved conflict zones instead; it leaves
:class:`TrafficRoad` and the scenario environments untouched:

- corridors are the footprints swept along the routes (``pair_geometry(..., swept=True)``);
- every route has a *hold point* before its first conflict zone with another approach's
  routes; an uncommitted vehicle brakes along the comfortable braking curve to stop there.
  It becomes a *candidate* once it would have to start braking (its place in a first come,
  first served order), and *commits* (gets its rank in the commitment order and drives on)
  when (a) every vehicle it is to yield to clears their common zones before it can arrive
  there (the others' clearing times at their current speeds, its own earliest arrival,
  :data:`GAP_BUFFER` between them: gap acceptance), (b) no conflicting candidate that came
  earlier is still waiting (nobody starves), (c) every vehicle ahead of it on its approach
  has committed, and (d) with ``yield_to_ego`` the ego does not claim a zone (the rule of
  :meth:`TrafficRoad._must_yield`: inside, unable to stop, or arriving at overlapping times).
- At every conflict zone the commitment order is the crossing order: a committed vehicle
  never enters a zone that a vehicle committed before it has not cleared (it brakes along
  the braking curve to wait before it, which (a) makes rare), nor one another vehicle
  occupies (where the routes of one approach split).

Every wait points to a vehicle earlier in the commitment order, to an earlier candidate,
to the vehicle ahead on the same lane, or to the ego: the waits cannot form a cycle, so the
traffic never locks itself, and two background vehicles never hold one zone at a time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from highway_env.road.road import Road, RoadNetwork
from numpy.typing import NDArray

from envs.interactions import ConflictZone, PairGeometry, pair_geometry
from envs.road import intersection_network, route_lanes, route_points
from envs.scenarios import ScriptedEvent
from envs.track import Track
from envs.vehicles import EgoVehicle, ScriptedCar, Truck
from rs_gym import Path

__all__ = [
    "APPROACHES",
    "EGO_MAX_DECEL",
    "LOOKAHEAD",
    "TIME_BUFFER",
    "TURNS",
    "V_FLOOR",
    "FlowRoad",
    "FlowSpec",
    "FlowTables",
    "TrafficRoad",
    "flow_tables",
    "idm_acceleration",
]

LOOKAHEAD = 80.0  # [m] conflict zones farther ahead than this are ignored
V_FLOOR = 1.0  # [m/s] speed floor of the zone arrival time estimates
TIME_BUFFER = 1.0  # [s] margin between two occupations of a conflict zone
EGO_MAX_DECEL = 6.0  # [m/s^2] braking assumed for the ego when deciding if it is committed


def idm_acceleration(
    vehicle: ScriptedCar, leaders: list[tuple[float, float]], *, free_term: bool = True
) -> float:
    """Return the IDM acceleration of a scripted vehicle.

    Args:
        vehicle: The vehicle (its class holds the IDM parameters).
        leaders: ``(gap, leader_speed)`` pairs: bumper-to-bumper gaps [m] and speeds [m/s].
        free_term: Include the free-road term toward ``desired_speed``; without it, the
            result is the interaction term only (``ACC_MAX`` when nothing is ahead).

    Returns:
        The acceleration [m/s^2], not clipped.
    """
    v = vehicle.speed
    a_max = vehicle.ACC_MAX
    if not free_term:
        free = a_max
    elif vehicle.desired_speed > 0.0:
        free = a_max * (1.0 - (v / vehicle.desired_speed) ** vehicle.DELTA)
    else:
        free = -vehicle.COMFORT_DECEL if v > 0.0 else 0.0
    result = free
    root = 2.0 * math.sqrt(a_max * vehicle.COMFORT_DECEL)
    for gap, v_lead in leaders:
        dynamic = v * vehicle.TIME_WANTED + v * (v - v_lead) / root
        s_star = vehicle.DISTANCE_WANTED + max(0.0, dynamic)
        result = min(result, free - a_max * (s_star / max(gap, 1e-2)) ** 2)
    return result


class TrafficRoad(Road):
    """A highway-env ``Road`` whose scripted agents drive by :func:`idm_acceleration`.

    Args:
        network: The road network (for rendering).
        ego: The ego vehicle.
        scripted: The scripted agents, in spec order (ties of the zone priority).
        geometry: ``geometry[(i, j)]``: how agent j's route interacts with agent i's, by id.
        yield_to_ego: Whether the scripted agents react to the ego.
        dt: Simulation time step [s].
        np_random: The env's random generator (unused by the dynamics, which are
            deterministic, but kept for highway-env code that expects it).
        neighbour_vehicles_connected_lanes: highway-env's option of
            ``Road.neighbour_vehicles`` (a helper; the dynamics here do not use it).
    """

    def __init__(
        self,
        network: RoadNetwork,
        ego: EgoVehicle,
        scripted: list[ScriptedCar],
        geometry: Mapping[tuple[str, str], PairGeometry],
        yield_to_ego: bool,
        dt: float,
        np_random: object = None,
        neighbour_vehicles_connected_lanes: bool = False,
    ) -> None:
        super().__init__(
            network=network,
            vehicles=[ego, *scripted],
            np_random=np_random,
            neighbour_vehicles_connected_lanes=neighbour_vehicles_connected_lanes,
        )
        for vehicle in self.vehicles:
            vehicle.road = self
        self.dt = dt
        self.ego = ego
        self.scripted = scripted
        self.geometry = geometry
        self.yield_to_ego = yield_to_ego
        self.time = 0.0
        self._rank = {v.agent_id: k for k, v in enumerate(scripted)}

    def act(self) -> None:
        """Steer the ego and set every scripted agent's acceleration for this frame."""
        self.ego.act()
        for vehicle in self.scripted:
            vehicle.action["acceleration"] = self._acceleration(vehicle)

    def step(self, dt: float) -> None:
        """Advance every vehicle, then check collisions (as highway-env) and the clock.

        Args:
            dt: Time step [s].
        """
        super().step(dt)
        self.time += dt

    def _committed(self, vehicle: ScriptedCar | EgoVehicle, entry: float) -> bool:
        gap = entry - vehicle.s
        if gap <= 0.0:
            return True
        decel = vehicle.MAX_DECEL if isinstance(vehicle, ScriptedCar) else EGO_MAX_DECEL
        return vehicle.speed * vehicle.speed / (2.0 * decel) > gap

    def _acceleration(self, vehicle: ScriptedCar) -> float:
        leaders: list[tuple[float, float]] = []
        s_i, half_i = vehicle.s, vehicle.LENGTH / 2
        for other in self.vehicles:
            if other is vehicle or (other is self.ego and not self.yield_to_ego):
                continue
            pair = self.geometry[(vehicle.agent_id, other.agent_id)]
            half_j = other.LENGTH / 2
            for stretch in pair.shared:
                mapped = other.s - stretch.offset
                if s_i < mapped and stretch.lo - half_j <= mapped <= stretch.hi + half_j:
                    leaders.append((mapped - s_i - half_i - half_j, other.speed))
            for zone in pair.zones:
                if self._must_yield(vehicle, other, zone):
                    leaders.append((zone.a_self - s_i, 0.0))
        event = self._active_event(vehicle)  # first: a finished event sets the desired speed
        acceleration = idm_acceleration(vehicle, leaders)
        upper = vehicle.ACC_MAX
        if event is not None:
            # the event's acceleration, without overshooting its target speed in this frame
            to_target = (event.until_speed - vehicle.speed) / self.dt
            if event.acceleration < 0.0:
                acceleration = max(event.acceleration, to_target)
            else:
                acceleration = min(event.acceleration, to_target)
                upper = max(upper, event.acceleration)
            if leaders:
                interaction = idm_acceleration(vehicle, leaders, free_term=False)
                acceleration = min(acceleration, interaction)
        return min(max(acceleration, -vehicle.MAX_DECEL), upper)

    def _must_yield(
        self,
        vehicle: ScriptedCar,
        other: ScriptedCar | EgoVehicle,
        zone: ConflictZone,
    ) -> bool:
        a_i, b_i, a_j, b_j = zone.a_self, zone.b_self, zone.a_other, zone.b_other
        s_i, s_j = vehicle.s, other.s
        if s_i >= a_i or s_i >= b_i or s_j >= b_j or a_i - s_i > LOOKAHEAD:
            return False  # inside (committed), zone passed by either, or too far
        if s_j >= a_j:
            return True  # occupied: stop before it, as hard as needed
        if self._committed(vehicle, a_i):
            return False  # cannot stop before it any more
        if self._committed(other, a_j):
            return True
        v_i, v_j = max(vehicle.speed, V_FLOOR), max(other.speed, V_FLOOR)
        t_in_i, t_out_i = (a_i - s_i) / v_i, (b_i - s_i) / v_i
        t_in_j, t_out_j = (a_j - s_j) / v_j, (b_j - s_j) / v_j
        if t_in_i >= t_out_j + TIME_BUFFER or t_in_j >= t_out_i + TIME_BUFFER:
            return False
        if other is self.ego:
            return True
        return (t_in_j, self._rank[other.agent_id]) < (t_in_i, self._rank[vehicle.agent_id])

    def _active_event(self, vehicle: ScriptedCar) -> ScriptedEvent | None:
        while vehicle.events and vehicle.events[0].time <= self.time + 1e-9:
            event = vehicle.events[0]
            reached = (
                vehicle.speed <= event.until_speed
                if event.acceleration < 0.0
                else vehicle.speed >= event.until_speed
            )
            if not reached:
                return event
            vehicle.desired_speed = event.until_speed
            vehicle.events.pop(0)
        return None


# -- continuous flows with reserved conflict zones (the dense intersection) -----------------

#: Approach names, by index k of the intersection's nodes ``o{k}`` (0 south, 1 west, ...).
APPROACHES = ("south", "west", "north", "east")
#: Movements, in the order of ``FlowSpec.turn_shares``.
TURNS = ("straight", "left", "right")
_TURN_OFFSET = {"straight": 2, "left": 1, "right": -1}  # exit index = approach + offset (mod 4)
_ID_PREFIX = ("s", "w", "n", "e")  # background ids: prefix of the approach + a serial number

HOLD_MARGIN = 0.5  # [m] hold point: this far before a route's first reserved conflict zone
HOLD_STOP = 1.0  # [m] an uncommitted vehicle's centre stops this far before its hold point
ZONE_STOP = 0.5  # [m] a vehicle that must wait for a zone stops this far before its entry
GAP_BUFFER = 0.5  # [s] margin between the clearing of a zone and the next vehicle's arrival
COMMIT_GAP = 3.0  # [m] a vehicle becomes a candidate this far before it must brake for its
#: hold point (comfortably); from then on it keeps its place in the first-come order
TURN_LATERAL_ACCELERATION = 3.0  # [m/s^2] turning speed: sqrt(this * radius)
MAX_BACKLOG = 20  # arrivals waiting at the map edge for room, per approach; more are dropped
SPAWN_S = 0.0  # [m] arc length of a new vehicle's centre: the map edge of its approach


@dataclass(frozen=True)
class FlowSpec:
    """The traffic demand of the dense intersection (validated by :mod:`envs.dense`).

    Attributes:
        rates: Arrival rate per approach (south, west, north, east) [vehicles/h]; arrivals are
            a Poisson process.
        truck_share: Probability that an arrival is a truck, in ``[0, 1]``.
        turn_shares: Probabilities of straight, left and right (normalised).
        car_speed_range: Desired speeds of cars, uniform ``(low, high)`` [m/s].
        truck_speed_range: Desired speeds of trucks, uniform ``(low, high)`` [m/s].
    """

    rates: tuple[float, float, float, float]
    truck_share: float = 0.15
    turn_shares: tuple[float, float, float] = (0.6, 0.2, 0.2)
    car_speed_range: tuple[float, float] = (8.0, 11.0)
    truck_speed_range: tuple[float, float] = (6.0, 8.5)


def _pad(rows: list[list[tuple[float, ...]]], width: int, fill: tuple[float, ...]) -> NDArray:
    depth = max((len(r) for r in rows), default=0)
    out = np.empty((len(rows), max(depth, 1), width))
    out[:] = fill
    for k, r in enumerate(rows):
        if r:
            out[k, : len(r)] = r
    return out


class FlowTables:
    """Every route of the intersection and how each pair of vehicle classes interacts.

    A *class* is a route (12: 4 approaches x :data:`TURNS`) and a kind (car, truck):
    ``cls = 2 * route + (kind == "truck")``. The pair tables are ``(n_cls, n_cls, k)``
    arrays, so that :class:`FlowRoad` evaluates every pair of vehicles with a few numpy
    operations per frame:

    - ``sh_lo``, ``sh_hi``, ``sh_off``: shared stretches (padding: ``lo = inf``);
    - ``z_a``, ``z_b``, ``z_ao``, ``z_bo``: conflict zones, own and other interval (padding:
      ``a = inf``, ``b = -inf``); zones beyond either route's end are dropped;
    - ``conflict``: the classes come from different approaches and have a conflict zone
      (crossed in commitment order); ``last_exit``: where the other must be to have cleared
      every zone with this class (``-inf`` without conflict);
    - per class: ``hold`` (hold point), ``turn_lo``, ``turn_hi``, ``v_curve`` (the turn and
      its speed, ``inf`` when straight), ``box_end`` (where the exit lane begins).

    Args:
        network: The intersection (default :func:`envs.road.intersection_network`).
    """

    def __init__(self, network: RoadNetwork | None = None) -> None:
        network = intersection_network() if network is None else network
        self.network = network
        self.routes: list[tuple[str, str, str, str]] = []
        for k in range(4):
            for turn in TURNS:
                d = (k + _TURN_OFFSET[turn]) % 4
                self.routes.append((f"o{k}", f"ir{k}", f"il{d}", f"o{d}"))
        self.paths = [Path(route_points(network, r)) for r in self.routes]
        self.tracks = [
            Track(p, route_lanes(network, r, p))
            for r, p in zip(self.routes, self.paths, strict=True)
        ]
        self.kinds: tuple[type[ScriptedCar], type[ScriptedCar]] = (ScriptedCar, Truck)
        n_cls = 2 * len(self.routes)
        self.n_classes = n_cls
        self.route_of = np.arange(n_cls) // 2
        self.kind_of = np.arange(n_cls) % 2
        self.approach_of = self.route_of // len(TURNS)
        shared: list[list[tuple[float, ...]]] = [[] for _ in range(n_cls * n_cls)]
        zones: list[list[tuple[float, ...]]] = [[] for _ in range(n_cls * n_cls)]
        self.zone_lists: list[list[tuple[ConflictZone, ...]]] = [[()] * n_cls for _ in range(n_cls)]
        for ci in range(n_cls):
            for cj in range(ci, n_cls):
                seen_i, seen_j = self._pair(ci, cj)
                for a, b, seen in ((ci, cj, seen_i), (cj, ci, seen_j)):
                    kept = self._kept(a, b, seen.zones)
                    shared[a * n_cls + b] = [(s.lo, s.hi, s.offset) for s in seen.shared]
                    zones[a * n_cls + b] = [
                        (z.a_self, z.b_self, z.a_other, z.b_other) for z in kept
                    ]
                    self.zone_lists[a][b] = kept
        sh = _pad(shared, 3, (np.inf, -np.inf, 0.0)).reshape(n_cls, n_cls, -1, 3)
        self.sh_lo, self.sh_hi, self.sh_off = sh[..., 0], sh[..., 1], sh[..., 2]
        zz = _pad(zones, 4, (np.inf, -np.inf, np.inf, -np.inf)).reshape(n_cls, n_cls, -1, 4)
        self.z_a, self.z_b, self.z_ao, self.z_bo = zz[..., 0], zz[..., 1], zz[..., 2], zz[..., 3]
        has_zone = np.isfinite(self.z_a).any(axis=-1)
        other_approach = self.approach_of[:, None] != self.approach_of[None, :]
        self.conflict = has_zone & other_approach
        self.last_exit = np.where(self.conflict, self.z_bo.max(axis=-1), -np.inf)
        first = np.where(self.conflict[..., None], self.z_a, np.inf).min(axis=(1, 2))
        self.hold = first - HOLD_MARGIN
        self.turn_lo = np.full(n_cls, np.inf)
        self.turn_hi = np.full(n_cls, -np.inf)
        self.v_curve = np.full(n_cls, np.inf)
        self.box_end = np.zeros(n_cls)
        for c in range(n_cls):
            path = self.paths[self.route_of[c]]
            track = self.tracks[self.route_of[c]]
            self.box_end[c] = track.lane_starts[2]
            span = path.turning_span(0.0, path.length)
            if span is not None:
                turn = abs(path.heading(span[1]) - path.heading(span[0] - 1e-6))
                turn = min(turn, 2 * math.pi - turn)
                radius = (span[1] - span[0]) / max(turn, 1e-9)
                self.turn_lo[c], self.turn_hi[c] = span
                self.v_curve[c] = math.sqrt(TURN_LATERAL_ACCELERATION * radius)

    def __deepcopy__(self, memo: dict) -> FlowTables:
        """Return ``self``: the tables are never modified, so copies of a road share them."""
        return self

    def __reduce__(self) -> tuple:
        """Pickle the process-wide tables of :func:`flow_tables` by reference (rebuilt once)."""
        if self is flow_tables():
            return (flow_tables, ())
        return (FlowTables, (self.network,))

    def _pair(self, ci: int, cj: int) -> tuple[PairGeometry, PairGeometry]:
        ki, kj = self.kinds[self.kind_of[ci]], self.kinds[self.kind_of[cj]]
        return pair_geometry(
            self.paths[self.route_of[ci]],
            (ki.LENGTH, ki.WIDTH),
            self.paths[self.route_of[cj]],
            (kj.LENGTH, kj.WIDTH),
            swept=True,
        )

    def _kept(self, ci: int, cj: int, zones: Sequence[ConflictZone]) -> tuple[ConflictZone, ...]:
        """Drop the zones beyond either route's end (the vehicles have left by then)."""
        end_i = self.paths[self.route_of[ci]].length + self.kinds[self.kind_of[ci]].LENGTH / 2
        end_j = self.paths[self.route_of[cj]].length + self.kinds[self.kind_of[cj]].LENGTH / 2
        return tuple(z for z in zones if z.a_self < end_i and z.a_other < end_j)

    def class_of(self, route: Sequence[str], kind: str = "car") -> int:
        """Return the class index of a route (node names) and kind.

        Raises:
            ValueError: If the route is not one of :attr:`routes`.
        """
        route = tuple(route)
        if route not in self.routes:
            raise ValueError(f"unknown route {route!r}; valid: {self.routes}")
        return 2 * self.routes.index(route) + (kind == "truck")


@lru_cache(maxsize=1)
def flow_tables() -> FlowTables:
    """Return the :class:`FlowTables` of the intersection (built once per process, ~1 s)."""
    return FlowTables()


class FlowRoad(Road):
    """A highway-env ``Road`` with continuous traffic flows and reserved conflict zones.

    Background vehicles (:class:`~envs.vehicles.ScriptedCar` and
    :class:`~envs.vehicles.Truck`) arrive at the map edge of every approach (a Poisson
    process per approach, see :class:`FlowSpec`), enter when there is room (an arrival waits
    at the edge otherwise, up to :data:`MAX_BACKLOG`), follow the rules of the module
    docstring, and are removed once they have left the map. The ego is optional (None: the
    background alone, e.g. for long runs).

    Every frame costs a few numpy operations over all pairs of vehicles (the
    :class:`FlowTables`) plus a Python loop over the candidates at the hold points; the
    collision check tests only the pairs whose bounding circles meet.

    Args:
        network: The road network (for rendering).
        tables: The route and pair tables (:func:`flow_tables`).
        flow: The demand.
        dt: Simulation time step [s].
        np_random: The env's random generator: every arrival, kind, movement and desired
            speed is drawn from it, in frame order.
        ego: The ego vehicle (its route one of ``tables.routes``), or None.
        yield_to_ego: The background yields to the ego (it has the priority at every zone).
        ego_is_leader: Background vehicles behind the ego on its route follow it (keep a
            safe gap) even when they do not yield to it.
        neighbour_vehicles_connected_lanes: highway-env's option (unused by the dynamics).
    """

    def __init__(
        self,
        network: RoadNetwork,
        tables: FlowTables,
        flow: FlowSpec,
        dt: float,
        np_random: np.random.Generator,
        ego: EgoVehicle | None = None,
        *,
        yield_to_ego: bool = False,
        ego_is_leader: bool = True,
        neighbour_vehicles_connected_lanes: bool = False,
    ) -> None:
        super().__init__(
            network=network,
            vehicles=[],
            np_random=np_random,
            neighbour_vehicles_connected_lanes=neighbour_vehicles_connected_lanes,
        )
        self.tables = tables
        self.flow = flow
        self.dt = float(dt)
        self.time = 0.0
        self.yield_to_ego = bool(yield_to_ego)
        self.ego_is_leader = bool(ego_is_leader)
        self.ego: EgoVehicle | None = None
        self._ego_cls = -1
        self.background: list[ScriptedCar] = []
        self._cls = np.zeros(0, dtype=np.intp)
        self._serial = np.zeros(0, dtype=np.intp)
        self._rank = np.zeros(0)  # commitment order (inf: not committed)
        self._next_rank = 0
        self._since = np.zeros(0)
        self._v0 = np.zeros(0)
        self._next_serial = 0
        shares = np.asarray(flow.turn_shares, dtype=float)
        self._turn_p = shares / shares.sum()
        self._next_arrival = [
            float(np_random.exponential(3600.0 / rate)) if rate > 0 else math.inf
            for rate in flow.rates
        ]
        self._backlog: list[list[tuple[int, float]]] = [[] for _ in flow.rates]
        #: Counters: vehicles spawned, vehicles that left the map, arrivals dropped (backlog
        #: full), and the pairs of background vehicles that collided, ``(time, id, id)``.
        self.spawned = 0
        self.left = 0
        self.dropped = 0
        self.background_collisions: list[tuple[float, str, str]] = []
        self._collided: set[frozenset[str]] = set()
        kinds = tables.kinds
        self._param = {
            name: np.array([getattr(k, name) for k in kinds], dtype=float)
            for name in (
                "ACC_MAX",
                "COMFORT_DECEL",
                "MAX_DECEL",
                "TIME_WANTED",
                "DISTANCE_WANTED",
                "DELTA",
                "LENGTH",
            )
        }
        if ego is not None:
            self.insert_ego(ego)

    # -- vehicles ------------------------------------------------------------------------

    def insert_ego(
        self, ego: EgoVehicle, clear_behind: float = 0.0, clear_ahead: float = 0.0
    ) -> None:
        """Put the ego on the road, removing the background vehicles too close to it.

        Args:
            ego: The ego (its route must be one of the tables' routes).
            clear_behind: Background vehicles of the ego's approach whose bumper lies within
                this distance [m] behind the ego's are removed ...
            clear_ahead: ... and within this distance ahead of it, so that the ego starts
                with room (and no vehicle overlaps it).
        """
        self._ego_cls = self.tables.class_of(_route_nodes(ego.track.route), "car")
        approach = self.tables.approach_of[self._ego_cls]
        keep = []
        for k, v in enumerate(self.background):
            c = self._cls[k]
            if self.tables.approach_of[c] == approach and v.s < self.tables.box_end[c]:
                half = (v.LENGTH + ego.LENGTH) / 2
                if ego.s - half - clear_behind < v.s < ego.s + half + clear_ahead:
                    continue
            keep.append(k)
        self._keep(np.array(keep, dtype=np.intp))
        self.ego = ego
        ego.road = self
        self._sync()

    def _sync(self) -> None:
        self.vehicles = ([self.ego] if self.ego is not None else []) + self.background

    def _keep(self, index: NDArray[np.intp]) -> None:
        self.background = [self.background[k] for k in index.tolist()]
        self._cls = self._cls[index]
        self._serial = self._serial[index]
        self._rank = self._rank[index]
        self._since = self._since[index]
        self._v0 = self._v0[index]

    @property
    def committed(self) -> dict[str, bool]:
        """Whether each background vehicle has committed (passed its hold point), by id."""
        return {
            v.agent_id: bool(r < np.inf) for v, r in zip(self.background, self._rank, strict=True)
        }

    # -- highway-env hooks ---------------------------------------------------------------

    def act(self) -> None:
        """Steer the ego and set every background vehicle's acceleration for this frame."""
        if self.ego is not None:
            self.ego.act()
        if not self.background:
            return
        for vehicle, a in zip(self.background, self._accelerations().tolist(), strict=True):
            vehicle.action["acceleration"] = a

    def step(self, dt: float) -> None:
        """Advance every vehicle, check collisions, remove leavers and admit arrivals.

        Args:
            dt: Time step [s].
        """
        for vehicle in self.vehicles:
            vehicle.step(dt)
        self._collisions(dt)
        self.time += dt
        self._remove_leavers()
        self._arrivals()

    # -- collisions ----------------------------------------------------------------------

    def _collisions(self, dt: float) -> None:
        """highway-env's collision check, on the pairs that may touch within the frame.

        A pair is tested (``handle_collisions``, exactly as highway-env's ``Road.step``) only if
        its footprints, grown by the distance both can travel in ``dt``, are not separated on
        any of the four axes of the two rectangles. A background pair that intersects, or would
        intersect within ``dt`` (highway-env then stops both), is recorded in
        :attr:`background_collisions`.
        """
        vehicles = self.vehicles
        n = len(vehicles)
        if n < 2:
            return
        xy = np.array([v.position for v in vehicles])
        heading = np.fromiter((v.heading for v in vehicles), float, n)
        speed = np.abs(np.fromiter((v.speed for v in vehicles), float, n))
        size = np.array([(v.LENGTH / 2, v.WIDTH / 2) for v in vehicles])
        i, j = np.triu_indices(n, k=1)
        reach = np.hypot(size[:, 0], size[:, 1]) + speed * dt
        d = xy[j] - xy[i]
        near = (d**2).sum(axis=1) <= (reach[i] + reach[j]) ** 2
        i, j, d = i[near], j[near], d[near]
        if i.size:
            u = np.stack([np.cos(heading), np.sin(heading)], axis=1)
            w = np.stack([-u[:, 1], u[:, 0]], axis=1)
            axes = np.stack([u[i], w[i], u[j], w[j]], axis=1)  # (pairs, 4, 2)
            extent = np.zeros(axes.shape[:2])
            for k in (i, j):
                extent += size[k, 0, None] * np.abs((axes * u[k][:, None]).sum(axis=-1))
                extent += size[k, 1, None] * np.abs((axes * w[k][:, None]).sum(axis=-1))
            margin = (speed[i] + speed[j]) * dt + 1e-3
            apart = (np.abs((axes * d[:, None]).sum(axis=-1)) > extent + margin[:, None]).any(1)
            i, j = i[~apart], j[~apart]
        ego = self.ego
        for a_k, b_k in zip(i.tolist(), j.tolist(), strict=True):
            a, b = vehicles[a_k], vehicles[b_k]
            if a is not ego and b is not ego:
                intersecting, will_intersect, _ = a._is_colliding(b, dt)
                if not (intersecting or will_intersect):
                    continue
                key = frozenset((a.agent_id, b.agent_id))
                if key not in self._collided:
                    self._collided.add(key)
                    self.background_collisions.append((self.time, a.agent_id, b.agent_id))
            a.handle_collisions(b, dt)

    # -- flows ---------------------------------------------------------------------------

    def _remove_leavers(self) -> None:
        if not self.background:
            return
        tables = self.tables
        gone = [
            v.s - v.LENGTH / 2 > tables.paths[tables.route_of[c]].length
            for v, c in zip(self.background, self._cls.tolist(), strict=True)
        ]
        if any(gone):
            self.left += sum(gone)
            self._keep(np.flatnonzero(~np.array(gone)))
            self._sync()

    def _arrivals(self) -> None:
        rng = self.np_random
        flow = self.flow
        for a, rate in enumerate(flow.rates):
            while self._next_arrival[a] <= self.time + 1e-9:
                truck = bool(rng.random() < flow.truck_share)
                turn = int(rng.choice(len(TURNS), p=self._turn_p))
                low, high = flow.truck_speed_range if truck else flow.car_speed_range
                desired = float(rng.uniform(low, high))
                if len(self._backlog[a]) < MAX_BACKLOG:
                    self._backlog[a].append((2 * (3 * a + turn) + truck, desired))
                else:
                    self.dropped += 1
                self._next_arrival[a] += float(rng.exponential(3600.0 / rate))
            if self._backlog[a] and self._spawn(a, *self._backlog[a][0]):
                self._backlog[a].pop(0)

    def _rear(self, approach: int) -> tuple[float, float, float] | None:
        """Return ``(s, speed, length)`` of the last vehicle on an approach (ego included)."""
        rear = None
        tables = self.tables
        for k in range(len(self.background) - 1, -1, -1):
            if tables.approach_of[self._cls[k]] == approach:
                v = self.background[k]
                rear = (v.s, v.speed, v.LENGTH)
                break
        ego = self.ego
        if ego is not None and tables.approach_of[self._ego_cls] == approach:
            if rear is None or ego.s < rear[0]:
                rear = (ego.s, ego.speed, ego.LENGTH)
        return rear

    def _spawn(self, approach: int, cls: int, desired: float) -> bool:
        """Enter an arrival at the map edge if there is room; return whether it entered."""
        kind = self.tables.kinds[self.tables.kind_of[cls]]
        speed = desired
        rear = self._rear(approach)
        if rear is not None:
            s_rear, v_rear, l_rear = rear
            gap = s_rear - l_rear / 2 - SPAWN_S - kind.LENGTH / 2
            root = 2.0 * math.sqrt(kind.ACC_MAX * kind.COMFORT_DECEL)
            need = kind.DISTANCE_WANTED + max(
                0.0, speed * kind.TIME_WANTED + speed * (speed - v_rear) / root
            )
            if gap < need:
                speed = min(desired, v_rear)
                if gap < kind.DISTANCE_WANTED + speed * kind.TIME_WANTED:
                    return False
        track = self.tables.tracks[self.tables.route_of[cls]]
        serial = self._next_serial
        self._next_serial += 1
        vehicle = kind(self, track, SPAWN_S, speed, f"{_ID_PREFIX[approach]}{serial}", desired)
        self.background.append(vehicle)
        self._cls = np.append(self._cls, cls)
        self._serial = np.append(self._serial, serial)
        self._rank = np.append(self._rank, np.inf)
        self._since = np.append(self._since, np.inf)
        self._v0 = np.append(self._v0, desired)
        self.spawned += 1
        self._sync()
        return True

    # -- behaviour -----------------------------------------------------------------------

    def _accelerations(self) -> NDArray[np.float64]:
        tables = self.tables
        bg = self.background
        n = len(bg)
        s = np.fromiter((v.s for v in bg), float, n)
        v = np.fromiter((v.speed for v in bg), float, n)
        cls = self._cls
        kind = tables.kind_of[cls]
        p = self._param
        a_max, b_comf, b_max = p["ACC_MAX"][kind], p["COMFORT_DECEL"][kind], p["MAX_DECEL"][kind]
        t_w, s0, delta = p["TIME_WANTED"][kind], p["DISTANCE_WANTED"][kind], p["DELTA"][kind]
        half = p["LENGTH"][kind] / 2
        root = 2.0 * np.sqrt(a_max * b_comf)
        self._commit(s, v)
        committed = self._rank < np.inf
        ego = self.ego
        if ego is not None:
            s_c = np.append(s, ego.s)
            v_c = np.append(v, ego.speed)
            cls_c = np.append(cls, self._ego_cls)
            half_c = np.append(half, ego.LENGTH / 2)
        else:
            s_c, v_c, cls_c, half_c = s, v, cls, half
        rows, cols = cls[:, None], cls_c[None, :]
        diag = np.arange(n)
        # IDM: leaders on shared stretches (bumper-to-bumper gaps)
        mapped = s_c[None, :, None] - tables.sh_off[rows, cols]
        h_j = half_c[None, :, None]
        lead = (
            (s[:, None, None] < mapped)
            & (mapped >= tables.sh_lo[rows, cols] - h_j)
            & (mapped <= tables.sh_hi[rows, cols] + h_j)
        )
        lead[diag, diag] = False
        if ego is not None and not (self.ego_is_leader or self.yield_to_ego):
            lead[:, n] = False
        gap = np.where(lead, mapped - s[:, None, None] - half[:, None, None] - h_j, np.inf)
        gap = gap.min(axis=-1)
        dv = v[:, None] - v_c[None, :]
        s_star = s0[:, None] + np.maximum(
            v[:, None] * t_w[:, None] + v[:, None] * dv / root[:, None], 0.0
        )
        term = np.where(np.isfinite(gap), (s_star / np.maximum(gap, 1e-2)) ** 2, 0.0).max(axis=1)
        # free road toward the desired speed, slowing for the turn
        lo, hi, v_curve = tables.turn_lo[cls], tables.turn_hi[cls], tables.v_curve[cls]
        ahead = np.sqrt(v_curve**2 + b_comf * np.maximum(lo - s, 0.0))
        limit = np.where(s < lo, ahead, np.where(s <= hi, v_curve, np.inf))
        v0 = np.minimum(self._v0, limit)
        free = np.maximum(a_max * (1.0 - (v / np.maximum(v0, 1e-3)) ** delta), -b_comf)
        acceleration = free - a_max * term
        # where to stop: the hold point (uncommitted), a zone that a vehicle committed earlier
        # has not cleared (committed), a zone another vehicle occupies, a zone the ego claims
        bg_cols = cls[None, :]
        za = tables.z_a[rows, bg_cols]
        s_i, s_j = s[:, None, None], s[None, :, None]
        uncleared = s_j < tables.z_bo[rows, bg_cols]
        inside = (s_j >= tables.z_ao[rows, bg_cols]) & uncleared
        earlier = (self._rank[None, :] < self._rank[:, None])[..., None]
        order = earlier & tables.conflict[rows, bg_cols][..., None] & committed[:, None, None]
        stop_at = (inside | (order & uncleared)) & (s_i < za)
        stop_at[diag, diag] = False
        stop = np.where(stop_at, za, np.inf).min(axis=(1, 2)) - ZONE_STOP
        stop = np.where(committed, stop, np.minimum(stop, tables.hold[cls] - HOLD_STOP))
        if ego is not None and (self.yield_to_ego or self.ego_is_leader):
            stop = np.minimum(stop, self._ego_stops() - ZONE_STOP)
        # the comfortable braking curve to the stop (harder when it appears late)
        room = np.maximum(stop - s, 0.0)
        braking = (np.sqrt(2.0 * b_comf * room) - v) / self.dt
        acceleration = np.minimum(acceleration, braking)
        return np.minimum(np.maximum(acceleration, -b_max), a_max)

    def _ego_claims(self, vehicle: ScriptedCar, zone: ConflictZone) -> bool:
        """The rule of :meth:`TrafficRoad._must_yield` against the ego (it always has priority)."""
        ego = self.ego
        assert ego is not None
        a_i, b_i, a_j, b_j = zone.a_self, zone.b_self, zone.a_other, zone.b_other
        s_i, s_j = vehicle.s, ego.s
        if s_i >= a_i or s_i >= b_i or s_j >= b_j or a_i - s_i > LOOKAHEAD:
            return False
        if s_j >= a_j:
            return True
        if vehicle.speed * vehicle.speed / (2.0 * vehicle.MAX_DECEL) > a_i - s_i:
            return False  # cannot stop before it any more
        if ego.speed * ego.speed / (2.0 * EGO_MAX_DECEL) > a_j - s_j:
            return True
        v_i, v_j = max(vehicle.speed, V_FLOOR), max(ego.speed, V_FLOOR)
        t_in_i, t_out_i = (a_i - s_i) / v_i, (b_i - s_i) / v_i
        t_in_j, t_out_j = (a_j - s_j) / v_j, (b_j - s_j) / v_j
        return not (t_in_i >= t_out_j + TIME_BUFFER or t_in_j >= t_out_i + TIME_BUFFER)

    def _ego_stops(self) -> NDArray[np.float64]:
        """Return where each background vehicle must stop for the ego (inf: nowhere).

        At a zone with a route of another approach, where the ego claims it (with
        ``yield_to_ego``); at a zone with a route of the ego's own approach (where the routes
        split), while the ego occupies it (when the background follows or yields to the ego).
        """
        stops = np.full(len(self.background), np.inf)
        tables = self.tables
        e = self._ego_cls
        assert self.ego is not None
        ego_s = self.ego.s
        for k, (vehicle, c) in enumerate(zip(self.background, self._cls.tolist(), strict=True)):
            zones = tables.zone_lists[c][e]
            if not zones:
                continue
            if tables.conflict[c, e]:
                if not self.yield_to_ego:
                    continue
                claimed = [z.a_self for z in zones if self._ego_claims(vehicle, z)]
            else:
                claimed = [
                    z.a_self
                    for z in zones
                    if z.a_other <= ego_s < z.b_other and vehicle.s < z.a_self
                ]
            if claimed:
                stops[k] = min(claimed)
        return stops

    def _ego_blocks(self, k: int, c: int) -> bool:
        """Whether the ego keeps background vehicle ``k`` (class ``c``) at its hold point."""
        ego = self.ego
        if ego is None:
            return False
        tables = self.tables
        vehicle = self.background[k]
        if (
            self.yield_to_ego
            and tables.conflict[c, self._ego_cls]
            and any(self._ego_claims(vehicle, z) for z in tables.zone_lists[c][self._ego_cls])
        ):
            return True
        if self.ego_is_leader or self.yield_to_ego:
            # do not follow the ego into the box before it has left it
            e = self._ego_cls
            mapped = ego.s - tables.sh_off[c, e, 0]
            return bool(
                vehicle.s < mapped
                and tables.sh_lo[c, e, 0] <= mapped <= tables.sh_hi[c, e, 0] + ego.LENGTH / 2
                and ego.s < tables.box_end[e] + ego.LENGTH / 2
            )
        return False

    def _gap_accepted(self, k: int, s: NDArray[np.float64], v: NDArray[np.float64]) -> bool:
        """Whether every committed conflicting vehicle clears its zones before ``k`` arrives.

        Conservative: the others' clearing times at their current speeds (at least
        :data:`V_FLOOR`), ``k``'s earliest arrival (accelerating at ``ACC_MAX`` up to its
        desired speed), :data:`TIME_BUFFER` between them.
        """
        tables = self.tables
        c = int(self._cls[k])
        cls = self._cls
        za, zbo = tables.z_a[c, cls], tables.z_bo[c, cls]
        mask = (
            (self._rank < np.inf)[:, None]
            & tables.conflict[c, cls][:, None]
            & (s[:, None] < zbo)
            & np.isfinite(za)
        )
        if not mask.any():
            return True
        t_clear = (zbo - s[:, None]) / np.maximum(v[:, None], V_FLOOR)
        vehicle = self.background[k]
        t_arrive = _earliest_arrival(
            za - s[k], float(v[k]), vehicle.ACC_MAX, max(float(self._v0[k]), float(v[k]), 1e-3)
        )
        return bool(np.all((t_clear + GAP_BUFFER <= t_arrive)[mask]))

    def _commit(self, s: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        """Admit the candidates at their hold points, first come first served."""
        tables = self.tables
        cls = self._cls
        waiting = self._rank == np.inf
        if not waiting.any():
            return
        hold = tables.hold[cls] - HOLD_STOP
        braking = v * v / (2.0 * self._param["COMFORT_DECEL"][tables.kind_of[cls]])
        fresh = waiting & np.isinf(self._since) & (hold - s <= braking + COMMIT_GAP)
        self._since[fresh] = self.time
        candidates = np.flatnonzero(waiting & np.isfinite(self._since))
        if candidates.size == 0:
            return
        order = candidates[np.lexsort((self._serial[candidates], self._since[candidates]))]
        approach = tables.approach_of[cls]
        heads = {a: np.flatnonzero(waiting & (approach == a)).tolist() for a in range(4)}
        blocked: list[int] = []
        for k in order.tolist():
            a = int(approach[k])
            if heads[a][0] != k:
                continue  # a vehicle ahead of it on its approach has not committed yet
            c = int(cls[k])
            if (
                (blocked and tables.conflict[c, blocked].any())
                or not self._gap_accepted(k, s, v)
                or self._ego_blocks(k, c)
            ):
                blocked.append(c)
                continue
            self._rank[k] = self._next_rank
            self._next_rank += 1
            heads[a].pop(0)


def _earliest_arrival(
    distance: NDArray[np.float64], speed: float, acceleration: float, top: float
) -> NDArray[np.float64]:
    """Return the time to cover ``distance`` accelerating from ``speed`` up to ``top``."""
    d = np.maximum(distance, 0.0)
    t_top = max(top - speed, 0.0) / acceleration
    d_top = 0.5 * (speed + max(top, speed)) * t_top
    accelerating = (np.sqrt(speed * speed + 2.0 * acceleration * d) - speed) / acceleration
    return np.where(d <= d_top, accelerating, t_top + (d - d_top) / max(top, speed))


def _route_nodes(route: Sequence[tuple[str, str, int]]) -> list[str]:
    """Return the node names of a route given as highway-env lane indices."""
    return [route[0][0], *(index[1] for index in route)]
