"""The mission state machine: connect, arm, take off, offboard, capture, track the plan, hold, land, disarm.

One setpoint goes out for every complete measurement that comes in, and only then: in lockstep that is what
advances the simulator, and it means no command is ever computed from stale data. Telemetry that stops for
``telemetry_timeout`` wall seconds ends the flight without another command (the autopilot's offboard-loss
failsafe takes over), and the run exits non-zero.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from spgc_drone.companion import setpoints
from spgc_drone.companion.link import MavlinkLink, mavlink
from spgc_drone.companion.telemetry import TelemetryAssembler, is_finite_measurement
from spgc_drone.companion.timeline import SampledTimeline, Timeline
from spgc_drone.control.quad import Reference, SPGCQuadController, VehicleMeasurement
from spgc_drone.log import events as ev

PX4_CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


class Phase(Enum):
    CONNECT = "connect"
    PREFLIGHT = "preflight"
    ARMING = "arming"
    TAKEOFF = "takeoff"
    OFFBOARD_SWITCH = "offboard switch"
    CAPTURE = "capture"
    TRACK = "track"
    HOLD = "hold"
    LAND = "land"
    DONE = "done"
    ABORTED = "aborted"


class SafetyResponse(str, Enum):
    LOG = "log"
    HOLD = "hold"
    LAND = "land"


@dataclass(frozen=True)
class FlightOptions:
    mode: setpoints.ControlMode = setpoints.ControlMode.TORQUE
    rate_hz: float = 1000.0
    takeoff_altitude: float = 5.0
    ground_z: float = 0.0
    capture_time: float = 3.0
    hold_time: float = 2.0
    telemetry_timeout: float = 2.0
    margin_threshold: float = 0.2
    safety_response: SafetyResponse = SafetyResponse.LOG
    truth_rate_hz: float = 1000.0
    max_sim_time: float = 300.0
    command_retry: float = 1.0


@dataclass
class FlightResult:
    ok: bool
    phase: Phase
    reason: str
    sim_time: float
    safety_events: int = 0
    samples: int = 0
    stats: dict = field(default_factory=dict)


class FlightRunner:
    """Flies one mission's plan over a MAVLink link, logging everything to ``recorder`` (may be None)."""

    def __init__(self, link: MavlinkLink, mission, plan, controller: SPGCQuadController | None, recorder,
                 options: FlightOptions, world=None,
                 progress: Callable[[str], None] | None = None) -> None:
        self.link = link
        self.mission = mission
        self.plan = plan
        self.controller = controller
        self.rec = recorder
        self.opt = options
        self.world = world
        self.progress = progress
        self.asm = TelemetryAssembler()
        self.phase = Phase.CONNECT
        self.t = 0.0
        self._phase_t = 0.0
        self._last_cmd_t = -1e9
        self._last_hb_t = -1e9
        self._timeline: Timeline | None = None
        self._sampled: SampledTimeline | None = None
        self._t_switch = 0.0
        self._hold_p: tuple | None = None
        self._in_warning = [False] * 3
        self.safety_events = 0
        self.samples = 0
        self.step_seconds = 0.0  # time spent handling samples (control, commands, logging), for the benchmark
        self._truth_buf: list = []
        self._last_progress = -1e9
        self._interrupted = False
        self.eps_lo = np.asarray(mission.eps_lo, float)
        self.eps_hi = np.asarray(mission.eps_hi, float)
        self._mav = link.mav

    # --- events and logging -----------------------------------------------------------------------------
    def event(self, level: str, text: str) -> None:
        if self.rec is not None:
            self.rec.event(self.t, level, text)
        if self.progress is not None and level != "debug":
            self.progress(f"[{self.t:7.2f} s] {text}")

    def _goto(self, phase: Phase, text: str | None = None) -> None:
        if text:
            self.event("info", text)
        if self.rec is not None:
            self.rec.event(self.t, "debug", f"phase: {self.phase.value} -> {phase.value}")
        self.phase = phase
        self._phase_t = self.t
        self._last_cmd_t = -1e9

    def _command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.link.send(self._mav.command_long_encode(self.link.target_system, 1, command, 0, *p))
        self._last_cmd_t = self.t

    def _retry_due(self) -> bool:
        return self.t - self._last_cmd_t >= self.opt.command_retry

    def interrupt(self) -> None:
        """Ctrl-C: a controlled stop (land and disarm), keeping the log complete."""
        self._interrupted = True

    # --- main loop --------------------------------------------------------------------------------------
    def run(self) -> FlightResult:
        last_rx = time.monotonic()
        reason = ""
        try:
            while self.phase not in (Phase.DONE, Phase.ABORTED):
                try:
                    msgs = self.link.receive(0.05)
                except KeyboardInterrupt:
                    self.interrupt()
                    continue
                now = time.monotonic()
                if msgs:
                    last_rx = now
                elif now - last_rx > self.opt.telemetry_timeout:
                    reason = (f"telemetry lost for {self.opt.telemetry_timeout:.1f} s in phase "
                              f"{self.phase.value}: stopped commanding (the autopilot's failsafe acts)")
                    self.event("error", f"{ev.FAILSAFE}: {reason}")
                    self.phase = Phase.ABORTED
                    break
                meas = None
                for msg in msgs:
                    m = self.asm.feed(msg)
                    if m is not None:
                        meas = m
                    if self.asm.truth is not None and msg.get_type() == "ODOMETRY":
                        self._log_truth()
                self._texts()
                if meas is not None:
                    t_step = time.perf_counter()
                    self._on_measurement(meas)
                    self.step_seconds += time.perf_counter() - t_step
        finally:
            self._flush_truth()
        ok = self.phase is Phase.DONE and not self._interrupted
        if self.phase is Phase.DONE and not reason:
            reason = "mission complete" if ok else "stopped by the user"
        stats = vars(self.link.stats).copy()
        stats["step_us"] = round(self.step_seconds / max(self.samples, 1) * 1e6, 1)
        return FlightResult(ok=ok, phase=self.phase, reason=reason, sim_time=self.t,
                            safety_events=self.safety_events, samples=self.samples, stats=stats)

    def _texts(self) -> None:
        for severity, text in self.asm.new_texts:
            level = "error" if severity <= mavlink.MAV_SEVERITY_ERROR else "info"
            if text.upper().startswith("COLLISION"):
                self.event("error", f"{ev.COLLISION}: {text}")
            else:
                self.event(level, f"autopilot: {text}")
        self.asm.new_texts.clear()

    # --- one sample -------------------------------------------------------------------------------------
    def _on_measurement(self, meas: VehicleMeasurement) -> None:
        self.t = meas.t
        self.samples += 1
        if not is_finite_measurement(meas):
            self.event("error", f"{ev.SAFETY}: non-finite telemetry ignored")
            return
        if self.t - self._last_hb_t >= 1.0:
            self.link.send(self._mav.heartbeat_encode(mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                                                      mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                                      mavlink.MAV_STATE_ACTIVE))
            self._last_hb_t = self.t
        if self._interrupted and self.phase not in (Phase.LAND, Phase.DONE, Phase.CONNECT):
            self.event("warning", "interrupted: landing")
            self._goto(Phase.LAND)
        if self.t > self.opt.max_sim_time and self.phase is not Phase.LAND:
            self.event("error", f"mission exceeded {self.opt.max_sim_time:.0f} s of sim time: landing")
            self._goto(Phase.LAND)
        # Commands first, the setpoint last: in lockstep the setpoint closes the step, so the autopilot
        # handles this sample's commands before it advances, over UDP and in-process alike.
        self._advance(meas)
        ref, tube = self._reference(meas)
        self._send_setpoint(meas, ref, tube)
        self._report_progress(meas, ref)

    def _reference(self, meas: VehicleMeasurement):
        """The reference for this sample: the timeline once offboard, else a shadow hold at the vehicle."""
        if self._timeline is not None and self.phase in (Phase.CAPTURE, Phase.TRACK, Phase.HOLD):
            tl = self.t - self._t_switch
            p, v, a, j = self._sampled.at(tl)
            tube = self._sampled.tube_at(tl - self._timeline.tracking_start) if self.phase is Phase.TRACK else None
            return Reference(p=p, v=v, a=a, j=j), tube
        if self._hold_p is None or self.phase in (Phase.CONNECT, Phase.PREFLIGHT, Phase.ARMING, Phase.TAKEOFF,
                                                   Phase.OFFBOARD_SWITCH):
            self._hold_p = tuple(meas.p)
        zero = (0.0, 0.0, 0.0)
        return Reference(p=self._hold_p, v=zero, a=zero, j=zero), None

    def _send_setpoint(self, meas: VehicleMeasurement, ref: Reference, tube) -> None:
        mode = self.opt.mode
        if mode is setpoints.ControlMode.BASELINE or self.controller is None:
            self.link.send(setpoints.position_target(self._mav, self.t, ref))
            step = None
        else:
            step = self.controller.update(meas, ref)
            if mode is setpoints.ControlMode.TORQUE:
                self.link.send(setpoints.actuator_target(self._mav, self.t, step))
            else:
                scale = self.controller.allocation.thrust_scale
                self.link.send(setpoints.attitude_target(self._mav, self.t, step, scale))
        if self.phase in (Phase.CAPTURE, Phase.TRACK, Phase.HOLD):
            self._log_sample(meas, ref, tube, step)

    def _log_sample(self, meas, ref, tube, step) -> None:
        rec = self.rec
        e = [meas.p[i] - ref.p[i] for i in range(3)]
        if rec is not None:
            rec.signal("/reference", self.t, p_d=ref.p, v_d=ref.v, a_d=ref.a, j_d=ref.j)
            if tube is not None:
                rec.signal("/tube", self.t, k_lo=tube[0], k_hi=tube[1])
            if step is not None and not hasattr(step, "attitude"):  # a registry baseline: its error only
                rec.signal("/control/position", self.t, e1=step.position.e1, eps_lo=self.eps_lo,
                           eps_hi=self.eps_hi, violation=bool(step.position.violation))
            elif step is not None:
                o = step.position
                rec.signal("/control/position", self.t, e1=o.e1, e2=o.e2, P=o.P, z=o.z, z_dot=o.z_dot,
                           u=step.u_applied, du=o.du, x2dot_0=step.x2dot_0, u_0=step.u_0, eps_lo=self.eps_lo,
                           eps_hi=self.eps_hi, violation=bool(o.violation), margin=o.margin)
                a = step.attitude
                rec.signal("/control/attitude", self.t, q_des=step.q_des, omega=meas.gyro,
                           alpha_des=a.alpha_des, alpha_f=a.alpha_f, tau=a.tau, thrust=step.thrust)
            if self.samples % 20 == 0:
                rec.pose(self.t, meas.p, meas.q)
        if self.phase is Phase.TRACK:
            self._check_margin(e)

    def _check_margin(self, e) -> None:
        """Safety events: a violation of the bound, or a margin under the threshold (a predicted one)."""
        for i, axis in enumerate("xyz"):
            lo, hi = self.eps_lo[i], self.eps_hi[i]
            margin = min(hi - e[i], e[i] + lo)
            warn = margin < self.opt.margin_threshold * min(lo, hi)
            if warn and not self._in_warning[i]:
                self.safety_events += 1
                what = "bound violated" if margin <= 0 else "margin under threshold"
                self.event("warning", f"{ev.SAFETY}: {what} on {axis} (e = {e[i] * 1e3:.1f} mm, "
                                      f"margin {margin * 1e3:.1f} mm)")
                self._safety_response()
            self._in_warning[i] = warn

    def _safety_response(self) -> None:
        if self.opt.safety_response is SafetyResponse.LAND:
            self._goto(Phase.LAND, "safety response: land")
        elif self.opt.safety_response is SafetyResponse.HOLD:
            self._command(mavlink.MAV_CMD_DO_SET_MODE, PX4_CUSTOM_MODE_ENABLED, 4, 3)
            self._goto(Phase.HOLD, "safety response: hold")

    # --- truth ------------------------------------------------------------------------------------------
    def _log_truth(self) -> None:
        tr = self.asm.truth
        if tr is None or (self._truth_buf and self._truth_buf[-1].t == tr.t):
            return
        self._truth_buf.append(tr)
        if len(self._truth_buf) >= 200:
            self._flush_truth()

    def _flush_truth(self) -> None:
        if not self._truth_buf or self.rec is None:
            self._truth_buf.clear()
            return
        P = np.array([tr.p for tr in self._truth_buf])
        if self.world is not None:
            dist = self.world.signed_distance(P) - self.mission.d_q
        else:
            dist = np.full(len(P), math.inf)
        for tr, d in zip(self._truth_buf, dist, strict=True):
            self.rec.signal("/truth", tr.t, p=tr.p, v=tr.v, q=tr.q, w=tr.w,
                            min_distance=float(d), collision=bool(d < 0.0))
        self._truth_buf.clear()

    # --- the state machine ------------------------------------------------------------------------------
    def _advance(self, meas: VehicleMeasurement) -> None:
        s = self.asm.status
        ph = self.phase
        if ph is Phase.CONNECT:
            if s.heartbeat_count > 0:
                self.event("info", "connected to the autopilot")
                for name, value in (("SIM_GT_RATE_HZ", self.opt.truth_rate_hz),
                                    ("MIS_TAKEOFF_ALT", self.opt.takeoff_altitude)):
                    self.link.send(self._mav.param_set_encode(self.link.target_system, 1, name.encode(),
                                                              float(value), mavlink.MAV_PARAM_TYPE_REAL32))
                self._goto(Phase.PREFLIGHT)
        elif ph is Phase.PREFLIGHT:
            # Healthy enough to fly: heartbeats, a position (this sample) and a home position.
            if s.home_received:
                self._goto(Phase.ARMING)
            elif self.t - self._phase_t > 15.0:
                self._abort("the autopilot sent no HOME_POSITION in 15 s")
            elif self._retry_due():
                self._command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
        elif ph is Phase.ARMING:
            if s.armed:
                self.event("info", ev.ARMED)
                self._command(mavlink.MAV_CMD_NAV_TAKEOFF, math.nan, 0, 0, math.nan, math.nan, math.nan,
                              math.nan)
                self._goto(Phase.TAKEOFF)
            elif self._retry_due():
                ack = s.acks.pop(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, None)
                if ack not in (None, mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED) \
                        and self.t - self._phase_t > 5.0:
                    self._abort(f"arming refused (MAV_RESULT {ack})")
                    return
                self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        elif ph is Phase.TAKEOFF:
            target = self.opt.ground_z - self.opt.takeoff_altitude
            speed = math.sqrt(sum(v * v for v in meas.v))
            # PX4 switches to Hold when its take-off is done; the capture then absorbs what offset remains.
            settled = speed < 0.1 and abs(meas.p[2] - target) < 0.3
            if settled and s.mode == "HOLD" and self.t - self._phase_t > 1.0:
                self.event("info", ev.TOOK_OFF)
                self._goto(Phase.OFFBOARD_SWITCH)
            elif self.t - self._phase_t > 30.0:
                self._abort(f"take-off did not settle at {target:.2f} m in 30 s (z = {meas.p[2]:.2f} m, "
                            f"speed {speed:.2f} m/s, mode {s.mode})")
        elif ph is Phase.OFFBOARD_SWITCH:
            if s.mode == "OFFBOARD":
                self.event("info", ev.OFFBOARD)
                self._t_switch = self.t
                self._timeline = Timeline(meas.p, self.plan.reference, self.plan.duration, self.opt.capture_time)
                self._sampled = SampledTimeline(self._timeline, self.opt.rate_hz, getattr(self.plan, "tube", None))
                self._goto(Phase.CAPTURE)
            elif self._retry_due():
                self._command(mavlink.MAV_CMD_DO_SET_MODE, PX4_CUSTOM_MODE_ENABLED, 6, 0)
        elif ph is Phase.CAPTURE:
            if self.t - self._t_switch >= self._timeline.tracking_start:
                self.event("info", ev.TRACKING_START)
                self._goto(Phase.TRACK)
        elif ph is Phase.TRACK:
            if s.mode != "OFFBOARD":
                self.event("error", f"{ev.FAILSAFE}: autopilot left offboard (mode {s.mode})")
                self._goto(Phase.LAND)
            elif self.t - self._t_switch >= self._timeline.tracking_end:
                self.event("info", ev.TRACKING_END)
                self._goto(Phase.HOLD)
        elif ph is Phase.HOLD:
            if self.t - self._phase_t >= self.opt.hold_time:
                self._goto(Phase.LAND, "landing")
        elif ph is Phase.LAND:
            if self._retry_due() and s.armed and s.mode != "LAND":
                self._command(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
            if not s.armed and self.t - self._phase_t > 0.5:
                self.event("info", ev.LANDED)
                self.event("info", ev.DISARMED)
                self._goto(Phase.DONE)
            elif self.t - self._phase_t > 60.0:
                self._abort("landing did not finish in 60 s")

    def _abort(self, reason: str) -> None:
        self.event("error", f"aborted: {reason}")
        self.phase = Phase.ABORTED

    def _report_progress(self, meas: VehicleMeasurement, ref: Reference) -> None:
        if self.progress is None or self.t - self._last_progress < 2.0:
            return
        tracking = self.phase in (Phase.CAPTURE, Phase.TRACK, Phase.HOLD)
        self._last_progress = self.t
        goal = np.asarray(self.mission.goal, float)
        dist = float(np.linalg.norm(np.asarray(meas.p) - goal))
        line = f"  phase {self.phase.value:<16} t = {self.t:6.1f} s  to goal {dist:6.2f} m"
        if tracking:
            e = [meas.p[i] - ref.p[i] for i in range(3)]
            margin = min(min(self.eps_hi[i] - e[i], e[i] + self.eps_lo[i]) for i in range(3))
            line += f"  error margin {margin * 1e3:5.1f} mm"
        self.progress(line)
