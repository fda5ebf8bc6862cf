"""Controller settings: what the companion knows of the vehicle, and the SP-PGC gains.

Everything here is the controller's *nominal* view; the simulator's true plant (sim.params) may differ.
Per-axis quantities accept a scalar or a 3-vector in missions and are stored as 3-tuples here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

Vec3 = tuple[float, float, float]


class ControlMode(str, Enum):
    """How the companion commands the autopilot (spgc_drone.companion.setpoints sends each)."""

    TORQUE = "torque"
    ATTITUDE = "attitude"
    BASELINE = "baseline"


@dataclass(frozen=True)
class NominalVehicle:
    """The controller's model of the vehicle: mass, inertia, mixer geometry and motor time constant."""

    mass: float = 1.5
    inertia: Vec3 = (0.029, 0.029, 0.055)
    arm_length: float = 0.275
    rotor_thrust_max: float = 8.0
    motor_tau: float = 0.03
    yaw_torque_per_thrust: float = 0.016
    thrust_coeff: float = 8.0 / 1000.0**2
    gravity: float = 9.81


@dataclass(frozen=True)
class PositionGains:
    """SP-PGC position loop, eqs. (16)-(22).

    gbar is diagonal here (the drone's 3x3 case) and has units of 1/kg because u is the world-frame thrust
    vector in newtons: the paper's 6.5 belongs to its own unstated units (see README, "Units of gbar").
    ``barrier`` False gives the P = I ablation. ``stiffness_cap`` bounds the barrier's local stiffness so
    it cannot outrun the attitude loop (None: the paper's law, uncapped). K1 >= 0 adds a plain proportional
    term to the stabilising function, z = p_d_dot - P^-1 L1 e1 - K1 e1, which keeps (18) an upper bound of
    V1_dot (the extra term is -e1' P K1 e1 <= 0), so Theorem 1's proof is unchanged (K1 = 0 is the paper).

    ``cap_margin_deg`` (None: use ``P_max`` as given) derives the cap from the loop instead: the largest P at
    which the linearised position loop on the vehicle's inner loop keeps that phase margin
    (spgc_drone.control.loop.loop_cap), recomputed for the controller's vehicle, attitude gains and rate.
    ``barrier_filter_hz`` (None: the measured e1) evaluates the barrier's gain on e1 through a complementary
    filter of that crossover (position below it, the integrated velocity error above), so that measurement
    noise on e1 cannot drive P up while the true error is small; the law still multiplies the measured e1.
    """

    gbar: Vec3 = (1.0 / 1.5, 1.0 / 1.5, 1.0 / 1.5)
    L1: Vec3 = (0.25, 0.25, 0.25)
    L2: Vec3 = (6.0, 6.0, 6.0)
    barrier: bool = True
    K1: Vec3 = (5.75, 5.75, 5.75)
    design_fraction: float = 1.0
    P_max: float | None = 50.0
    jerk_feedforward: bool = True
    accel_filter_hz: float = 25.0
    cap_margin_deg: float | None = None
    barrier_filter_hz: float | None = None


@dataclass(frozen=True)
class AttitudeGains:
    """INDI attitude loop: alpha_des = Kp * 2 q_e,vec - Kd * (omega - omega_ff).

    ``motor_lead_tau`` (None: off) makes INDI actuator-aware: the roll and pitch torque commands go through
    the inverse of the nominal motor model, the lead (1 + motor_tau s) / (1 + motor_lead_tau s), so the PD
    acts on an actuator of time constant motor_lead_tau instead of motor_tau, and higher Kp, Kd keep their
    phase margin when the true motors are slower (spgc_drone.control.loop.quad_inner_loop).
    ``tilt_accel_limit`` (rad/s^2, None: off) bounds the roll/pitch rate demand by the square-root braking
    curve sqrt(2 a |error|), so large tilt errors (a step gust, a shove) do not saturate the torque into a
    limit cycle; below that curve the law is the PD unchanged.
    """

    Kp: Vec3 = (220.0, 220.0, 40.0)
    Kd: Vec3 = (26.0, 26.0, 10.0)
    gyro_filter_hz: float = 25.0
    motor_lead_tau: float | None = None
    tilt_accel_limit: float | None = None


