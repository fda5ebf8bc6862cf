"""The mission state machine: the whole flight flown along one certified plan, under SP-PGC from ground to ground.

Phases: connect, preflight, arming, offboard switch (on the ground), then the whole-flight plan
(spgc_drone.planning.whole_flight) in offboard: takeoff (the certified climb from the ground), capture (settle
at the start), track (the plan; the guarantee window), hold (at the goal), land (the certified descent to the
landing spot), then touchdown (the autopilot's land detector disarms from the landing spot) and done.

An interrupted flight (Ctrl-C, SIGTERM, the ``land`` safety response, the flight-time cap) descends only along
a certified path: it brakes *along the plan* (a smooth time warp, so p_d stays on the certified path; phase
``pause``), holds ``pause_time``, then descends straight down from there if that column is certified free,
else flies on along the plan to its certified landing spot. Interrupted in the descent, it keeps descending.
The ``hold`` safety response pauses the same way and then resumes the plan. The margin monitor and the safety
response act in every airborne phase; /reference and /control are logged in every phase flown under SP-PGC.

One setpoint goes out for every complete measurement that comes in, and only then: in lockstep that is what
advances the simulator, and it means no command is ever computed from stale data. What a step does that no
command needs (its log writes, the ground truth and its distances to the world, the next reference block) waits
until its setpoint is out, so in lockstep it runs while the simulator steps (spgc_drone.companion.aftersend);
the log is written as it would be without the wait, message for message. Telemetry that stops for
``telemetry_timeout`` wall seconds ends the flight without another command (the autopilot's offboard-loss
failsafe takes over); so do heartbeats or other streams without a complete measurement
(spgc_drone.companion.measurewatch names what is missing). Every phase change is an event
``phase: <from> -> <to>``; the last event is exactly one ``flight end: <outcome>: <reason>`` (complete,
interrupted, aborted, time cap).
"""

from __future__ import annotations

import bisect
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from spgc_drone.companion import setpoints
from spgc_drone.companion.aftersend import AfterSetpoint, HeldRecorder
from spgc_drone.companion.command import Command, refused
from spgc_drone.companion.fastmav import hot_values
from spgc_drone.companion.link import MavlinkLink, mavlink
from spgc_drone.companion.measurewatch import FIRST_MEASUREMENT_TIMEOUT, MeasurementWatch
from spgc_drone.companion.offboard import Offboard
from spgc_drone.companion.params import Params
from spgc_drone.companion.px4 import FlightMode
from spgc_drone.companion.streamrate import StreamRequest
from spgc_drone.companion.telemetry import (
    SIM_TRUTH_COMPID,
    TelemetryAssembler,
    is_finite_measurement,
    odometry_payload,
    truth_columns,
    truth_sample,
)
from spgc_drone.companion.timeline import SampledTimeline, Warp, warped
from spgc_drone.control.quad import Reference, SPGCQuadController, VehicleMeasurement
from spgc_drone.log import events as ev
from spgc_drone.planning.bezier import PiecewiseBezier
from spgc_drone.planning.tvbound import corridor_bound
from spgc_drone.planning.whole_flight import PHASES, FlightPlan, descent_from, plan_flight


class Phase(Enum):
    CONNECT = "connect"
    PREFLIGHT = "preflight"
    ARMING = "arming"
    OFFBOARD_SWITCH = "offboard switch"
    TAKEOFF = "takeoff"
    CAPTURE = "capture"
    TRACK = "track"
    HOLD = "hold"
    PAUSE = "pause"
    LAND = "land"
    TOUCHDOWN = "touchdown"
    DONE = "done"
    ABORTED = "aborted"


PLAN_PHASES = (Phase.TAKEOFF, Phase.CAPTURE, Phase.TRACK, Phase.HOLD, Phase.LAND)
"""Phases that follow the whole-flight plan's clock."""
SPGC_PHASES = (*PLAN_PHASES, Phase.PAUSE)
"""Airborne phases flown under SP-PGC (offboard, the companion's reference): monitored and logged."""
_HANDLERS = {ph: f"_on_{ph.name.lower()}" for ph in Phase}
"""Each phase's handler method (named once: an Enum's name is a property, read per sample otherwise)."""


class SafetyResponse(str, Enum):
    LOG = "log"
    HOLD = "hold"
    LAND = "land"


