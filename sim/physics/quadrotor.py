"""The simulated quadrotor: true state, one fixed step at a time, sensors, ground contact and collisions.

Uncertainty the controller does not see comes from SimConfig.disturbances: mass and inertia scale, a
payload attached mid-flight, motor efficiency (achieved thrust = efficiency * command), motor_tau override,
steady wind and gusts (through the drag), external force/torque pushes.

Ground: the plane z = ground_z (NED; 0, or the floor bounds_hi z of a world box). The vehicle's centre rests
on it: contact is inelastic and sticky (velocity and body rate zeroed, roll and pitch levelled, yaw kept), so
it neither penetrates nor slides; it lifts off as soon as the net force points up. A touchdown faster than
``crash_speed`` or more tilted than ``crash_tilt`` is a crash: it is recorded in ``collisions`` (kind GROUND)
as well as in ``touchdowns``, so a fall out of the sky is never reported as a clean flight. Obstacles are
not solid: the vehicle passes through them and each contact episode is recorded (sim.physics.collision).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from sim.params import SimConfig
from sim.physics import rigid_body
from sim.physics.collision import CollisionEvent, CollisionKind, CollisionMonitor, SignedDistanceWorld
from sim.physics.disturbances import Schedule
from sim.physics.mixer import Mixer
from sim.physics.sensors import Measurement, Sensors
from sim.physics.wind import Wind

_ZERO3 = (0.0, 0.0, 0.0)
_ZERO6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass
class QuadState:
    """True state of the vehicle (a snapshot: changing it does not change the simulation)."""

    t: float
    p: np.ndarray  # (3,) NED m
    v: np.ndarray  # (3,) NED m/s
    q: np.ndarray  # (4,) w x y z body->world
    w: np.ndarray  # (3,) body FRD rad/s
    rotor_thrust: np.ndarray  # (4,) N, actual (after lag and efficiency), PX4 motor order


@dataclass(frozen=True)
class Touchdown:
    """The vehicle reached the ground at time t, position p, with velocity v (NED) just before contact;
    ``hard``: too fast or too tilted for a landing (also recorded as a GROUND collision)."""

    t: float
    p: tuple[float, float, float]
    v: tuple[float, float, float]
    hard: bool = False


def ground_height(world: object | None) -> float:
    """Ground z (NED) for a world: its box's floor (bounds_hi z) when it has one, else 0."""
    hi = getattr(world, "bounds_hi", None)
    return 0.0 if hi is None else float(np.asarray(hi, dtype=float)[2])