@dataclass(frozen=True)
class ControllerConfig:
    """The whole companion controller: which scheme, its gains and its nominal vehicle."""

    preset: str = "default"
    mode: ControlMode = ControlMode.TORQUE
    vehicle: NominalVehicle = field(default_factory=NominalVehicle)
    position: PositionGains = field(default_factory=PositionGains)
    attitude: AttitudeGains = field(default_factory=AttitudeGains)


def paper_config() -> ControllerConfig:
    """The paper's law as printed (eqs. 16-22): L1 = 0.25, L2 = 8, uncapped barrier, no feed-forward.

    gbar is taken as the paper intends it for this vehicle's units: with u the thrust vector in newtons,
    g = R/m, so gbar = 1/m_nominal (0.667 1/kg for 1.5 kg); the printed 6.5 belongs to the paper's own
    unstated units and loses control here (tests/test_closed_loop.py shows it).
    """
    return ControllerConfig(
        preset="paper",
        position=PositionGains(
            L1=(0.25,) * 3, L2=(8.0,) * 3, K1=(0.0,) * 3, P_max=None, jerk_feedforward=False
        ),
    )


FAST_ATTITUDE = AttitudeGains(Kp=(1200.0, 1200.0, 40.0), Kd=(50.0, 50.0, 10.0), motor_lead_tau=0.01,
                              tilt_accel_limit=60.0)
"""The `fast-loop` preset's inner loop: actuator-aware INDI (motor-inverse lead to 10 ms) under a stiffer PD, with a
tilt-priority braking curve for large tilt errors. Commanded to realised lateral acceleration t90 = 89 ms
without overshoot (the default's Kp 220, Kd 26: 184 ms); the position loop keeps 45 deg of phase margin at
its centre, 47 deg with 60 ms motors (spgc_drone.control.loop). It passes measurement noise on to the tilt
about five times more than the default's loop: see README, "The inner loop"."""


def default_config() -> ControllerConfig:
    """The product's SP-PGC: see README "What is guaranteed, and where it ends" for each number.

    The barrier's cap comes from the loop (30 deg of phase margin at the cap stiffness) and its gain is
    evaluated on the complementary-filtered error (2 Hz), so sensor noise cannot drive it to the cap. On
    this inner loop (INDI Kp 220, Kd 26) the centre of the law already has less than 30 deg, so the derived
    cap is 1: the barrier adds no stiffness and the law flies as P = I.
    """
    return ControllerConfig(preset="default", position=PositionGains(cap_margin_deg=30.0, barrier_filter_hz=2.0))


def ablation_config() -> ControllerConfig:
    """The default controller with the barrier switched off (P = I): the ablation."""
    return ControllerConfig(preset="no-barrier", position=PositionGains(barrier=False))


def fast_config() -> ControllerConfig:
    """The default's law on the fast inner loop (FAST_ATTITUDE); its loop-derived cap is 44.8 at 1 kHz."""
    return ControllerConfig(preset="fast-loop", attitude=FAST_ATTITUDE,
                            position=PositionGains(cap_margin_deg=30.0, barrier_filter_hz=2.0))


def attitude_mode_config() -> ControllerConfig:
    """SP-PGC for autopilots that run their own attitude loop (SET_ATTITUDE_TARGET, PX4 1.14+).

    PX4's attitude P and rate PID respond several times slower than the companion's INDI loop and ignore the
    roll/pitch rate feed-forward, so the position loop's stiffness must stay well under that bandwidth: the
    paper's L1 = 0.25, L2 = 8 (stiffness 1 + L1 L2 = 3 s^-2, damping 8.25 s^-1) with the capped barrier,
    instead of the torque-mode default's 35.5 s^-2, which oscillates against PX4's loop.
    """
    return ControllerConfig(preset="attitude", mode=ControlMode.ATTITUDE,
                            position=PositionGains(K1=(0.0,) * 3, L2=(8.0,) * 3))


PRESETS = {"default": default_config, "paper": paper_config, "no-barrier": ablation_config,
           "attitude": attitude_mode_config, "fast-loop": fast_config}


def controller_preset(name: str) -> ControllerConfig:
    """A named controller configuration ("default" or "paper")."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ValueError(f"unknown controller preset {name!r}; expected one of {sorted(PRESETS)}") from None
