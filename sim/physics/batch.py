"""N quadrotors stepped at once: the equations and integrator of sim.physics.rigid_body over a leading axis.

For Monte Carlo campaigns: one numpy call per operation for all N vehicles instead of N scalar
steps. Every formula is the scalar step's, written in the same order, so one vehicle here follows
sim.physics.quadrotor.Quadrotor to rounding (tests/test_batch_physics.py checks it step by step).

State layout: ``s`` is (17, N) (struct of arrays: ``s[0]`` is every vehicle's north position), rows as the
17-tuple of rigid_body: p (3), v (3), q (4, w x y z body->world), w (3, body FRD) and actual rotor thrust (4).

Per vehicle, each may have its own SimConfig (vehicle, disturbances, sensors, seed) and world; all share the
step dt (one rate_hz) and the clock. Disturbances are vectorised by slot (gust k, push k of each vehicle,
zero-padded). Sensors: each vehicle keeps its own seeded numpy Generator and draws its blocks of noise exactly
as sim.physics.sensors.Sensors does, so a vehicle sees the same noise here as alone. Collisions: each vehicle
with a world keeps a sim.physics.collision.CollisionMonitor; the path length is accumulated here for all
vehicles at once and a monitor is called only on the steps one of its obstacles falls due, which is exactly
when the monitor itself would do any work (see ``_collide``).

``active`` (N,) bool: vehicles switched off (a finished or diverged case) keep their state frozen.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from sim.params import SimConfig
from sim.physics import rigid_body
from sim.physics.collision import CollisionEvent, CollisionKind, CollisionMonitor
from sim.physics.disturbances import Schedule
from sim.physics.mixer import allocate, normalised_wrench
from sim.physics.quadrotor import ground_height
from sim.physics.sensors import BLOCK, Sensors, readings
from sim.physics.wind import GustShape, gust_shape
from spgc_drone.geometry import ARRAY, lever, normalisation_scales

_SHAPE_CODE = {GustShape.STEP: 0, GustShape.ONE_MINUS_COS: 1, GustShape.RAMP: 2}


@dataclass(frozen=True)
class BatchConstants:
    """rigid_body.BodyConstants of N vehicles, one (N,) array per field (dt shared)."""

    dt: float
    gravity: np.ndarray
    Jx: np.ndarray
    Jy: np.ndarray
    Jz: np.ndarray
    lever: np.ndarray
    k_yaw: np.ndarray
    drag: np.ndarray
    decay: np.ndarray
    mean_weight: np.ndarray


@dataclass
class BatchMeasurement:
    """Sensor readings of N vehicles at time t; each field (N, k) as sim.physics.sensors.Measurement."""

    t: float
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    rotor_speed: np.ndarray


def step_batch(
    s: np.ndarray,
    c: np.ndarray,
    mass: np.ndarray,
    k: BatchConstants,
    wind: np.ndarray,
    push: np.ndarray | None,
) -> np.ndarray:
    """rigid_body.step for N vehicles: s (17, N), actual-thrust targets c (4, N), mass (N,), wind (3, N),
    push (6, N) or None (no push). Returns the new (17, N) state."""
    if push is None:
        push = np.zeros((6, s.shape[1]))
    c1, c2, c3, c4 = c
    return np.stack(rigid_body.step(s, c1, c2, c3, c4, mass, k, wind, push, ARRAY))  # type: ignore[arg-type]


def level_batch(q: np.ndarray) -> np.ndarray:
    """rigid_body.level for (4, N) quaternions: roll = pitch = 0, yaw kept."""
    return np.stack(rigid_body.level(*q, ops=ARRAY))


class _Disturbances:
    """Mass, wind and pushes of N vehicles at time t, vectorised by slot (padded with inert entries)."""

    def __init__(self, configs: Sequence[SimConfig]) -> None:
        n = len(configs)
        scheds = [Schedule(c.vehicle, c.disturbances) for c in configs]
        self.base_mass = np.array([s.base_mass for s in scheds])
        self.payload_mass = np.array([0.0 if s.payload is None else s.payload.mass for s in scheds])
        self.t_attach = np.array([math.inf if s.payload is None else s.payload.t_attach for s in scheds])
        self.has_payload = bool(np.any(np.isfinite(self.t_attach)))
        self.mass_with_payload = self.base_mass + self.payload_mass
        self.steady = np.array([[float(x) for x in c.disturbances.wind] for c in configs]).T.reshape(3, n)
        ng = max((len(c.disturbances.gusts) for c in configs), default=0)
        self.gusts = []  # per slot: (shape code (N,), t0, duration, velocity (3, N), present (N,))
        for g in range(ng):
            code, t0, dur, vel, present = (
                np.zeros(n, int),
                np.full(n, math.inf),
                np.ones(n),
                np.zeros((3, n)),
                np.zeros(n, bool),
            )
            for i, c in enumerate(configs):
                if g < len(c.disturbances.gusts):
                    gu = c.disturbances.gusts[g]
                    shape = gust_shape(gu)
                    if shape is not GustShape.STEP and gu.duration <= 0.0:
                        raise ValueError(
                            f"vehicle {i}: Gust with shape {shape.value} needs duration > 0, "
                            f"got {gu.duration}"
                        )
                    code[i], t0[i], dur[i] = _SHAPE_CODE[shape], float(gu.t_start), float(gu.duration)
                    vel[:, i] = [float(x) for x in gu.velocity]
                    present[i] = True
            self.gusts.append((code, t0, dur, vel, present))
        npush = max((len(c.disturbances.pushes) for c in configs), default=0)
        self.pushes = []  # per slot: (t0 (N,), t1 (N,), wrench (6, N))
        for k in range(npush):
            t0, t1, wr = np.full(n, math.inf), np.full(n, math.inf), np.zeros((6, n))
            for i, c in enumerate(configs):
                if k < len(c.disturbances.pushes):
                    p = c.disturbances.pushes[k]
                    if p.duration < 0.0:
                        raise ValueError(f"vehicle {i}: Push.duration must be >= 0, got {p.duration}")
                    t0[i], t1[i] = float(p.t_start), float(p.t_start + p.duration)
                    wr[:, i] = [*map(float, p.force), *map(float, p.torque)]
            self.pushes.append((t0, t1, wr))

    def mass(self, t: float) -> np.ndarray:
        if not self.has_payload:
            return self.base_mass
        return np.where(t >= self.t_attach, self.mass_with_payload, self.base_mass)

    def wind(self, t: float) -> np.ndarray:
        """(3, N) wind velocity at t; the same sums in the same order as sim.physics.wind.Wind.at."""
        if not self.gusts:
            return self.steady
        w = self.steady.copy()
        with np.errstate(divide="ignore", invalid="ignore"):  # step gusts may have duration 0 (unused)
            return self._add_gusts(w, t)

    def _add_gusts(self, w: np.ndarray, t: float) -> np.ndarray:
        for code, t0, dur, vel, present in self.gusts:
            started = present & (t >= t0)
            if not started.any():
                continue
            # The same expressions as sim.physics.wind.gust_factor (same rounding).
            ramp = np.where(code == 2, (t - t0) / dur, 0.5 * (1.0 - np.cos(math.pi * (t - t0) / dur)))
            f = np.where((code == 0) | (t >= t0 + dur), 1.0, ramp)
            f = np.where(started, f, 0.0)
            w = np.where(f != 0.0, w + f * vel, w)
        return w

    def push(self, t: float) -> np.ndarray | None:
        """(6, N) external wrench at t (force world, torque body), or None when no vehicle has a push."""
        if not self.pushes:
            return None
        out = np.zeros((6, len(self.base_mass)))
        for t0, t1, wr in self.pushes:
            on = (t0 <= t) & (t < t1)
            out = np.where(on, out + wr, out)
        return out


def _common_rate(configs: Sequence[SimConfig]) -> float:
    """The one rate_hz every vehicle of a batch shares."""
    if not configs:
        raise ValueError("BatchQuadrotor needs at least one SimConfig")
    rates = {c.rate_hz for c in configs}
    if len(rates) != 1:
        raise ValueError(f"every vehicle of a batch needs the same rate_hz, got {sorted(rates)}")
    rate = rates.pop()
    if rate <= 0.0:
        raise ValueError(f"SimConfig.rate_hz must be > 0, got {rate}")
    return rate


def _batch_constants(configs: Sequence[SimConfig], dt: float) -> BatchConstants:
    """Each vehicle's rigid_body.BodyConstants (validated as Quadrotor validates them), stacked field by field."""
    per_vehicle = []
    for i, cfg in enumerate(configs):
        v, d = cfg.vehicle, cfg.disturbances
        if d.motor_efficiency <= 0.0:
            raise ValueError(f"vehicle {i}: Disturbances.motor_efficiency must be > 0, got {d.motor_efficiency}")
        if v.mass <= 0.0 or v.rotor_thrust_max <= 0.0 or v.radius < 0.0 or v.drag_coeff < 0.0:
            raise ValueError(
                f"vehicle {i}: QuadParams: mass and rotor_thrust_max must be > 0, radius and drag_coeff >= 0"
            )
        tau = v.motor_tau if d.motor_tau is None else d.motor_tau
        try:
            per_vehicle.append(rigid_body.BodyConstants.make(
                dt, v.gravity, tuple(c * d.inertia_scale for c in v.inertia), v.arm_length,
                v.yaw_torque_per_thrust, v.drag_coeff, tau))
        except ValueError as exc:
            raise ValueError(f"vehicle {i}: {exc}") from exc
    fields = [f.name for f in dataclasses.fields(BatchConstants)][1:]
    return BatchConstants(dt, *(np.array([getattr(b, f) for b in per_vehicle], float) for f in fields))