class Quadrotor:
    """6-DoF quadrotor plant at a fixed step of 1 / config.rate_hz seconds; see sim.physics.rigid_body."""

    def __init__(self, config: SimConfig, start: ArrayLike = (0.0, 0.0, 0.0), yaw: float = 0.0,
                 world: SignedDistanceWorld | None = None, on_ground: bool = True,
                 crash_speed: float = 2.0, crash_tilt: float = math.radians(45.0)) -> None:
        """``on_ground``: rest on the ground below ``start`` with rotors stopped; else hover at ``start``
        with the rotors spinning at hover thrust (trimmed). ``world``: anything with
        signed_distance((N,3)) -> (N,); it sets the ground height and enables collision checks.
        ``crash_speed`` (m/s) and ``crash_tilt`` (rad): touchdowns beyond either are crashes. 2 m/s is about
        three times PX4's default landing speed (MPC_LAND_SPEED 0.7 m/s), the impact of a 0.2 m drop."""
        if config.rate_hz <= 0.0:
            raise ValueError(f"SimConfig.rate_hz must be > 0, got {config.rate_hz}")
        veh, dist = config.vehicle, config.disturbances
        if dist.motor_efficiency <= 0.0:
            raise ValueError(f"Disturbances.motor_efficiency must be > 0, got {dist.motor_efficiency}")
        if veh.mass <= 0.0 or veh.rotor_thrust_max <= 0.0 or veh.radius < 0.0 or veh.drag_coeff < 0.0:
            raise ValueError("QuadParams: mass and rotor_thrust_max must be > 0, radius and drag_coeff >= 0")
        self.config = config
        self.params = veh
        self.dt = 1.0 / config.rate_hz
        tau = veh.motor_tau if dist.motor_tau is None else dist.motor_tau
        self.consts = rigid_body.BodyConstants.make(
            self.dt, veh.gravity, tuple(c * dist.inertia_scale for c in veh.inertia), veh.arm_length,
            veh.yaw_torque_per_thrust, veh.drag_coeff, tau)
        self.mixer = Mixer(veh)
        self.efficiency = float(dist.motor_efficiency)
        self.wind = Wind(dist.wind, dist.gusts)
        self.schedule = Schedule(veh, dist)
        self.sensors = Sensors(config.sensors, config.seed, veh.thrust_coeff)
        self.world = world
        self.ground_z = ground_height(world)
        self._collisions: list[CollisionEvent] = []
        self.collision = None if world is None else CollisionMonitor(world, veh.radius,
                                                                     events=self._collisions)
        self.touchdowns: list[Touchdown] = []
        self.crash_speed = float(crash_speed)
        self._crash_cos = math.cos(crash_tilt)
        self._t_max = float(veh.rotor_thrust_max)
        self._k = 0  # step count; t = k * dt avoids accumulating rounding
        self.t = 0.0  # sim time (s), k * dt: an attribute, read many times per step
        x, y, z = (float(c) for c in np.asarray(start, dtype=float).reshape(3))
        qw, qz = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
        self.on_ground = bool(on_ground)
        if self.on_ground:
            z = self.ground_z
        self._s: rigid_body.State = (x, y, z, 0.0, 0.0, 0.0, qw, 0.0, 0.0, qz, 0.0, 0.0, 0.0) + (0.0,) * 4
        if not self.on_ground:
            self.trim()
        self._snapshot: QuadState | None = None
        self._track_collision()

    # --- time and state -------------------------------------------------------------------------------
    @property
    def position(self) -> tuple[float, float, float]:
        """True position (NED, m) as plain floats: the cheap accessor for per-step loops."""
        s = self._s
        return (s[0], s[1], s[2])

    @property
    def state(self) -> QuadState:
        """The current true state (a fresh snapshot, cached until the next step)."""
        if self._snapshot is None:
            s = self._s
            self._snapshot = QuadState(self.t, np.array(s[0:3]), np.array(s[3:6]), np.array(s[6:10]),
                                       np.array(s[10:13]), np.array(s[13:17]))
        return self._snapshot

    def set_state(self, p: ArrayLike, v: ArrayLike = _ZERO3, q: ArrayLike = (1.0, 0.0, 0.0, 0.0),
                  w: ArrayLike = _ZERO3, rotor_thrust: ArrayLike | None = None) -> None:
        """Put the vehicle in the given state (in the air unless p is on or below the ground); for tests."""
        qa = np.asarray(q, dtype=float).reshape(4)
        qa = qa / np.linalg.norm(qa)
        tr = self._s[13:17] if rotor_thrust is None else np.asarray(rotor_thrust, dtype=float).reshape(4)
        self._s = tuple(float(c) for c in (*np.asarray(p, float).reshape(3), *np.asarray(v, float).reshape(3),
                                           *qa, *np.asarray(w, float).reshape(3), *tr))
        self.on_ground = False
        self._snapshot = None
        self._track_collision()

    @property
    def mass(self) -> float:
        """True mass now (kg), payload included once attached."""
        return self.schedule.mass(self.t)

    def hover_thrust(self) -> float:
        """Per-rotor thrust *command* (N) that hovers the true current mass (efficiency accounted for)."""
        return self.mass * self.params.gravity / (4.0 * self.efficiency)

    def trim(self) -> None:
        """In the air at the current position, level (yaw kept), at rest, rotors at hover thrust."""
        s = self._s
        qw, qx, qy, qz = rigid_body.level(*s[6:10])
        th = self.mass * self.params.gravity / 4.0  # actual thrust
        self._s = (s[0], s[1], s[2], 0.0, 0.0, 0.0, qw, qx, qy, qz, 0.0, 0.0, 0.0, th, th, th, th)
        self.on_ground = False
        self._snapshot = None

    # --- stepping ---------------------------------------------------------------------------------------
    def step(self, rotor_cmd: ArrayLike) -> None:
        """Advance one step dt with rotor thrust commands (4,) N, PX4 order, clipped to [0, T_max] and held.

        Achieved thrust tends to efficiency * command with the motor lag.
        """
        cmd = rotor_cmd.tolist() if isinstance(rotor_cmd, np.ndarray) else rotor_cmd
        c1, c2, c3, c4 = cmd
        if not (c1 == c1 and c2 == c2 and c3 == c3 and c4 == c4):  # NaN: a bug upstream, never fly it
            raise ValueError(f"Quadrotor.step: rotor command contains NaN at t={self.t:.6f} s: {list(cmd)}")
        t_max, eff = self._t_max, self.efficiency
        c1 = 0.0 if c1 < 0.0 else eff * (t_max if c1 > t_max else c1)
        c2 = 0.0 if c2 < 0.0 else eff * (t_max if c2 > t_max else c2)
        c3 = 0.0 if c3 < 0.0 else eff * (t_max if c3 > t_max else c3)
        c4 = 0.0 if c4 < 0.0 else eff * (t_max if c4 > t_max else c4)
        # Time-varying inputs are sampled at mid-step: second order for smooth ones, and a window edge (push,
        # payload) falls on whole steps without rounding surprises.
        sched = self.schedule
        tm = (self._k + 0.5) * self.dt
        wind = self.wind.steady if self.wind.is_constant else self.wind.at(tm)
        push = sched.push(tm) if sched.has_pushes else _ZERO6
        mass = sched.base_mass if sched.payload is None else sched.mass(tm)
        c1, c2, c3, c4 = float(c1), float(c2), float(c3), float(c4)
        s = rigid_body.step(self._s, c1, c2, c3, c4, mass, self.consts, wind, push)
        self._k += 1
        self.t = self._k * self.dt
        if s[2] >= self.ground_z:  # at or below the ground: contact
            if not self.on_ground:
                self._touch_down(s)
            qw, qx, qy, qz = rigid_body.level(s[6], s[7], s[8], s[9])
            old = self._s
            x, y = (old[0], old[1]) if self.on_ground else (s[0], s[1])
            s = (x, y, self.ground_z, 0.0, 0.0, 0.0, qw, qx, qy, qz, 0.0, 0.0, 0.0) + s[13:17]
            self.on_ground = True
        else:
            self.on_ground = False
        self._s = s
        self._snapshot = None
        if self.collision is not None:
            self.collision.update(self.t, s[0], s[1], s[2])

    def _touch_down(self, s: rigid_body.State) -> None:
        p = (s[0], s[1], self.ground_z)
        speed = math.sqrt(s[3] * s[3] + s[4] * s[4] + s[5] * s[5])
        upright = 1.0 - 2.0 * (s[7] * s[7] + s[8] * s[8])  # cos of the tilt: body z against world z
        hard = speed > self.crash_speed or upright < self._crash_cos
        self.touchdowns.append(Touchdown(self.t, p, (s[3], s[4], s[5]), hard))
        if hard:
            self._collisions.append(CollisionEvent(self.t, p, 0.0, CollisionKind.GROUND))

    def run(self, rotor_cmd: ArrayLike, duration: float) -> None:
        """Step with a constant command for ``duration`` seconds (rounded to whole steps)."""
        for _ in range(int(round(duration / self.dt))):
            self.step(rotor_cmd)

    # --- sensing ----------------------------------------------------------------------------------------
    def acceleration(self) -> tuple[float, float, float]:
        """True world acceleration (NED m/s^2) now: zero while resting on the ground."""
        t = self.t
        sched = self.schedule
        wind = self.wind.steady if self.wind.is_constant else self.wind.at(t)
        push = sched.push(t) if sched.has_pushes else _ZERO6
        mass = sched.base_mass if sched.payload is None else sched.mass(t)
        a = rigid_body.acceleration(self._s, mass, self.consts, wind, push)
        if self.on_ground and a[2] >= 0.0:
            return _ZERO3
        return a

    def measure(self) -> Measurement:
        """Sensor readings now (noise per SimConfig.sensors, one draw per call): Sensors.measure's, without its
        call (every physics step)."""
        return Measurement.of_floats(self.t, self.sensors.values(self._s, self.acceleration(), self.params.gravity))

    def measure_values(self) -> list[float]:
        """``measure`` as 20 floats (p, v, q, gyro, accel, rotor speeds; time is ``t``), one draw per call: for
        in-process loops that hand floats to a controller."""
        return self.sensors.values(self._s, self.acceleration(), self.params.gravity)

    # --- collisions -------------------------------------------------------------------------------------
    @property
    def collisions(self) -> list[CollisionEvent]:
        """One event per contact episode with an obstacle or wall, and one per crash on the ground, in time
        order (the same list object for the whole run: readers may keep an index into it)."""
        return self._collisions

    @property
    def min_distance(self) -> float:
        """Running min of the clearance (centre distance to obstacles minus radius), m, over the checked
        samples (an upper bound of the true minimum, within 10 % of it); inf without a world."""
        return math.inf if self.collision is None else self.collision.min_distance

    @property
    def min_distance_bound(self) -> float:
        """Certified lower bound (m) of the minimum clearance over every step; inf without a world."""
        return math.inf if self.collision is None else self.collision.min_distance_bound

    @property
    def in_collision(self) -> bool:
        return self.collision is not None and self.collision.in_contact

    def clearance(self) -> float:
        """Clearance now (m), evaluated exactly (one signed-distance call); inf without a world."""
        if self.collision is None:
            return math.inf
        s = self._s
        return self.collision.distance(s[0], s[1], s[2])

    def clearance_bound(self) -> float:
        """A cheap lower bound (m) of the clearance now, from the last check and the motion since; for logging
        every sample without a signed-distance call. Exact right after a check; inf without a world."""
        if self.collision is None:
            return math.inf
        s = self._s
        return self.collision.clearance_bound(s[0], s[1], s[2])

    @property
    def landed(self) -> bool:
        """Resting on the ground."""
        return self.on_ground

    def _track_collision(self) -> None:
        if self.collision is not None:
            s = self._s
            self.collision.jump(self.t, s[0], s[1], s[2])
