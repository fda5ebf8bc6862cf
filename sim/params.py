"""Parameters of the simulated plant: the vehicle, its disturbances and its sensors.

These are the *true* plant settings the simulator uses. The controller never reads them; it gets its own
nominal model from the mission's ``controller`` section. Plain frozen dataclasses so the mission loader can
validate YAML against their fields and types, and so a run is reproducible from them.

Default vehicle: a 550 mm class quadrotor (X frame), sized like a DJI F550 / Holybro S500 build:
- mass 1.5 kg, inertia diag(0.029, 0.029, 0.055) kg m^2 (S500-class CAD figures, as used in PX4 SITL's iris
  models scaled to 1.5 kg);
- arm length 0.275 m (550 mm motor-to-motor diagonal), vehicle radius d_q = 0.27 m (the paper's value);
- four rotors of 0-8 N each (T/W = 2.2, typical of 10" props on 2216 motors), first-order motor lag 30 ms;
- rotor drag torque 0.016 N m per N of thrust (10" props), linear body drag 0.3 N per m/s of air speed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class QuadParams:
    """Rigid body, rotors and drag of the simulated quadrotor (true plant)."""

    mass: float = 1.5
    inertia: Vec3 = (0.029, 0.029, 0.055)
    arm_length: float = 0.275
    radius: float = 0.27
    rotor_thrust_max: float = 8.0
    motor_tau: float = 0.03
    yaw_torque_per_thrust: float = 0.016
    drag_coeff: float = 0.3
    gravity: float = 9.81
    # Thrust per rotor speed squared (N s^2 / rad^2); only used to report rotor speeds like an ESC would.
    thrust_coeff: float = 8.0 / 1000.0**2


@dataclass(frozen=True)
class Gust:
    """A wind gust added to the steady wind, switched on at t_start and staying on (MIL-F-8785C discrete gust).

    Shapes: ``step`` (full at once), ``one_minus_cos`` (builds up over ``duration``), ``ramp`` (linear over
    ``duration``: a bounded rate of change, for mapping the one-step-backward guarantee).
    """

    t_start: float = 8.0
    velocity: Vec3 = (2.0, 0.0, 0.0)
    shape: str = "step"
    duration: float = 1.0


@dataclass(frozen=True)
class Push:
    """An external force (N, world NED) and torque (N m, body FRD) applied over [t_start, t_start + duration)."""

    t_start: float = 5.0
    duration: float = 0.3
    force: Vec3 = (0.0, 0.0, 0.0)
    torque: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Payload:
    """A point mass attached at the centre of mass at time t_attach (inertia unchanged)."""

    mass: float = 0.3
    t_attach: float = 5.0


@dataclass(frozen=True)
class Disturbances:
    """What the world and the hidden plant changes do to the vehicle; the controller sees none of it."""

    wind: Vec3 = (0.0, 0.0, 0.0)
    gusts: tuple[Gust, ...] = ()
    pushes: tuple[Push, ...] = ()
    payload: Payload | None = None
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    motor_efficiency: float = 1.0
    motor_tau: float | None = None


@dataclass(frozen=True)
class SensorNoise:
    """1-sigma white noise and constant biases of the sensors, per sample."""

    accel: float = 0.0
    gyro: float = 0.0
    position: float = 0.0
    velocity: float = 0.0
    accel_bias: Vec3 = (0.0, 0.0, 0.0)
    gyro_bias: Vec3 = (0.0, 0.0, 0.0)
    position_bias: Vec3 = (0.0, 0.0, 0.0)
    velocity_bias: Vec3 = (0.0, 0.0, 0.0)
    rotor_speed: float = 0.0


@dataclass(frozen=True)
class SimConfig:
    """Everything the simulator needs to build a plant: vehicle, disturbances, sensors, rate, seed."""

    vehicle: QuadParams = field(default_factory=QuadParams)
    disturbances: Disturbances = field(default_factory=Disturbances)
    sensors: SensorNoise = field(default_factory=SensorNoise)
    rate_hz: float = 1000.0
    seed: int = 0