class BatchQuadrotor:
    """N quadrotor plants in lockstep at a fixed step 1 / rate_hz, each as sim.physics.quadrotor.Quadrotor.

    Starts in the air (trimmed at ``starts``) unless ``on_ground``. Ground contact is the same sticky plane
    as Quadrotor's; touchdowns too fast or too tilted are recorded as GROUND collisions.
    """

    def __init__(
        self,
        configs: Sequence[SimConfig],
        starts: ArrayLike,
        worlds: Sequence[object | None] | None = None,
        on_ground: bool = False,
        crash_speed: float = 2.0,
        crash_tilt: float = math.radians(45.0),
    ) -> None:
        configs = list(configs)
        n = len(configs)
        rate = _common_rate(configs)
        starts = np.asarray(starts, dtype=float)
        if starts.shape != (n, 3):
            raise ValueError(f"starts must be ({n}, 3) for {n} configs, got shape {starts.shape}")
        worlds = [None] * n if worlds is None else list(worlds)
        if len(worlds) != n:
            raise ValueError(f"worlds must have one entry per config ({n}), got {len(worlds)}")
        self.n = n
        self.configs = configs
        self.dt = 1.0 / rate
        veh = [c.vehicle for c in configs]
        dist = [c.disturbances for c in configs]
        self.consts = _batch_constants(configs, self.dt)
        arr = np.array
        self.t_max = arr([v.rotor_thrust_max for v in veh], float)
        self.efficiency = arr([d.motor_efficiency for d in dist], float)
        self.dist = _Disturbances(configs)
        self._sensors = [Sensors(c.sensors, c.seed, c.vehicle.thrust_coeff) for c in configs]
        self._inv_kt = arr([1.0 / c.vehicle.thrust_coeff for c in configs])
        self._errors = np.zeros((BLOCK, 20, n))
        self._row = BLOCK
        self.ground_z = arr([ground_height(w) for w in worlds], float)
        self.crash_speed = float(crash_speed)
        self._crash_cos = math.cos(crash_tilt)
        self.collisions: list[list[CollisionEvent]] = [[] for _ in range(n)]
        self.monitors: list[CollisionMonitor | None] = [
            None if w is None else CollisionMonitor(w, v.radius, events=self.collisions[i])
            for i, (w, v) in enumerate(zip(worlds, veh, strict=True))
        ]
        self._k = 0
        self.on_ground = np.full(n, bool(on_ground))
        s = np.zeros((17, n))
        s[0:3] = starts.T
        s[6] = 1.0
        if on_ground:
            s[2] = self.ground_z
        self.s = s
        if not on_ground:
            self.trim()
        self._with_world = np.array([m is not None for m in self.monitors])
        self._path = np.zeros(n)  # path length flown, as each monitor counts it
        self._due = np.full(n, math.inf)
        self._prev = self.s[0:3].copy()
        for i, m in enumerate(self.monitors):
            if m is not None:
                m.jump(0.0, *(float(x) for x in self.s[0:3, i]))
                self._due[i] = m.next_due

    # --- time and state -------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self._k * self.dt

    @property
    def position(self) -> np.ndarray:
        """(3, N) true positions (a view: copy it to keep it)."""
        return self.s[0:3]

    def mass(self) -> np.ndarray:
        return self.dist.mass(self.t)

    def trim(self) -> None:
        """Every vehicle in the air where it is, level (yaw kept), at rest, rotors at hover thrust."""
        th = self.mass() * self.consts.gravity / 4.0
        s = self.s
        s[6:10] = level_batch(s[6:10])
        s[3:6] = 0.0
        s[10:13] = 0.0
        s[13:17] = th
        self.on_ground[:] = False

    # --- stepping ---------------------------------------------------------------------------------------
    def step(self, rotor_cmd: ArrayLike, active: np.ndarray | None = None) -> None:
        """Advance one dt with rotor thrust commands (4, N) N, PX4 order, clipped to [0, T_max] and held.

        Vehicles with ``active`` False keep their state (their command is not checked).
        """
        c = np.asarray(rotor_cmd, dtype=float)
        if c.shape != (4, self.n):
            raise ValueError(f"rotor_cmd must be (4, {self.n}), got shape {c.shape}")
        bad = np.isnan(c).any(axis=0)
        if active is not None:
            bad &= active
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"BatchQuadrotor.step: rotor command of vehicle {i} contains NaN at t={self.t:.6f} s: "
                f"{c[:, i].tolist()}"
            )
        c = np.where(c < 0.0, 0.0, self.efficiency * np.where(c > self.t_max, self.t_max, c))
        d = self.dist
        tm = (self._k + 0.5) * self.dt
        with np.errstate(all="ignore"):  # frozen (diverged) vehicles may hold inf/NaN
            s = step_batch(self.s, c, d.mass(tm), self.consts, d.wind(tm), d.push(tm))
        self._k += 1
        contact = s[2] >= self.ground_z
        if contact.any():
            s = self._contact(s, contact if active is None else contact & active)
        elif active is None:
            self.on_ground[:] = False
        else:
            self.on_ground &= ~active
        if active is not None:
            s = np.where(active, s, self.s)
        self.s = s
        if self._with_world.any():
            self._collide(active)

    def _contact(self, s: np.ndarray, contact: np.ndarray) -> np.ndarray:
        old = self.s
        new_touch = contact & ~self.on_ground
        for i in np.flatnonzero(new_touch):
            vx, vy, vz = s[3, i], s[4, i], s[5, i]
            speed = math.sqrt(vx * vx + vy * vy + vz * vz)
            upright = 1.0 - 2.0 * (s[7, i] * s[7, i] + s[8, i] * s[8, i])
            if speed > self.crash_speed or upright < self._crash_cos:
                self.collisions[i].append(
                    CollisionEvent(
                        self.t,
                        (float(s[0, i]), float(s[1, i]), float(self.ground_z[i])),
                        0.0,
                        CollisionKind.GROUND,
                    )
                )
        rest = s.copy()
        rest[0:2] = np.where(self.on_ground, old[0:2], s[0:2])
        rest[2] = self.ground_z
        rest[3:6] = 0.0
        rest[6:10] = level_batch(s[6:10])
        rest[10:13] = 0.0
        self.on_ground = contact.copy()
        return np.where(contact, rest, s)

    def _collide(self, active: np.ndarray | None) -> None:
        # The monitor accumulates sqrt(dx^2 + dy^2 + dz^2) per step and works only when its path length
        # reaches the next obstacle's due length: the same sums here, for all vehicles at once.
        p = self.s[0:3]
        d = p - self._prev
        ds = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if active is not None:
            ds = np.where(active, ds, 0.0)
        before = self._path
        self._path = before + ds
        due = self._with_world & (self._path >= self._due)
        if active is not None:
            due &= active
        t = self.t
        for i in np.flatnonzero(due):
            m = self.monitors[i]
            m.flown_unchecked(float(before[i]), self._prev[:, i].tolist())
            m.update(t, float(p[0, i]), float(p[1, i]), float(p[2, i]))
            self._due[i] = m.next_due
        self._prev = p.copy()

    def sync_monitors(self) -> None:
        """Bring every monitor's path length and last position up to date (before reading their bounds)."""
        for i, m in enumerate(self.monitors):
            if m is not None:
                m.flown_unchecked(float(self._path[i]), self._prev[:, i].tolist())

    # --- sensing ----------------------------------------------------------------------------------------
    def acceleration(self) -> np.ndarray:
        """(3, N) true world acceleration now, as Quadrotor.acceleration (zero resting on the ground)."""
        t = self.t
        d = self.dist
        push = d.push(t)
        if push is None:
            push = np.zeros((6, self.n))
        a = np.stack(rigid_body.acceleration(self.s, d.mass(t), self.consts, d.wind(t), push))  # type: ignore
        rest = self.on_ground & (a[2] >= 0.0)
        return np.where(rest, 0.0, a)

    def _refill(self) -> None:
        # Each vehicle's Generator draws its block as its own Sensors would.
        for i, sen in enumerate(self._sensors):
            self._errors[:, :, i] = sen.next_block()
        self._row = 0

    def measure(self) -> BatchMeasurement:
        """Sensor readings of every vehicle now (one noise draw per vehicle, as Quadrotor.measure)."""
        with np.errstate(invalid="ignore"):
            y = np.stack(readings(self.s, self.acceleration(), self.consts.gravity, self._inv_kt, ARRAY))
        if self._row >= BLOCK:
            self._refill()
        y = y + self._errors[self._row]
        self._row += 1
        yt = y.T
        return BatchMeasurement(
            self.t, yt[:, 0:3], yt[:, 3:6], yt[:, 6:10], yt[:, 10:13], yt[:, 13:16], yt[:, 16:20]
        )

    # --- collisions -------------------------------------------------------------------------------------
    @property
    def min_distance(self) -> np.ndarray:
        """(N,) running min clearance over checked samples (Quadrotor.min_distance); inf without a world."""
        return np.array([math.inf if m is None else m.min_distance for m in self.monitors])

    @property
    def collided(self) -> np.ndarray:
        return np.array([bool(ev) for ev in self.collisions])


