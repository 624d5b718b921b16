"""The vehicles: the route-following ego and the scripted cars and trucks.

None of them calls highway-env's ``on_state_update()`` (which scans every lane of the network
for the closest one, each frame): each vehicle knows its route as a :class:`~envs.track.Track`
and keeps its arc length ``s`` along it. All sizes and gains are class attributes of these
subclasses; no highway-env class is modified.

highway-env's helpers that need a vehicle's lane (``vehicle.lane``, ``lane_index``,
``lane_distance_to``, ``road.close_vehicles_to``, ``road.neighbour_vehicles``,
``env.simplify()``) work: :class:`OnRoute` derives ``lane_index`` and ``lane`` from ``s`` on
demand (the lane of the route that holds ``s``; the first before the route, the last on the
straight extension beyond it), and ``route`` is the route as highway-env lane indices. Nothing
is computed per frame, so the dynamics and the speed of the simulation are unchanged.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from highway_env.road.road import Road
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle

from envs.scenarios import ScriptedEvent
from envs.track import Track
from rs_gym.agent import CAR_LENGTH, CAR_WIDTH, TRUCK_LENGTH, TRUCK_WIDTH, slip_body_margin

if TYPE_CHECKING:
    from numpy.typing import NDArray

__all__ = [
    "EGO_COLOR",
    "MAX_SPEED",
    "OTHER_COLOR",
    "EgoVehicle",
    "OnRoute",
    "ScriptedCar",
    "Truck",
    "scripted_class",
]

EGO_COLOR = (50, 200, 0)  # green
OTHER_COLOR = (255, 100, 100)  # red
#: [m/s] Upper bound of every speed a scenario may give (initial, desired, scripted event
#: targets, randomization included): highway-env's ``Vehicle.MAX_SPEED``.
MAX_SPEED = float(Vehicle.MAX_SPEED)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


class OnRoute:
    """Mixin: ``lane_index`` and ``lane`` derived from the arc length ``s`` along ``track``.

    highway-env's ``RoadObject.__init__`` assigns both (None here, the vehicles are built
    without a road); those assignments are ignored. Assigning them later raises an
    ``AttributeError``: they follow ``s``.
    """

    track: Track
    s: float
    agent_id: str
    # highway-env's vehicle state (set by its RoadObject), read and written by the subclasses
    speed: float  # [m/s]
    crashed: bool
    impact: NDArray[np.float64] | None  # a collision's push, applied at the next step

    @property
    def lane_index(self) -> tuple[str, str, int] | None:
        """The highway-env lane index ``(from, to, 0)`` of the route lane holding ``s``."""
        track = self.__dict__.get("track")
        return None if track is None else track.lane_at(self.s)[0]

    @lane_index.setter
    def lane_index(self, value: Any) -> None:
        self._reject_assignment("lane_index")

    @property
    def lane(self) -> Any:
        """The highway-env lane (``AbstractLane``) of the route that holds ``s``."""
        track = self.__dict__.get("track")
        return None if track is None else track.lane_at(self.s)[1]

    @lane.setter
    def lane(self, value: Any) -> None:
        self._reject_assignment("lane")

    def _reject_assignment(self, name: str) -> None:
        if "track" in self.__dict__:
            raise AttributeError(
                f"{type(self).__name__}.{name} follows the arc length s along the route;"
                " it cannot be assigned"
            )


class EgoVehicle(OnRoute, ControlledVehicle):
    """The ego: a kinematic bicycle that steers itself along its route.

    The lateral controller is highway-env's ``ControlledVehicle.steering_control`` (lateral
    position -> heading -> heading rate -> steering angle) applied to the route polyline
    instead of a lane, plus a curvature feedforward: the heading rate ``speed * curvature``
    the route needs and the slip angle of the kinematic bicycle (its velocity points
    ``beta`` off its heading), in place of highway-env's pursuit look-ahead. This keeps the
    car within about 0.2 m of the centre line through the 9 m right turns at up to 15 m/s
    (highway-env's controller drifts by over 0.5 m at 8 m/s). The longitudinal command is
    the acceleration set by the action. The speed never goes negative: braking at
    standstill holds the car.

    Args:
        road: The road.
        track: The ego's route.
        s: Initial arc length of the centre along the route [m].
        speed: Initial speed [m/s].
        agent_id: The ego's id.
    """

    LENGTH = CAR_LENGTH
    WIDTH = CAR_WIDTH
    CURVATURE_SPAN = 1.0  # [m] half-span over which the route curvature is estimated
    PURSUIT = 0.0  # [s] heading look-ahead (the feedforward replaces highway-env's 0.1 s)
    #: [rad] Slant beyond the feedforward's ``asin(curvature * LENGTH / 2)`` that the body
    #: may show: the heading loop's overshoot plus the route polyline's heading steps (half a
    #: vertex turn, 1.6 deg on the 9 m turns sampled every 0.5 m); measured up to 1.1 deg.
    SLANT_ALLOWANCE = math.radians(2.0)
    LATERAL_ALLOWANCE = 0.2  # [m] largest offset of the centre from the route (measured 0.16)

    def __init__(self, road: Road, track: Track, s: float, speed: float, agent_id: str) -> None:
        x, y, heading = track.pose(s)
        super().__init__(road, [x, y], heading, speed)
        self.track = track
        self.s = float(s)
        self.route = track.route
        self.target_lane_index = self.lane_index  # the lane at reset (not used to steer)
        self.lateral = 0.0
        self.agent_id = agent_id
        self.color = EGO_COLOR
        self.commanded_acceleration = 0.0
        self.applied_acceleration = 0.0
        curvature = float(np.max(np.abs(track.path.curvature(track.path.stations))))
        #: [m] How far the body reaches beyond its rectangle along the route
        #: (:func:`rs_gym.agent.slip_body_margin` at the route's tightest curve): the
        #: ``body_margin`` of the ego's :class:`rs_gym.Agent`, so the filter's ego areas
        #: hold the slanted body.
        self.body_margin = slip_body_margin(
            self.LENGTH,
            self.WIDTH,
            float(curvature),
            slant_allowance=self.SLANT_ALLOWANCE,
            lateral=self.LATERAL_ALLOWANCE,
        )

    def act(self, action: dict | str | None = None) -> None:
        """Store a new acceleration command (``{"acceleration": a}``) and steer along the route.

        Args:
            action: ``{"acceleration": a}`` [m/s^2], or None to keep the last command.
        """
        if isinstance(action, dict) and "acceleration" in action:
            self.commanded_acceleration = float(action["acceleration"])
        acceleration = self.commanded_acceleration
        if self.speed <= 0.0 and acceleration < 0.0:
            acceleration = 0.0
        self.action = {"steering": self.route_steering(), "acceleration": acceleration}

    def route_steering(self) -> float:
        """Return the steering angle [rad] that tracks the route's centre line."""
        speed = self.speed if abs(self.speed) > 1e-2 else 1e-2
        ahead = self.track.heading(self.s + self.speed * self.PURSUIT)
        lateral_speed = -self.KP_LATERAL * self.lateral
        heading_ref = ahead + min(
            max(math.asin(min(max(lateral_speed / speed, -1.0), 1.0)), -math.pi / 4), math.pi / 4
        )
        # Curvature feedforward (not in highway-env): the heading rate the route needs, and
        # the body heading that makes the velocity (heading + slip angle) follow the route.
        span = self.CURVATURE_SPAN
        turn = _wrap(self.track.heading(self.s + span) - self.track.heading(self.s - span))
        curvature = turn / (2 * span)
        slip_ff = math.asin(min(max(curvature * self.LENGTH / 2, -1.0), 1.0))
        heading_rate = self.speed * curvature
        heading_rate += self.KP_HEADING * _wrap(heading_ref - slip_ff - self.heading)
        slip = math.asin(min(max(self.LENGTH / 2 / speed * heading_rate, -1.0), 1.0))
        steering = math.atan(2 * math.tan(slip))
        return min(max(steering, -self.MAX_STEERING_ANGLE), self.MAX_STEERING_ANGLE)

    def step(self, dt: float) -> None:
        """Integrate the bicycle model (highway-env's, midpoint heading) and update ``s``.

        Args:
            dt: Time step [s].
        """
        if self.crashed:
            self.action = {"steering": 0.0, "acceleration": -self.speed}
        steering = self.action["steering"]
        acceleration = self.action["acceleration"]
        beta = math.atan(0.5 * math.tan(steering))
        speed = self.speed
        turn = speed * math.sin(beta) / (self.LENGTH / 2) * dt
        course = self.heading + beta + 0.5 * turn  # midpoint rule: exact on a circle
        self.position[0] += speed * math.cos(course) * dt
        self.position[1] += speed * math.sin(course) * dt
        if self.impact is not None:
            self.position += self.impact
            self.crashed = True
            self.impact = None
        self.heading += turn
        new_speed = max(speed + acceleration * dt, 0.0)
        self.applied_acceleration = (new_speed - speed) / dt
        self.speed = new_speed
        self.s, self.lateral = self.track.locate(
            float(self.position[0]), float(self.position[1]), self.s
        )


class ScriptedCar(OnRoute, Vehicle):
    """A scripted other agent: moves kinematically along its route (no lateral dynamics).

    Its longitudinal acceleration is set each frame by :class:`envs.traffic.TrafficRoad`
    (IDM toward ``desired_speed``, braking for leaders and for occupied conflict zones,
    scripted events); :meth:`step` integrates it exactly for the frame (constant
    acceleration, stopping at zero speed) and places the vehicle on its route.

    The IDM parameters are class attributes (a car here, :class:`Truck` below).

    Args:
        road: The road.
        track: The agent's route.
        s: Initial arc length of the centre [m].
        speed: Initial speed [m/s].
        agent_id: The agent's id.
        desired_speed: IDM desired speed [m/s].
        events: Scripted events, in order.
    """

    LENGTH = CAR_LENGTH
    WIDTH = CAR_WIDTH
    KIND = "car"
    ACC_MAX = 2.0  # [m/s^2] IDM maximum acceleration
    COMFORT_DECEL = 3.0  # [m/s^2] IDM comfortable deceleration
    MAX_DECEL = 9.0  # [m/s^2] hardest braking
    TIME_WANTED = 1.2  # [s] IDM time headway
    DISTANCE_WANTED = 2.0  # [m] IDM standstill gap (bumper to bumper / to a zone entry)
    DELTA = 4.0  # IDM velocity exponent

    def __init__(
        self,
        road: Road,
        track: Track,
        s: float,
        speed: float,
        agent_id: str,
        desired_speed: float,
        events: tuple[ScriptedEvent, ...] = (),
    ) -> None:
        x, y, heading = track.pose(s)
        super().__init__(road, [x, y], heading, speed)
        self.track = track
        self.s = float(s)
        self.route = track.route
        self.agent_id = agent_id
        self.desired_speed = float(desired_speed)
        self.events = list(events)
        self.color = OTHER_COLOR
        self.applied_acceleration = 0.0
        self.action = {"steering": 0.0, "acceleration": 0.0}

    def act(self, action: dict | str | None = None) -> None:
        """Do nothing: the road sets the acceleration (see :class:`envs.traffic.TrafficRoad`)."""

    def step(self, dt: float) -> None:
        """Advance along the route with the current acceleration for ``dt`` seconds.

        Args:
            dt: Time step [s].
        """
        acceleration = -self.speed / dt if self.crashed else self.action["acceleration"]
        speed = self.speed
        new_speed = speed + acceleration * dt
        if new_speed < 0.0:
            distance = speed * speed / (-2.0 * acceleration) if acceleration < 0.0 else 0.0
            new_speed = 0.0
        else:
            distance = 0.5 * (speed + new_speed) * dt
        self.applied_acceleration = (new_speed - speed) / dt
        self.speed = new_speed
        self.s += distance
        x, y, self.heading = self.track.pose(self.s)
        self.position[0] = x
        self.position[1] = y
        if self.impact is not None:  # on rails: a collision stops it but does not push it
            self.crashed = True
            self.impact = None


class Truck(ScriptedCar):
    """A scripted truck, 12 m x 2.5 m, with gentler IDM parameters."""

    LENGTH = TRUCK_LENGTH
    WIDTH = TRUCK_WIDTH
    KIND = "truck"
    ACC_MAX = 1.0
    COMFORT_DECEL = 2.0
    MAX_DECEL = 7.0
    TIME_WANTED = 1.5
    DISTANCE_WANTED = 2.5


def scripted_class(kind: str) -> type[ScriptedCar]:
    """Return the vehicle class of a scenario agent kind (``"car"`` or ``"truck"``)."""
    return Truck if kind == "truck" else ScriptedCar