@dataclass(frozen=True)
class FlightOptions:
    """Rates, the flight's timing and every timeout (s; sim time unless marked wall)."""

    mode: setpoints.ControlMode = setpoints.ControlMode.TORQUE
    rate_hz: float = 1000.0  # the control rate the law is built for
    # Real time and --connect: ask the autopilot for the measurement at this rate before arming, and check it
    # (spgc_drone.companion.streamrate); None (lockstep): every physics step comes anyway.
    stream_rate_hz: float | None = None
    grid_rate_hz: float | None = None  # the reference's grid: the autopilot's sample clock (None: rate_hz)
    takeoff_altitude: float = 5.0
    ground_z: float = 0.0
    capture_time: float = 1.0
    hold_time: float = 2.0
    pause_time: float = 1.0
    telemetry_timeout: float = 2.0  # wall s without telemetry once connected
    connect_timeout: float = 60.0  # wall s for the first telemetry
    measurement_timeout: float = FIRST_MEASUREMENT_TIMEOUT  # wall s from the first frame to the first measurement
    margin_threshold: float = 0.2
    safety_response: SafetyResponse = SafetyResponse.LOG
    truth_rate_hz: float = 1000.0
    max_flight_time: float | None = None  # since the offboard switch; None: 2 x the plan + 30 s
    landing_timeout: float = 60.0  # after the cap, or in touchdown
    preflight_timeout: float = 15.0
    arming_timeout: float = 5.0
    offboard_timeout: float = 10.0
    start_tolerance: float = 0.5  # x min eps: how far from the certified take-off point the vehicle may stand
    command_retry: float = 1.0
    disarm_grace: float = 1.0  # disarmed this long while switching to offboard: the autopilot gave up
    landed_settle: float = 0.5  # disarmed this long in touchdown: landed


@dataclass
class FlightResult:
    ok: bool
    phase: Phase
    reason: str
    sim_time: float
    safety_events: int = 0
    samples: int = 0
    stats: dict = field(default_factory=dict)
    outcome: str = ""


