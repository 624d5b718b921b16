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
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from highway_env.road.road import Road, RoadNetwork

from envs.interactions import ConflictZone, PairGeometry
from envs.scenarios import ScriptedEvent
from envs.vehicles import EgoVehicle, ScriptedCar

__all__ = [
    "EGO_MAX_DECEL",
    "LOOKAHEAD",
    "TIME_BUFFER",
    "V_FLOOR",
    "TrafficRoad",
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