class BatchMixer:
    """sim.physics.mixer.Mixer.from_normalized for N vehicles (mixer.allocate on arrays)."""

    def __init__(self, configs: Sequence[SimConfig]) -> None:
        veh = [c.vehicle for c in configs]
        for v in veh:
            if v.arm_length <= 0.0 or v.rotor_thrust_max <= 0.0 or v.yaw_torque_per_thrust <= 0.0:
                raise ValueError(
                    "BatchMixer: arm_length, rotor_thrust_max and yaw_torque_per_thrust must be > 0"
                )
        self.lever = lever(np.array([v.arm_length for v in veh], float))
        self.k_yaw = np.array([v.yaw_torque_per_thrust for v in veh], float)
        self.thrust_max = np.array([v.rotor_thrust_max for v in veh], float)
        self.scales = normalisation_scales(self.lever, self.k_yaw, self.thrust_max)
        self.roll_pitch_scale, self.yaw_scale, self.thrust_scale = self.scales

    def from_normalized(self, torque_norm: np.ndarray, thrust_norm: np.ndarray) -> np.ndarray:
        """(4, N) rotor thrusts from normalised torque (N, 3) in [-1, 1] and thrust (N,) in [0, 1]."""
        tn = np.asarray(torque_norm, float)
        f = np.asarray(thrust_norm, float)
        return self.from_wrench(*normalised_wrench(self.scales, tn[:, 0], tn[:, 1], tn[:, 2], f, ARRAY))

    def from_wrench(
        self, roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray, thrust: np.ndarray
    ) -> np.ndarray:
        return np.stack(allocate(self.lever, self.k_yaw, self.thrust_max, roll, pitch, yaw, thrust, ARRAY))