class FlightRunner:
    """Flies one mission's whole-flight plan over a MAVLink link, logging everything to ``recorder`` (or None).

    ``plan``: a spgc_drone.planning FlightPlan, or a track Plan (wrapped here in its take-off and landing).
    ``bound``: the mission's ``bound: corridor`` schedule if already built (else built here from the plan).
    """

    def __init__(self, link: MavlinkLink, mission, plan, controller: SPGCQuadController | None, recorder,
                 options: FlightOptions, world=None,
                 progress: Callable[[str], None] | None = None, bound=None) -> None:
        self.link = link
        self.mission = mission
        if not isinstance(plan, FlightPlan):
            plan = plan_flight(plan, options.ground_z, options.capture_time, options.hold_time, mission.limits)
        self.flight_plan = plan
        self.plan = plan.track
        self.controller = controller
        self.rec = recorder
        # What a step logs before its setpoint (events, MAVLink frames) and its ground truth wait until the
        # setpoint is out (see aftersend); what it logs after goes to ``rec`` directly.
        self.after = AfterSetpoint()
        self.rec_held = HeldRecorder(recorder, self.after) if recorder is not None else None
        self.opt = options
        self.world = world
        self.progress = progress
        self.asm = TelemetryAssembler()
        self.command = Command(link, self.asm.status, options.command_retry)
        self.params = Params(link, self.asm.status)
        self.offboard = Offboard(link, options.mode, controller)
        self.stream = (StreamRequest(Command(link, self.asm.status, options.command_retry), options.stream_rate_hz)
                       if options.stream_rate_hz else None)
        self._watch: Callable | None = None  # the stream check's look at every message while it measures
        self._grid_hz = options.grid_rate_hz or options.rate_hz
        self.phase = Phase.CONNECT
        self.t = 0.0
        self._phase_t = 0.0
        self._last_hb_t = -1e9
        self._sampled: SampledTimeline | None = None
        self._t0: float | None = None  # sim time of the offboard switch: sigma = t - t0 until a warp
        self._warp: Warp | None = None
        self._pause_purpose = ""  # "land" or "resume"
        self._descent: PiecewiseBezier | None = None  # an interrupted flight's certified descent, its start time
        self._descent_t0 = 0.0
        self._hold_p: tuple | None = None
        self._in_warning = [False] * 3
        self._outcome: tuple[str, str] | None = None
        self._abort_reason = ""
        self._ended = False
        self.safety_events = 0
        self.samples = 0
        self.received = 0  # complete measurements read; more than ``samples`` when the loop ran on the newest
        # The same two counts in the phases flown under SP-PGC, the control-period evidence: a start-up wait
        # reads several measurements at once before take-off, where no law runs.
        self.flown_received = 0
        self.flown_used = 0
        self.step_seconds = 0.0  # time spent handling samples (control, commands, logging), for the benchmark
        self._truth_buf: list = []
        self._declared = False  # the flown phases' topics declared to the recorder (before arming)
        self._truth_declared = False
        self._last_truth_t = -math.inf
        self._last_progress = -1e9
        self._interrupt_reason = ""
        self._interrupt_outcome = "interrupted"
        self._interrupt_handled = False
        self._stop_pending = ""
        self._paused_from = Phase.TAKEOFF
        self.eps_lo = np.asarray(mission.eps_lo, float)
        self.eps_hi = np.asarray(mission.eps_hi, float)
        spec = getattr(mission, "bound", None)  # `bound: corridor`: eps(t) from the plan, fed with the reference
        self.bound = bound if bound is not None or spec is None else corridor_bound(plan, spec, self._grid_hz)
        # The 1 kHz checks in Python floats (numpy scalars cost more per operation; the values are the same).
        self._eps_pairs = tuple(zip(self.eps_lo.tolist(), self.eps_hi.tolist(), strict=True))
        # FlightPlan.phase_at without numpy per sample: the same right-bisection of the phase ends.
        self._phase_ends = [float(x) for x in plan.times[1:5]]
        self._plan_phases = tuple(Phase(name) for name in PHASES)
        self.max_flight_time = (options.max_flight_time if options.max_flight_time is not None
                                else 2.0 * plan.duration + 30.0)
        self._mav = link.mav
        if hasattr(link, "decode_later"):
            link.decode_later(SIM_TRUTH_COMPID)  # the ground truth is read after the setpoint
        self.pending: list = []  # messages read before the run (the launcher's start-up wait)

    # --- events and logging -----------------------------------------------------------------------------
    def event(self, level: str, text: str) -> None:
        if self.rec_held is not None:
            self.rec_held.event(self.t, level, text)
        if self.progress is not None and level != "debug":
            self.progress(f"[{self.t:7.2f} s] {text}")

    def _goto(self, phase: Phase, text: str | None = None) -> None:
        if text:
            self.event("info", text)
        if phase is not self.phase:
            self.event("debug", f"{ev.PHASE}: {self.phase.value} -> {phase.value}")
        self.phase = phase
        self._phase_t = self.t
        self.command.reset()

    def _retry_due(self) -> bool:
        return self.command.due(self.t)

    def interrupt(self, reason: str = "interrupted by the user", outcome: str = "interrupted") -> None:
        """Ctrl-C or SIGTERM (signal-safe: only flags): a controlled stop along a certified path, log complete."""
        if not self._interrupt_reason:
            self._interrupt_reason, self._interrupt_outcome = reason, outcome

    def _set_outcome(self, outcome: str, reason: str) -> None:
        if self._outcome is None:
            self._outcome = (outcome, reason)

    # --- main loop --------------------------------------------------------------------------------------
    def run(self) -> FlightResult:
        opt = self.opt
        loss = MeasurementWatch(time.monotonic(), opt.connect_timeout, opt.measurement_timeout,
                                opt.telemetry_timeout)
        reason = ""
        try:
            after = self.after
            while self.phase not in (Phase.DONE, Phase.ABORTED):
                after.hold()  # from the receive on: the frames' log records too wait for the setpoint
                if self.pending:
                    msgs, self.pending = self.pending, []
                else:
                    try:
                        msgs = self.link.receive(0.05)
                    except KeyboardInterrupt:
                        self.interrupt()
                        continue
                meas = None
                watch = self._watch
                received_before = self.received
                for msg in msgs:
                    if msg.get_type() == "ODOMETRY" and msg.get_srcComponent() == SIM_TRUTH_COMPID:
                        after.call(self._on_truth, msg)  # no command needs it: after the setpoint
                        continue
                    if watch is not None:
                        watch(msg)
                    m = self.asm.feed(msg)
                    if m is not None:
                        meas = m
                        self.received += 1
                self._texts()
                now = time.monotonic()
                loss.batch(now, msgs, meas is not None)
                if meas is not None:
                    self._count_flown(self.received - received_before)
                    t_step = time.perf_counter()
                    self._on_measurement(meas)
                    self.step_seconds += time.perf_counter() - t_step
                else:  # lost when no complete measurement comes for long enough, whatever else still comes
                    self._interrupt_on_the_ground()
                    reason = loss.expired(now, self.phase.value) or ""
                    if reason:
                        self._telemetry_lost(reason)
                        break
                after.release()
        finally:
            self.after.release()
            self._flush_truth()
        if self.phase is Phase.ABORTED:
            outcome, reason = "aborted", self._abort_reason or reason or "aborted"
        else:
            outcome, reason = self._outcome or ("complete", "mission complete")
        self._end(outcome, reason)
        stats = vars(self.link.stats).copy()
        stats["step_us"] = round(self.step_seconds / max(self.samples, 1) * 1e6, 1)
        return FlightResult(ok=outcome == "complete", phase=self.phase, reason=reason, sim_time=self.t,
                            safety_events=self.safety_events, samples=self.samples, stats=stats, outcome=outcome)

    def _count_flown(self, received: int) -> None:
        """One controller sample on the newest of ``received`` measurements: counted in the phases flown under
        SP-PGC."""
        if self.phase in SPGC_PHASES:
            self.flown_received += received
            self.flown_used += 1

    def _interrupt_on_the_ground(self) -> None:
        """Ctrl-C or SIGTERM while no measurement comes, before arming: stop now (nothing to land, nothing to
        wait for); once armed, only a measurement or the telemetry loss ends the flight."""
        if (self._interrupt_reason and self.phase in (Phase.CONNECT, Phase.PREFLIGHT)
                and not self.asm.status.armed):
            self._on_interrupt()

    def _telemetry_lost(self, reason: str) -> None:
        """No complete measurement for too long: end without another command (the autopilot's failsafe acts)."""
        self.event("error", f"{ev.FAILSAFE}: {reason}")
        self._abort_reason = reason
        self._goto(Phase.ABORTED)

    def _end(self, outcome: str, reason: str) -> None:
        if not self._ended:
            self._ended = True
            self.event("debug", f"{ev.TELEMETRY}: {self.received} measurement samples received, {self.samples} "
                                f"used by the controller; {ev.TELEMETRY_FLOWN} {self.flown_received} received, "
                                f"{self.flown_used} used")
            self.event("info" if outcome == "complete" else "warning", f"{ev.FLIGHT_END}: {outcome}: {reason}")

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
        if self._interrupt_reason:
            self._on_interrupt()
        if (self._t0 is not None and self.t - self._t0 > self.max_flight_time and self._outcome is None
                and self.phase in SPGC_PHASES):
            self.event("error", f"flight time cap: {self.max_flight_time:.0f} s of sim time since the offboard "
                                "switch (max_flight_time): landing along the certified path")
            self._set_outcome("time cap", f"the flight reached max_flight_time = {self.max_flight_time:.0f} s")
            self._stop_along_plan("land")
        # Commands first, the setpoint last: in lockstep the setpoint closes the step, so the autopilot
        # handles this sample's commands before it advances, over UDP and in-process alike.
        self._advance(meas)
        ref, tube_sigma = self._reference(meas)
        self._send_setpoint(meas, ref, tube_sigma)
        self._report_progress(meas, ref)

    def _on_interrupt(self) -> None:
        """Act once on Ctrl-C / SIGTERM: on the ground disarm and stop; airborne stop along the plan."""
        if self._interrupt_handled:
            return
        self._interrupt_handled = True
        reason = self._interrupt_reason
        self._set_outcome(self._interrupt_outcome, reason)
        self.event("warning", f"{reason}: landing along the certified path")
        ph = self.phase
        if ph in (Phase.CONNECT, Phase.PREFLIGHT, Phase.ARMING, Phase.OFFBOARD_SWITCH):
            self._goto(Phase.TOUCHDOWN if self.asm.status.armed else Phase.DONE)  # on the ground: disarm
        elif ph in SPGC_PHASES:
            self._stop_along_plan("land")
        # In the descent, touchdown or done: carry on.

    # --- the reference ----------------------------------------------------------------------------------
    def sigma(self) -> float:
        """Plan time of the whole-flight reference now."""
        if self._t0 is None:
            return 0.0
        if self._warp is not None:
            return self._warp.at(self.t)[0]
        return self.t - self._t0

    def _reference(self, meas: VehicleMeasurement):
        """This sample's reference: the whole-flight plan once offboard, else a shadow hold at the vehicle; and the
        plan time of the track's tube (None: no tube), which only the log reads: looked up after the send."""
        if self.phase in SPGC_PHASES or (self.phase is Phase.TOUCHDOWN and self._t0 is not None):
            if self._descent is not None:
                p, v, a, j = (x[0].tolist() for x in self._descent.evaluate(np.array([self.t - self._descent_t0])))
                return Reference(p=p, v=v, a=a, j=j), None
            r, r_dot = 1.0, 0.0
            if self._warp is not None:
                sigma, r, r_dot, r_ddot = self._warp.at(self.t)
                p, v, a, j = warped(self.flight_plan.reference, sigma, r, r_dot, r_ddot)
            else:
                sampled = self._sampled
                assert sampled is not None and self._t0 is not None  # set together at the offboard switch
                sigma = self.t - self._t0
                p, v, a, j = sampled.at(sigma)
            tube_sigma = sigma if self.phase is Phase.TRACK and self._sampled else None
            bound = None if self.bound is None else self.bound.at(sigma, r, r_dot)
            return Reference(p=p, v=v, a=a, j=j, bound=bound), tube_sigma
        if self._hold_p is None or self.phase in (Phase.CONNECT, Phase.PREFLIGHT, Phase.ARMING,
                                                   Phase.OFFBOARD_SWITCH):
            self._hold_p = tuple(meas.p)
        zero = (0.0, 0.0, 0.0)
        return Reference(p=self._hold_p, v=zero, a=zero, j=zero), None

    def _send_setpoint(self, meas: VehicleMeasurement, ref: Reference, tube_sigma: float | None) -> None:
        step = self.offboard.send(self.t, meas, ref)
        tube = None if tube_sigma is None or self._sampled is None else self._sampled.tube_at(tube_sigma)
        self.after.release()  # the setpoint is out: the simulator steps while the step's bookkeeping runs
        if self.phase in SPGC_PHASES:
            self._log_sample(meas, ref, tube, step)
        elif not self._declared and self.rec is not None:
            self._declare_topics(meas, ref, step)
        if self._sampled is not None and self._t0 is not None:
            self._sampled.prefetch(self.sigma() + 1.0 / self.opt.rate_hz)  # the next step's grid block

    # A sample's topics and their fields, in the order written (Recorder.signals: one call a step).
    _REFERENCE = ("/reference", ("p_d", "v_d", "a_d", "j_d"))
    _TUBE = ("/tube", ("k_lo", "k_hi"))
    _BASELINE = ("/control/position", ("e1", "eps_lo", "eps_hi", "violation"))
    _POSITION = ("/control/position", ("e1", "e2", "P", "z", "z_dot", "u", "du", "x2dot_0", "u_0", "eps_lo",
                                       "eps_hi", "violation", "margin"))
    _ATTITUDE = ("/control/attitude", ("q_des", "omega", "alpha_des", "alpha_f", "tau", "thrust"))
    _TRUTH = ("p", "v", "q", "w", "min_distance", "collision")

    def _log_sample(self, meas, ref, tube, step) -> None:
        rec = self.rec
        e = [meas.p[i] - ref.p[i] for i in range(3)]
        eps_lo, eps_hi = (self.eps_lo, self.eps_hi) if ref.bound is None else (ref.bound[0], ref.bound[1])
        if rec is not None:
            rec.signals(self.t, *self._samples(meas, ref, tube, step, eps_lo, eps_hi))
            if self.samples % 20 == 0:
                rec.pose(self.t, meas.p, meas.q)
        pairs = self._eps_pairs if ref.bound is None else tuple(zip(eps_lo, eps_hi, strict=True))
        self._check_margin(e, pairs)

    def _samples(self, meas, ref, tube, step, eps_lo, eps_hi) -> list[tuple[str, tuple[str, ...], tuple]]:
        """A sample's topics, (topic, field names, values) each, in the order written."""
        samples: list[tuple[str, tuple[str, ...], tuple]] = [(*self._REFERENCE, (ref.p, ref.v, ref.a, ref.j))]
        if tube is not None:
            samples.append((*self._TUBE, (tube[0], tube[1])))
        if step is not None and not hasattr(step, "attitude"):  # a registry baseline: its error only
            samples.append((*self._BASELINE, (step.position.e1, eps_lo, eps_hi, bool(step.position.violation))))
        elif step is not None:
            # The law's signals as it computed them (sequences of floats): the bytes of step.position's arrays,
            # without building them for the log alone.
            _, du, e1, e2, z, z_dot, P, margin, violation = step.law_signals
            samples.append((*self._POSITION, (e1, e2, P, z, z_dot, step.u_applied, du, step.x2dot_0, step.u_0,
                                              eps_lo, eps_hi, bool(violation), margin)))
            a = step.attitude
            samples.append((*self._ATTITUDE, (step.q_des, meas.gyro, a.alpha_des, a.alpha_f, a.tau, step.thrust)))
        return samples

    def _declare_topics(self, meas, ref, step) -> None:
        """Compile the encoders of the topics a flown phase writes from this pre-flight sample (the same code
        path, the same value types), so that no flown sample pays for it (a real-time loop would skip the
        next one); the tube's from the plan's first tube sample. Writes nothing."""
        self._declared = True
        fp = self.flight_plan
        lo, hi = fp.tube(np.array([fp.tracking_start]))
        tube = (np.asarray(lo).tolist()[0], np.asarray(hi).tolist()[0])  # as SampledTimeline.tube_at gives it
        for topic, names, values in self._samples(meas, ref, tube, step, self.eps_lo, self.eps_hi):
            self.rec.declare(topic, names, values)
        self.rec.declare_pose()

    def _check_margin(self, e, eps_pairs) -> None:
        """Safety events: a violation of the bound in force, or a margin under the threshold (a predicted one)."""
        for i, (lo, hi) in enumerate(eps_pairs):
            margin = min(hi - e[i], e[i] + lo)
            warn = margin < self.opt.margin_threshold * min(lo, hi)
            if warn and not self._in_warning[i]:
                self.safety_events += 1
                what = "bound violated" if margin <= 0 else "margin under threshold"
                axis = "xyz"[i]
                self.event("warning", f"{ev.SAFETY}: {what} on {axis} in phase {self.phase.value} "
                                      f"(e = {e[i] * 1e3:.1f} mm, margin {margin * 1e3:.1f} mm)")
                self._safety_response(f"{what} on {axis}")
            self._in_warning[i] = warn

    def _safety_response(self, what: str) -> None:
        response = self.opt.safety_response
        if response is SafetyResponse.LOG or self.phase not in (Phase.TAKEOFF, Phase.CAPTURE, Phase.TRACK,
                                                                 Phase.HOLD):
            return
        if response is SafetyResponse.LAND:
            self.event("warning", "safety response: land")
            self._set_outcome("interrupted", f"safety response: land ({what})")
            self._stop_along_plan("land")
        else:
            self.event("warning", "safety response: hold")
            self._stop_along_plan("resume")

    def _stop_along_plan(self, purpose: str) -> None:
        """Brake along the plan (phase pause); then land (certified) or resume, as ``purpose`` says."""
        if self._pause_purpose != "land":
            self._pause_purpose = purpose
        if self.phase not in (Phase.TAKEOFF, Phase.CAPTURE, Phase.TRACK, Phase.HOLD) or self._descent is not None:
            return  # pausing already, or descending along a certified path
        if self._warp is not None and not self._warp.done(self.t):
            self._stop_pending = purpose  # a resume is still speeding up: brake once it runs at rate 1
            return
        sigma = self.sigma()
        v = np.asarray(self.flight_plan.reference.evaluate(np.array([sigma]))[1][0])
        a_max = float(getattr(self.mission.limits, "a_max", 2.0))
        # The warp adds p' r' to a_d, with |r'| <= 2.19 / T (the smoothstep's peak slope): T >= 2.2 |v| / a_max.
        duration = max(0.5, 3.0 * float(np.linalg.norm(v)) / a_max)
        self._warp = Warp(sigma, self.t, duration, braking=True)
        self._paused_from = self.phase
        self._goto(Phase.PAUSE, f"braking along the plan ({duration:.1f} s), then "
                                f"{'a certified landing' if self._pause_purpose == 'land' else 'resume'}")

    # --- truth ------------------------------------------------------------------------------------------
    def _on_truth(self, msg) -> None:
        """One ground-truth ODOMETRY: kept as its payload (each time once, in time order), logged 200 at a time as
        columns (telemetry.truth_columns: the numbers truth_sample gives, the batch at once)."""
        payload = odometry_payload(msg.get_msgbuf())
        t = int.from_bytes(payload[:8], "little") * 1e-6  # time_usec, the payload's first field
        if t <= self._last_truth_t:
            return
        self._last_truth_t = t
        if not self._truth_buf and self.rec is not None and not self._truth_declared:
            self._truth_declared = True  # the first sample, long before arming: its encoders compiled now
            tr = truth_sample(hot_values(msg))
            self.rec.declare("/truth", self._TRUTH, (tr.p, tr.v, tr.q, tr.w, math.inf, False))
        self._truth_buf.append(payload)
        if len(self._truth_buf) >= 200:
            self._flush_truth()

    def _flush_truth(self) -> None:
        if not self._truth_buf or self.rec is None:
            self._truth_buf.clear()
            return
        t, P, V, Q, W = truth_columns(self._truth_buf)
        if self.world is not None:
            # 200 consecutive samples lie close together: the obstacles that can be nearest only (the same
            # numbers, see World.signed_distance_local; any other world object, its own signed_distance).
            local = getattr(self.world, "signed_distance_local", self.world.signed_distance)
            dist = np.asarray(local(P), dtype=float) - self.mission.d_q
        else:
            dist = np.full(len(P), math.inf)
        self.rec.signal_columns("/truth", self._TRUTH, t, (P, V, Q, W, dist, dist < 0.0))
        self._truth_buf.clear()

    # --- the state machine: one handler per phase -------------------------------------------------------
    def _advance(self, meas: VehicleMeasurement) -> None:
        if self.phase in (Phase.DONE, Phase.ABORTED):
            return
        if self.phase in PLAN_PHASES and self._descent is None:
            self._plan_phase(meas)
        else:
            getattr(self, _HANDLERS[self.phase])(meas)

    def _on_connect(self, meas: VehicleMeasurement) -> None:
        if self.asm.status.heartbeat_count > 0:
            self.event("info", "connected to the autopilot")
            self.params.set("SIM_GT_RATE_HZ", self.opt.truth_rate_hz)
            self.params.set("MIS_TAKEOFF_ALT", self.opt.takeoff_altitude)
            self._goto(Phase.PREFLIGHT)

    def _on_preflight(self, meas: VehicleMeasurement) -> None:
        # Healthy enough to fly: heartbeats, a position (this sample), a home position, standing on the
        # certified take-off point, and (real time) the measurement at the law's rate.
        stream_ready = self._stream_ready()
        if self.phase is not Phase.PREFLIGHT:
            return
        if self.asm.status.home_received:
            off = np.asarray(meas.p) - self.flight_plan.takeoff_point
            tol = self.opt.start_tolerance * float(min(self.eps_lo.min(), self.eps_hi.min()))
            if np.any(np.abs(off) > tol):
                self._abort(f"the vehicle stands at {np.round(meas.p, 3).tolist()}, not on the certified take-off "
                            f"point {np.round(self.flight_plan.takeoff_point, 3).tolist()} (tolerance {tol:.3f} m)")
            elif stream_ready:
                self._goto(Phase.ARMING)
        elif self.t - self._phase_t > self.opt.preflight_timeout:
            self._abort(f"the autopilot sent no HOME_POSITION in {self.opt.preflight_timeout:.0f} s")
        elif self._retry_due():
            self.command.request_message(self.t, mavlink.MAVLINK_MSG_ID_HOME_POSITION)

    def _stream_ready(self) -> bool:
        """Whether the measurement comes at the law's rate (asked for and measured); aborts when it will not."""
        stream = self.stream
        if stream is None:
            return True
        state, text = stream.step(self.t)
        self._watch = stream.feed if stream.measuring else None
        if state == "wait":
            return False
        self.stream = None
        if state == "refused":
            self._abort(text)
            return False
        self.event("info", text)
        return True

    def _on_arming(self, meas: VehicleMeasurement) -> None:
        s = self.asm.status
        if s.armed:
            self.event("info", ev.ARMED)
            self._goto(Phase.OFFBOARD_SWITCH)
        elif self._retry_due():
            ack = self.command.result(mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
            if refused(ack) and self.t - self._phase_t > self.opt.arming_timeout:
                self._abort(f"arming refused (MAV_RESULT {int(ack or 0)})")
                return
            self.command.arm(self.t)

    def _on_offboard_switch(self, meas: VehicleMeasurement) -> None:
        s = self.asm.status
        if s.mode is FlightMode.OFFBOARD:
            self.event("info", ev.OFFBOARD)
            self._t0 = self.t
            fp = self.flight_plan
            self._sampled = SampledTimeline(fp.reference, self._grid_hz, fp.tube, fp.tracking_start,
                                            fp.tracking_end)
            self._goto(Phase.TAKEOFF, "take-off along the certified climb")
        elif not s.armed and self.t - self._phase_t > self.opt.disarm_grace:
            self._abort("the autopilot disarmed before the offboard switch")
        elif self.t - self._phase_t > self.opt.offboard_timeout:
            self._abort(f"the autopilot did not enter offboard in {self.opt.offboard_timeout:.0f} s "
                        f"(mode {s.mode_name})")
        elif self._retry_due():
            self.command.set_mode(self.t, FlightMode.OFFBOARD)

    def _left_offboard(self) -> bool:
        s = self.asm.status
        if s.mode is FlightMode.OFFBOARD:
            return False
        mode = s.mode_name
        self.event("error", f"{ev.FAILSAFE}: autopilot left offboard (mode {mode}) in phase {self.phase.value}")
        self._set_outcome("aborted", f"the autopilot left offboard (mode {mode}) in phase {self.phase.value}")
        self._goto(Phase.TOUCHDOWN, "the autopilot's own landing")
        return True

    def _plan_phase(self, meas: VehicleMeasurement) -> None:
        """Takeoff, capture, track, hold and land follow the plan's clock sigma (nominal or resumed)."""
        if self._left_offboard():
            return
        fp = self.flight_plan
        sigma = self.sigma()
        if self._stop_pending and self._warp is not None and self._warp.done(self.t):
            purpose, self._stop_pending = self._stop_pending, ""
            self._stop_along_plan(purpose)
            return
        if sigma >= fp.duration:
            self._goto(Phase.TOUCHDOWN, "at the landing spot")
            return
        new = self._plan_phases[min(bisect.bisect_right(self._phase_ends, sigma), len(PHASES) - 1)]
        if new is self.phase:
            return
        order = PLAN_PHASES.index
        if order(new) < order(self.phase):
            return  # a resume restarts inside the same phase; phases only move forward
        for ph in PLAN_PHASES[order(self.phase) + 1: order(new) + 1]:
            text = {Phase.CAPTURE: ev.TOOK_OFF, Phase.TRACK: ev.TRACKING_START, Phase.HOLD: ev.TRACKING_END,
                    Phase.LAND: "landing along the certified descent"}[ph]
            self._goto(ph, text)

    def _on_pause(self, meas: VehicleMeasurement) -> None:
        warp = self._warp
        assert warp is not None  # a pause is a braking warp
        if self._left_offboard():
            return
        if not warp.done(self.t) or self.t - (warp.t0 + warp.T) < self.opt.pause_time:
            return
        fp = self.flight_plan
        sigma = warp.at(self.t)[0]
        back = Phase(fp.phase_at(min(sigma, fp.duration)))
        if self._pause_purpose == "land" and sigma < float(fp.times[4]):
            p = fp.reference.evaluate(np.array([sigma]))[0][0]
            ref, cert = descent_from(p, self.opt.ground_z, fp.track.world, self.eps_lo, self.eps_hi,
                                     self.mission.d_q, self.mission.limits)
            if cert.ok:
                self._descent, self._descent_t0 = ref, self.t
                self._goto(Phase.LAND, f"landing straight down from {np.round(p, 2).tolist()} "
                                       f"(certified: margin >= {cert.min_margin:.3f} m)")
                return
            self.event("warning", f"the column below {np.round(p, 2).tolist()} is not certified free "
                                  f"({cert.message}); flying on along the plan to its certified landing spot")
        self._warp = Warp(sigma, self.t, max(warp.T, 0.5), braking=False)
        self._pause_purpose = ""
        self._goto(self._paused_from, f"resuming the plan (phase {back.value})")
        self._plan_phase(meas)  # walks forward to the phase at sigma, with its events

    def _on_land(self, meas: VehicleMeasurement) -> None:
        """An interrupted flight's certified descent (the plan's own descent is a plan phase)."""
        if self._left_offboard():
            return
        if self._descent is None or self.t - self._descent_t0 >= self._descent.duration:
            self._goto(Phase.TOUCHDOWN, "at the landing spot")

    def _on_touchdown(self, meas: VehicleMeasurement) -> None:
        """At the landing spot (or in the autopilot's own landing): disarm once its land detector says landed,
        else let its land mode finish the last centimetres."""
        s = self.asm.status
        if not s.armed and self.t - self._phase_t > self.opt.landed_settle:
            self.event("info", ev.LANDED)
            self.event("info", ev.DISARMED)
            self._goto(Phase.DONE)
        elif self._retry_due() and s.armed:
            if self._t0 is None or s.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND:  # down: disarm
                self.command.disarm(self.t)
            elif s.mode is not FlightMode.LAND:
                self.command.land(self.t)
        if self.phase is Phase.TOUCHDOWN and self.t - self._phase_t > self.opt.landing_timeout:
            self._abort(f"landing did not finish in {self.opt.landing_timeout:.0f} s")

    def _abort(self, reason: str) -> None:
        self.event("error", f"aborted: {reason}")
        self._abort_reason = reason
        self._goto(Phase.ABORTED)

    def _report_progress(self, meas: VehicleMeasurement, ref: Reference) -> None:
        if self.progress is None or self.t - self._last_progress < 2.0:
            return
        self._last_progress = self.t
        goal = np.asarray(self.mission.goal, float)
        dist = float(np.linalg.norm(np.asarray(meas.p) - goal))
        line = f"  phase {self.phase.value:<16} t = {self.t:6.1f} s  to goal {dist:6.2f} m"
        if self.phase in SPGC_PHASES:
            e = [meas.p[i] - ref.p[i] for i in range(3)]
            margin = min(min(self.eps_hi[i] - e[i], e[i] + self.eps_lo[i]) for i in range(3))
            line += f"  error margin {margin * 1e3:5.1f} mm"
        self.progress(line)
