"""The autopilot's vehicle logic without sockets: arming, modes and their flight tasks, failsafes, physics step.

The protocol modules (commands, params, mission, offboard, telemetry) act on an ``Autopilot``; the server
loop feeds it messages and calls ``step()`` once per physics step. Everything here runs on sim time.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from sim.autopilot import geofence
from sim.autopilot.failure import Failures
from sim.autopilot.geo import EARTH_RADIUS, GeoOrigin  # noqa: F401 - re-exported: GeoOrigin is part of AutopilotConfig
from sim.autopilot.heartbeat_modes import FlightMode, LandedState
from sim.autopilot.manual import ManualInput, ManualTask
from sim.autopilot.mission import MissionStore, NavContext
from sim.autopilot.offboard import OffboardState
from sim.autopilot.orbit import Orbit
from sim.autopilot.params import ParamStore
from sim.autopilot.px4_control import (
    ActuatorSetpoint,
    PX4Cascade,
    PX4Gains,
    Setpoint,
    TrajectorySetpoint,
    yaw_of,
)
from sim.autopilot.tuning import DEGREE_FIELDS, GAIN_NAMES, gains_from_params
from sim.params import SimConfig
from sim.physics.mixer import Mixer
from sim.physics.quadrotor import Quadrotor
from sim.physics.wind import Wind

MANUAL_MODES = (FlightMode.MANUAL, FlightMode.ALTCTL, FlightMode.POSCTL, FlightMode.STABILIZED)
# Modes PX4 will not arm in (mode requirement prevent_arming) and Takeoff: left on disarm.
PREVENTS_ARMING = (FlightMode.LAND, FlightMode.RTL, FlightMode.ORBIT, FlightMode.TAKEOFF)
IN_AIR_STATES = (LandedState.IN_AIR, LandedState.TAKEOFF, LandedState.LANDING)
POSITION_LOOP_HZ = 100.0  # PX4 runs mc_pos_control at the estimator rate; 100 Hz here, rate loop every step


class Severity(int, Enum):
    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6


@dataclass(frozen=True)
class AutopilotConfig:
    sysid: int = 1
    origin: GeoOrigin = field(default_factory=GeoOrigin)
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_yaw: float = 0.0
    gains: PX4Gains = field(default_factory=PX4Gains)


class RtlPhase(Enum):
    """PX4's RTL (RTL_TYPE 0): climb to RTL_RETURN_ALT, return, descend to RTL_DESCEND_ALT at the auto descent
    speed, hover RTL_LAND_DELAY, land (slowing to MPC_LAND_SPEED below MPC_LAND_ALT1 / _ALT2)."""

    CLIMB = 1
    RETURN = 2
    LAND = 3
    DESCEND = 4
    LOITER = 5


@dataclass
class Event:
    t: float
    severity: Severity
    text: str


class Autopilot:
    """One PX4-like vehicle: physics plus the emulated flight stack."""

    def __init__(
        self,
        sim_config: SimConfig,
        config: AutopilotConfig | None = None,
        world: object | None = None,
        params: ParamStore | None = None,
    ) -> None:
        self.config = config or AutopilotConfig()
        self.sim_config = sim_config
        self.params = params or ParamStore()
        self.world = world
        self.quad = Quadrotor(
            sim_config, start=self.config.start, yaw=self.config.start_yaw, world=world, on_ground=True
        )
        self.dt = self.quad.dt
        veh = sim_config.vehicle
        self.mixer = Mixer(veh)
        hover = veh.mass * veh.gravity / (4.0 * veh.rotor_thrust_max)
        self.params.set("MPC_THR_HOVER", hover)
        self.params.set("MAV_SYS_ID", self.config.sysid)
        if self.config.gains != PX4Gains():
            # Gains given in code become the parameters' values, so a client reads what is flown.
            for name in GAIN_NAMES & set(self.params.names):
                v = getattr(self.config.gains, name)
                self.params.set(name, math.degrees(v) if name in DEGREE_FIELDS else v)
        self.cascade = PX4Cascade(gains_from_params(self.params), self.mixer, hover)
        self.offboard = OffboardState()
        self.mission = MissionStore()
        self.armed = False
        self.terminated = False
        self.mode = FlightMode.HOLD
        self.failsafe = False
        self.rotor_cmd: np.ndarray | tuple[float, ...] = np.zeros(4)  # N per rotor, PX4 order
        self.meas = self.quad.measure()
        self.home = self.quad.state.p.copy()
        self.home_yaw = self.config.start_yaw
        self.home_changed = True
        self.events: deque[Event] = deque(maxlen=256)
        self.landed_state = LandedState.ON_GROUND
        self._on_ground_since = 0.0
        self._landed_since: float | None = 0.0
        self._armed_t = 0.0
        self._has_flown = False
        self._hold_target: np.ndarray | None = None
        self._hold_yaw = self.config.start_yaw
        self._rtl_phase = RtlPhase.CLIMB
        self._cruise = self.params.get("MPC_XY_CRUISE")
        self._pos_every = max(1, int(round(1.0 / (POSITION_LOOP_HZ * self.dt))))
        self._att_sp = None
        self._step_count = 0
        self._collisions_seen = 0
        self.battery_remaining = 1.0
        self.geofence = geofence.GeofenceMonitor()
        self.failures = Failures()
        self.manual = ManualInput()
        self._manual_task = ManualTask()
        self.orbit: Orbit | None = None
        self._paused_mode: FlightMode | None = None
        self._mode_after_disarm = self.mode
        self._mission_done = False
        self._rtl_dest = self.home.copy()
        self._rtl_loiter_until = math.inf
        self._gcs_seen_t: float | None = None
        self._dl_lost = False
        self.motor_test: tuple[int, float, float] | None = None  # (motor index, thrust fraction, until t)
        self.actuator_set: list[float] = [0.0] * 6
        self.params.on_change.append(self._param_changed)

    def _param_changed(self, name: str, value: float) -> None:
        if name in GAIN_NAMES:
            self.cascade.set_gains(gains_from_params(self.params, self.cascade.gains))
        elif name == "MPC_THR_HOVER":
            self.cascade.hover_thrust = float(value)
        if name in ("SIM_WIND_N", "SIM_WIND_E", "SIM_WIND_D"):
            # Steady wind is live; gusts from the mission stay as they were.
            g = self.params.get
            self.quad.wind = Wind(
                (g("SIM_WIND_N"), g("SIM_WIND_E"), g("SIM_WIND_D")), self.sim_config.disturbances.gusts
            )

    # -- helpers ---------------------------------------------------------------------------------------------

    @property
    def t(self) -> float:
        return self.quad.t

    @property
    def state(self):  # noqa: ANN201 - QuadState
        return self.quad.state

    def event(self, severity: Severity, text: str) -> None:
        self.events.append(Event(self.t, severity, text))

    def attitude(self) -> np.ndarray:
        """The measured attitude (w, x, y, z) now."""
        return self.meas.q

    def global_to_local(self, lat: float, lon: float, alt: float, ref: str) -> np.ndarray:
        """NED position of a geodetic point; alt is AMSL (ref "amsl") or above home (ref "home")."""
        p = self.config.origin.to_local(lat, lon, 0.0)
        p[2] = self.home[2] - alt if ref == "home" else self.config.origin.alt_m - alt
        return p

    @property
    def hold_yaw(self) -> float:
        """The heading the auto modes hold (set on a mode change, by DO_REPOSITION or a mission item)."""
        return self._hold_yaw

    def set_cruise(self, speed: float) -> None:
        """Horizontal cruise speed of the auto modes until the next mode change (DO_CHANGE_SPEED), m/s."""
        self._cruise = speed

    def in_air(self) -> bool:
        return self.landed_state in IN_AIR_STATES

    # -- arming and modes ------------------------------------------------------------------------------------

    def arm(self) -> tuple[bool, str]:
        """PX4 pre-arm checks that matter here; returns (ok, reason)."""
        if self.armed:
            return True, "already armed"
        if self.terminated:
            return False, "flight termination active"
        if self.mode in (FlightMode.LAND, FlightMode.RTL):
            return False, f"arming denied in {self.mode.name}"
        if self.mode in MANUAL_MODES and not self.manual_ok():
            return False, f"arming denied: {self.mode.name} needs manual control (no RC or MANUAL_CONTROL)"
        if self.mode is FlightMode.ORBIT:
            return False, "arming denied in ORBIT"
        if self.params.get("GF_ACTION") != geofence.GfAction.NONE and self.geofence.violation(self, self.meas.p):
            return False, "arming denied: vehicle outside geofence"
        if self.mode is FlightMode.OFFBOARD and not self.offboard.fresh(self.t, self.params.get("COM_OF_LOSS_T")):
            return False, "arming denied: no offboard setpoints"
        if self.mode is FlightMode.MISSION and not self.mission.items:
            return False, "arming denied: no valid mission"
        self.armed = True
        self._armed_t = self.t
        self._has_flown = False
        self.cascade.reset()
        self.motor_test = None
        self.battery_remaining = max(self.battery_remaining, 0.0)
        self.event(Severity.INFO, "Armed by external command")
        self._enter_mode(self.mode)
        return True, ""

    def disarm(self, force: bool, reason: str = "external command") -> tuple[bool, str]:
        if not self.armed:
            return True, "already disarmed"
        if self.in_air() and not force:
            return False, "disarming denied: not landed"
        self.armed = False
        self.rotor_cmd = np.zeros(4)
        self.event(Severity.INFO, f"Disarmed by {reason}")
        if self.mode in PREVENTS_ARMING:
            # PX4's UserModeIntention::onDisarm: back to the last user mode that does not prevent arming.
            self._enter_mode(self._mode_after_disarm)
        return True, ""

    def terminate(self) -> None:
        self.terminated = True
        self.armed = False
        self.rotor_cmd = np.zeros(4)
        self.event(Severity.EMERGENCY, "Flight termination active")

    def manual_ok(self) -> bool:
        """Stick input is available: MANUAL_CONTROL is accepted and fresh (PX4's manual_control_setpoint valid)."""
        if int(self.params.get("COM_RC_IN_MODE")) in (0, 4):
            return False
        return self.manual.fresh(self.t, self.params.get("COM_RC_LOSS_T"))

    def set_mode(self, mode: FlightMode) -> tuple[bool, str]:
        if mode is FlightMode.ORBIT:
            return False, "Orbit is entered with DO_ORBIT"
        if mode in MANUAL_MODES:
            if self.armed and not self.manual_ok():
                return False, f"{mode.name} needs manual control (no RC or MANUAL_CONTROL)"
            if mode in (FlightMode.MANUAL, FlightMode.STABILIZED) and self.armed:
                return False, f"{mode.name} is not flown by this autopilot (use POSCTL or ALTCTL)"
        if mode is FlightMode.OFFBOARD and self.armed:
            if not self.offboard.fresh(self.t, self.params.get("COM_OF_LOSS_T")):
                return False, "offboard rejected: no recent setpoints"
        if mode is FlightMode.MISSION and not self.mission.items and self.armed:
            return False, "mission rejected: no mission uploaded"
        if mode is FlightMode.MISSION and self.mission.items:
            why = self.mission_infeasible()
            if why:
                return False, why
        self._enter_mode(mode)
        if mode not in PREVENTS_ARMING:
            self._mode_after_disarm = mode
        return True, ""

    def mission_infeasible(self) -> str:
        """PX4's mission feasibility check for what is emulated: every waypoint inside the geofence."""
        for seq, target in self.mission.positions(self.config.origin, self.home):
            why = self.geofence.violation(self, target) if self.geofence.fence.areas else ""
            if why == "outside the fence":
                return f"mission rejected: geofence violation for waypoint {seq + 1}"
        return ""

    def _enter_mode(self, mode: FlightMode) -> None:
        if mode is not self.mode:
            self.event(Severity.INFO, f"Mode {mode.name}")
            if mode is not FlightMode.ORBIT:
                self.orbit = None
        self.mode = mode
        p = self.quad.state.p
        self._hold_yaw = yaw_of(self.quad.state.q)
        self._cruise = self.params.get("MPC_XY_CRUISE")
        if mode is FlightMode.HOLD:
            self._hold_target = p.copy()
        elif mode is FlightMode.TAKEOFF:
            self._hold_target = np.array([p[0], p[1], self.home[2] - self.params.get("MIS_TAKEOFF_ALT")])
        elif mode is FlightMode.LAND:
            self._hold_target = p.copy()
        elif mode is FlightMode.RTL:
            self._rtl_phase = RtlPhase.CLIMB
            self._hold_target = None
            self._rtl_dest = self._rtl_destination(p)
        elif mode is FlightMode.MISSION:
            self._mission_done = False
            self.mission.start()
        elif mode in (FlightMode.POSCTL, FlightMode.ALTCTL):
            self._manual_task.reset(p, self._hold_yaw)

    def takeoff(self, altitude_amsl: float = math.nan, lat: float = math.nan, lon: float = math.nan) -> None:
        """Takeoff mode; in the air PX4 climbs to the takeoff altitude, or stays if already higher."""
        self._enter_mode(FlightMode.TAKEOFF)
        assert self._hold_target is not None
        if math.isfinite(altitude_amsl):
            self._hold_target[2] = self.config.origin.to_local(
                self.config.origin.lat_deg, self.config.origin.lon_deg, altitude_amsl
            )[2]
        if math.isfinite(lat) and math.isfinite(lon):
            tgt = self.config.origin.to_local(lat, lon, 0.0)
            self._hold_target[:2] = tgt[:2]
        if self.in_air() and self.quad.state.p[2] < self._hold_target[2]:
            self.event(Severity.INFO, "Already higher than takeoff altitude")
            self._hold_target[2] = float(self.quad.state.p[2])

    def start_orbit(self, orbit: Orbit) -> None:
        self._enter_mode(FlightMode.ORBIT)
        self.orbit = orbit

    def pause(self) -> tuple[bool, str]:
        """DO_PAUSE_CONTINUE 0: hold where it is, remembering the auto mode to continue."""
        if not (self.armed and self.in_air()):
            return False, "pause: not flying"
        if self.mode is not FlightMode.HOLD:
            self._paused_mode = self.mode
        self._enter_mode(FlightMode.HOLD)
        return True, ""

    def resume(self) -> tuple[bool, str]:
        """DO_PAUSE_CONTINUE 1: back to the paused mode (a mission continues at its current item)."""
        mode = self._paused_mode
        if mode is None:
            if not self.mission.items or self.mission.finished:
                return False, "continue: nothing was paused"
            mode = FlightMode.MISSION
        self._paused_mode = None
        if mode is FlightMode.MISSION:
            self.mode = FlightMode.MISSION
            self.event(Severity.INFO, "Mode MISSION")
            self.mission.resume()
            return True, ""
        return self.set_mode(mode)

    def _rtl_destination(self, p: np.ndarray) -> np.ndarray:
        """RTL_TYPE 0: the closest of home and the rally points (horizontal distance)."""
        best = self.home.copy()
        for rally in self.mission.rally_points(self.config.origin, self.home):
            if float(np.hypot(*(rally[:2] - p[:2]))) < float(np.hypot(*(best[:2] - p[:2]))):
                best = rally
        return best

    def gcs_heartbeat(self) -> None:
        self._gcs_seen_t = self.t
        if self._dl_lost:
            self._dl_lost = False
            self.event(Severity.INFO, "Data link regained")

    def reposition(self, target: np.ndarray, yaw: float, speed: float) -> None:
        """DO_REPOSITION: fly to target (NaN components keep the current value) in Hold."""
        self._enter_mode(FlightMode.HOLD)
        p = self.quad.state.p
        self._hold_target = np.where(np.isfinite(target), target, p)
        if math.isfinite(yaw):
            self._hold_yaw = yaw
        if math.isfinite(speed) and speed > 0:
            self._cruise = speed

    def offboard_fallback(self) -> None:
        """COM_OBL_RC_ACT after offboard loss; 0-2 (Position/Altitude/Manual) become Hold without RC."""
        action = int(self.params.get("COM_OBL_RC_ACT"))
        self.event(Severity.CRITICAL, "Failsafe: offboard control lost")
        if action == 3:
            self._enter_mode(FlightMode.RTL)
        elif action == 4:
            self._enter_mode(FlightMode.LAND)
        elif action == 6:
            self.terminate()
        elif action == 7:
            self.disarm(force=True, reason="offboard loss failsafe")
            self._enter_mode(FlightMode.HOLD)
        else:
            self._enter_mode(FlightMode.HOLD)

    # -- flight tasks ----------------------------------------------------------------------------------------

    def _limits(self, xy: float, up: float, down: float) -> None:
        self.cascade.set_velocity_limits(xy, up, down)

    def _auto_setpoint(self) -> TrajectorySetpoint:
        """The trajectory setpoint of the current auto mode (a simplified FlightTaskAuto / navigator)."""
        p = self.quad.state.p
        up, down = self.params.get("MPC_Z_V_AUTO_UP"), self.params.get("MPC_Z_V_AUTO_DN")
        mode = self.mode
        if mode is FlightMode.TAKEOFF:
            assert self._hold_target is not None
            self._limits(self._cruise, self.params.get("MPC_TKO_SPEED"), down)
            if abs(p[2] - self._hold_target[2]) < 0.2 and self.in_air():
                target = self._hold_target
                self.event(Severity.INFO, "Takeoff complete")
                self._enter_mode(FlightMode.HOLD)
                self._hold_target = target
            return TrajectorySetpoint(position=tuple(self._hold_target), yaw=self._hold_yaw)
        if mode is FlightMode.LAND or (mode is FlightMode.RTL and self._rtl_phase is RtlPhase.LAND):
            assert self._hold_target is not None
            speed = self.land_speed(p)
            self._limits(self._cruise, up, speed)
            if not self.position_valid():
                # Descend: no horizontal position, keep level (PX4's Descend reports as AUTO.LAND).
                return TrajectorySetpoint(
                    velocity=(math.nan, math.nan, speed), acceleration=(0.0, 0.0, math.nan), yaw=self._hold_yaw
                )
            return TrajectorySetpoint(
                position=(self._hold_target[0], self._hold_target[1], math.nan),
                velocity=(math.nan, math.nan, speed),
                yaw=self._hold_yaw,
            )
        if mode is FlightMode.RTL:
            return self._rtl_setpoint(p, up, down)
        if mode is FlightMode.MISSION:
            self._limits(self._cruise, up, down)
            sp = self._mission_setpoint(p, up, down) if not self._mission_done else None
            if sp is not None:
                return sp
            if not self._mission_done:
                # PX4 stays in Mission mode and loiters where the mission ended.
                self._mission_done = True
                last = self.mission.last_target
                self._hold_target = last.copy() if last is not None and self.in_air() else p.copy()
                self.event(Severity.INFO, "Mission finished, loitering")
        if self._hold_target is None:
            self._hold_target = p.copy()
        self._limits(self._cruise, up, down)
        on_ground_hold = self.mode in (FlightMode.HOLD, FlightMode.MISSION)
        if not self.in_air() and on_ground_hold and self._hold_target[2] >= self.home[2] - 0.3:
            # Hold on the ground: stay down (PX4 keeps idle thrust until a takeoff).
            return TrajectorySetpoint(velocity=(0.0, 0.0, self.params.get("MPC_LAND_SPEED")), yaw=self._hold_yaw)
        return TrajectorySetpoint(position=tuple(self._hold_target), yaw=self._hold_yaw)

    def _mission_setpoint(self, p: np.ndarray, up: float, down: float) -> TrajectorySetpoint | None:
        """Ask the navigator what the current item wants and apply it; None when the mission has ended."""
        want = self.mission.setpoint(self._nav_context(p))
        if want.home is not None:
            self.home = want.home
            self.home_changed = True
        if want.cruise is not None:
            self._cruise = want.cruise
        if want.mode is FlightMode.RTL:
            self._enter_mode(FlightMode.RTL)
            return self._rtl_setpoint(p, up, down)
        if want.mode is not None:
            self._enter_mode(want.mode)
            return self._auto_setpoint()
        return want.setpoint

    def _nav_context(self, p: np.ndarray) -> NavContext:
        return NavContext(t=self.t, p=p, home=self.home, origin=self.config.origin, hold_yaw=self._hold_yaw,
                          in_air=self.in_air(), has_flown=self._has_flown, param=self.params.get)

    def land_speed(self, p: np.ndarray) -> float:
        """PX4's landing descent: MPC_Z_V_AUTO_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below MPC_LAND_ALT2."""
        g = self.params.get
        h = self.home[2] - p[2]
        fast, slow = g("MPC_Z_V_AUTO_DN"), g("MPC_LAND_SPEED")
        alt1, alt2 = g("MPC_LAND_ALT1"), g("MPC_LAND_ALT2")
        if h <= alt2 or alt1 <= alt2:
            return slow
        if h >= alt1:
            return max(fast, slow)
        return slow + (max(fast, slow) - slow) * (h - alt2) / (alt1 - alt2)

    def _rtl_setpoint(self, p: np.ndarray, up: float, down: float) -> TrajectorySetpoint:
        self._limits(self._cruise, up, down)
        dest = self._rtl_dest
        if self._rtl_phase is RtlPhase.CLIMB:
            if self._hold_target is None:
                # Climb to RTL_RETURN_ALT above home unless already higher (NED: more negative z).
                self._hold_target = np.array([p[0], p[1], min(self.home[2] - self.params.get("RTL_RETURN_ALT"), p[2])])
            if abs(p[2] - self._hold_target[2]) < 0.3:
                self._rtl_phase = RtlPhase.RETURN
                self._hold_target = np.array([dest[0], dest[1], self._hold_target[2]])
        elif self._rtl_phase is RtlPhase.RETURN:
            if float(np.hypot(*(p[:2] - dest[:2]))) < 0.5:
                self._rtl_phase = RtlPhase.DESCEND
                z = max(float(p[2]), float(dest[2]) - self.params.get("RTL_DESCEND_ALT"))
                self._hold_target = np.array([dest[0], dest[1], z])
        elif self._rtl_phase is RtlPhase.DESCEND:
            if abs(p[2] - self._hold_target[2]) < 0.3:
                self._rtl_phase = RtlPhase.LOITER
                delay = self.params.get("RTL_LAND_DELAY")
                self._rtl_loiter_until = math.inf if delay < 0 else self.t + delay
        if self._rtl_phase is RtlPhase.LOITER and self.t >= self._rtl_loiter_until:
            self._rtl_phase = RtlPhase.LAND
            self._hold_target = np.array([dest[0], dest[1], p[2]])
            return self._auto_setpoint()
        return TrajectorySetpoint(position=tuple(self._hold_target), yaw=self._hold_yaw)

    # -- the step --------------------------------------------------------------------------------------------

    def position_valid(self) -> bool:
        return not self.failures.gps_off

    def _setpoint(self) -> Setpoint | None:
        if self.motor_test is not None:
            return None
        if self.mode is FlightMode.OFFBOARD:  # first: the mode of every lockstep step
            sp = self.offboard.setpoint
            if isinstance(sp, TrajectorySetpoint):
                g = self.params
                self._limits(g.get("MPC_XY_VEL_MAX"), g.get("MPC_Z_VEL_MAX_UP"), g.get("MPC_Z_VEL_MAX_DN"))
            return sp
        if self.mode is FlightMode.ORBIT and self.orbit is not None:
            g = self.params.get
            self._limits(g("MPC_XY_VEL_MAX"), g("MPC_Z_V_AUTO_UP"), g("MPC_Z_V_AUTO_DN"))
            return self.orbit.setpoint(self.meas.p, self.dt)
        if self.mode in (FlightMode.POSCTL, FlightMode.ALTCTL) and self.manual_ok():
            g = self.params
            self._limits(g.get("MPC_VEL_MANUAL"), g.get("MPC_Z_VEL_MAX_UP"), g.get("MPC_Z_VEL_MAX_DN"))
            return self._manual_task.setpoint(
                self.manual, g, self.meas.p, self.dt * self._pos_every, self.mode is FlightMode.POSCTL
            )
        if self.mode.is_auto:
            return self._auto_setpoint()
        return TrajectorySetpoint(position=tuple(self.quad.state.p), yaw=self._hold_yaw)  # no RC: hold

    def _control(self) -> None:
        if not self.armed:
            self.rotor_cmd = np.zeros(4)
            return
        sp = self._setpoint()
        if sp is None:
            self.rotor_cmd = self.mixer.from_normalized((0.0, 0.0, 0.0), 0.0)
            return
        if type(sp) is ActuatorSetpoint:
            # Straight to the mixer (validated in range on receipt); the cascade is bypassed, as in PX4 <= 1.13.
            (r, p, y), thrust = sp
            self.rotor_cmd = self.mixer.from_normalized_scalar(r, p, y, thrust)
            return
        self.cascade.landed = not self.in_air()
        state = self.meas_state()
        if isinstance(sp, TrajectorySetpoint):
            if self._att_sp is None or self._step_count % self._pos_every == 0:
                self._att_sp = self.cascade.position_velocity(state, sp, self.dt * self._pos_every)
            sp = self._att_sp
        else:
            self._att_sp = None
        self.rotor_cmd = self.cascade.update(state, sp, self.dt)

    def meas_state(self) -> _MeasState:
        m = self.meas
        return _MeasState(m.p, m.v, m.q, m.gyro)

    def step(self) -> None:
        """One physics step: control from the latest setpoint and measurement, physics, then bookkeeping."""
        self._control()
        if self.motor_test is not None:
            self._motor_test_output()
        quad, failures = self.quad, self.failures
        quad.step(failures.apply_rotors(self.rotor_cmd) if failures.motors_off else self.rotor_cmd)
        self._step_count += 1
        meas = quad.measure()
        self.meas = failures.apply_sensors(meas) if failures.any else meas
        self._land_detector()
        self._failsafes()
        if self.mission.fence_changed:
            self.mission.fence_changed = False
            self.geofence.fence = geofence.build_fence(self.config.origin, self.mission.lists[1])
        breach = self.geofence.update(self)
        if breach:
            self._geofence_action(breach)
        self._px4_failsafes()
        if self._collisions_seen < len(self.quad.collisions):
            self._check_collisions()
        if self.armed:
            drain = self.params.get("SIM_BAT_DRAIN")
            self.battery_remaining = max(0.0, self.battery_remaining - drain / 100.0 / 60.0 * self.dt)

    def _land_detector(self) -> None:
        quad = self.quad
        t = quad.t
        on_ground = quad.on_ground
        if on_ground:
            if self._landed_since is None:
                self._landed_since = t
            landed = t - self._landed_since >= 0.3 or not self._has_flown
        else:
            self._landed_since = None
            landed = False
        if not landed and not on_ground:
            self._has_flown = True
        if landed:
            new = LandedState.ON_GROUND
        elif self.mode is FlightMode.TAKEOFF:
            new = LandedState.TAKEOFF
        elif self.mode is FlightMode.LAND or (self.mode is FlightMode.RTL and self._rtl_phase is RtlPhase.LAND):
            new = LandedState.LANDING
        else:
            new = LandedState.IN_AIR
        if landed and self.landed_state is not LandedState.ON_GROUND and self._has_flown:
            self.event(Severity.INFO, "Landing detected")
        self.landed_state = new

    def _failsafes(self) -> None:
        t = self.quad.t
        if self.armed and self.mode is FlightMode.OFFBOARD:
            if not self.offboard.fresh(t, self.params.get("COM_OF_LOSS_T")):
                self.offboard_fallback()
        if self.armed and self.landed_state is LandedState.ON_GROUND and self._landed_since is not None:
            if self._has_flown:
                delay = self.params.get("COM_DISARM_LAND")
                if delay >= 0 and t - self._landed_since >= max(delay, 0.0) + 0.3:
                    self.disarm(force=True, reason="auto disarm on land")
                    self._has_flown = False
            else:
                delay = self.params.get("COM_DISARM_PRFLT")
                if delay > 0 and t - self._armed_t >= delay:
                    self.disarm(force=True, reason="auto disarm: no takeoff")

    def _geofence_action(self, why: str) -> None:
        """GF_ACTION on a breach's rising edge: 0 none, 1 warning, 2 Hold, 3 Return, 4 terminate, 5 Land."""
        action = int(self.params.get("GF_ACTION"))
        if action == geofence.GfAction.NONE:
            return
        name = geofence.ACTION_NAMES.get(action, "warning")
        self.event(Severity.CRITICAL, f"Geofence violated: {why}, action: {name}")
        if action == geofence.GfAction.HOLD:
            self._enter_mode(FlightMode.HOLD)
        elif action == geofence.GfAction.RETURN:
            self._enter_mode(FlightMode.RTL)
        elif action == geofence.GfAction.TERMINATE:
            self.terminate()
        elif action == geofence.GfAction.LAND:
            self._enter_mode(FlightMode.LAND)

    def _motor_test_output(self) -> None:
        motor, thrust, until = self.motor_test  # type: ignore[misc]
        if self.t >= until or self.armed:
            self.motor_test = None
            return
        cmd = np.zeros(4)
        cmd[motor] = thrust * self.sim_config.vehicle.rotor_thrust_max
        self.rotor_cmd = cmd

    def _px4_failsafes(self) -> None:
        """GPS loss (Descend), manual-control loss (NAV_RCL_ACT), GCS link loss (NAV_DLL_ACT), as PX4's failsafes."""
        if not self.armed or self._step_count % 10:
            return  # PX4's commander evaluates failsafes at ~100 Hz, not every physics step
        needs_position = self.mode.is_auto or self.mode in (FlightMode.POSCTL, FlightMode.ORBIT)
        if not self.position_valid() and needs_position and self.mode is not FlightMode.LAND and self.in_air():
            self.event(Severity.CRITICAL, "Failsafe: no global position, descending")
            self._enter_mode(FlightMode.LAND)
        if self.mode in MANUAL_MODES and not self.manual_ok():
            self.event(Severity.CRITICAL, "Failsafe: manual control lost")
            self._run_action(int(self.params.get("NAV_RCL_ACT")), FlightMode.HOLD)
        t_dl = self._gcs_seen_t
        if t_dl is not None and not self._dl_lost and self.t - t_dl > self.params.get("COM_DL_LOSS_T"):
            self._dl_lost = True
            action = int(self.params.get("NAV_DLL_ACT"))
            self.event(Severity.CRITICAL, "Failsafe: no connection to ground control station")
            if action != 0 and self.in_air():
                self._run_action(action, None)

    def _run_action(self, action: int, default: FlightMode | None) -> None:
        """PX4's link-loss actions: 1 Hold, 2 Return, 3 Land, 5 terminate, 6 disarm (0 / others: default)."""
        if action == 1:
            self._enter_mode(FlightMode.HOLD)
        elif action == 2:
            self._enter_mode(FlightMode.RTL)
        elif action == 3:
            self._enter_mode(FlightMode.LAND)
        elif action == 5:
            self.terminate()
        elif action == 6:
            self.disarm(force=True, reason="link loss failsafe")
        elif default is not None:
            self._enter_mode(default)

    def _check_collisions(self) -> None:
        events = self.quad.collisions
        while self._collisions_seen < len(events):
            ev = events[self._collisions_seen]
            self._collisions_seen += 1
            self.event(
                Severity.CRITICAL,
                f"COLLISION at t={ev.t:.3f} s p=({ev.p[0]:.2f}, {ev.p[1]:.2f}, "
                f"{ev.p[2]:.2f}) clearance {ev.distance:.3f} m",
            )


@dataclass
class _MeasState:
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    w: np.ndarray
