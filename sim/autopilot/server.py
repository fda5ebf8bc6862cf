"""The small server loop: receive, dispatch to the protocol modules, step physics, send what is due.

Two clocks:
- real time: step k runs at wall time t0 + k dt (sleeping in select() meanwhile, so messages are handled as
  they arrive); it catches up at most REALTIME_MAX_LAG after a stall and slips the schedule by the rest: the
  steps of a catch-up burst run without the companion in the loop, so on a busy machine a long burst would
  add its length to the command's latency in sim time, which no real vehicle's physics does;
- lockstep: after each step the step's telemetry goes out and the next step waits until one setpoint message
  (SET_ACTUATOR_CONTROL_TARGET, SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED) has arrived since the last
  step; other messages are handled whenever they arrive. Until the first setpoint, the last batch is repeated
  every 0.5 s of wall time so that a peer started later can find the simulator.
"""

from __future__ import annotations

import os
import struct
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import cached_property

from fastcrc.crc16 import mcrf4xx as _hot_crc

from sim.autopilot import commands, params, px4_messages, telemetry
from sim.autopilot import logs as px4_logs
from sim.autopilot.core import Autopilot, Severity
from sim.autopilot.fast_encoder import FastTelemetry
from sim.autopilot.link_timing import LinkTiming
from sim.autopilot.offboard import SETPOINT_IDS, actuator_in_range
from sim.autopilot.telemetry import COMPID_SIM_TRUTH, FAST_IDS, Streams
from sim.autopilot.transport import Address, Received, Signing, Transport, mavlink

M = mavlink
MAX_DATAGRAM = 1400  # MAVSDK reads 2 kB datagrams; stay under a typical MTU like PX4
FAST_ORDER = list(FAST_IDS)  # Streams.due's list in lockstep when no slow stream is due
MAX_DATAGRAMS_PER_POLL = 512  # a flood cannot starve the physics
_HOT_ACTUATOR = struct.Struct(M.MAVLink_set_actuator_control_target_message.unpacker.format)
_HOT_ACTUATOR_ID = M.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET  # < 256: one id byte
_HOT_ACTUATOR_CRC_EXTRA = bytes((M.MAVLink_set_actuator_control_target_message.crc_extra,))
_HOT_ACTUATOR_LEN = 12 + _HOT_ACTUATOR.size  # untrimmed: target_component, its last byte, is 1 for us
REALTIME_MAX_LAG = 0.004  # wall s of catch-up burst at most (one sample at 250 Hz); beyond, real time slips
MISSION_IDS = frozenset(
    {
        M.MAVLINK_MSG_ID_MISSION_COUNT,
        M.MAVLINK_MSG_ID_MISSION_ITEM_INT,
        M.MAVLINK_MSG_ID_MISSION_ITEM,
        M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST,
        M.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
        M.MAVLINK_MSG_ID_MISSION_REQUEST,
        M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
        M.MAVLINK_MSG_ID_MISSION_SET_CURRENT,
        M.MAVLINK_MSG_ID_MISSION_ACK,
    }
)
PARAM_IDS = frozenset(
    {M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, M.MAVLINK_MSG_ID_PARAM_REQUEST_READ, M.MAVLINK_MSG_ID_PARAM_SET}
)


@dataclass(frozen=True)
class ServerConfig:
    bind: Address = ("127.0.0.1", 14580)
    remote: Address | None = ("127.0.0.1", 14540)
    lockstep: bool = False
    signing_key: bytes | None = None
    allow_remote: bool = False
    unix_epoch_us: int | None = None
    duration: float | None = None  # sim seconds, then stop (None: until a signal)
    speed: float = 1.0  # real time only: sim seconds per wall second (PX4_SIM_SPEED_FACTOR)
    lockstep_timeout: float | None = None  # wall seconds without a setpoint before giving up (None: wait)
    telemetry_jitter: float = 0.0  # real time only: fast-trio sampling jitter, s (see link_timing)
    latency: float = 0.0  # real time only: one-way latency each way, s
    log_dir: str | None = None  # record this run as a .tlog there and serve the logs over MAVLink
    parent_pid: int | None = None  # stop when this process is no longer our parent (it died)


@dataclass
class Counters:
    not_for_us: int = 0
    own_echo: int = 0
    commands: int = 0
    setpoints: int = 0
    overruns: int = 0
    handler_errors: int = 0


class Server:
    """Runs one Autopilot on one UDP socket; ``run()`` returns when stopped, ``stop()`` is signal-safe."""

    def __init__(self, autopilot: Autopilot, config: ServerConfig, transport: Transport | None = None) -> None:
        self.ap = autopilot
        self.config = config
        if transport is None:
            signing = Signing(config.signing_key) if config.signing_key else None
            transport = Transport(
                config.bind, config.remote, autopilot.config.sysid, 1, signing, allow_remote_bind=config.allow_remote
            )
        self.transport = transport
        self.sysid = autopilot.config.sysid
        self.streams = Streams(config.lockstep, autopilot.params.get("SIM_FAST_RATE_HZ"))
        self.unix_epoch_us = config.unix_epoch_us if config.unix_epoch_us is not None else int(time.time() * 1e6)
        self.counters = Counters()
        self.running = False
        self._setpoint_seen = False
        self._outbox: list[bytes] = []
        self._changed_params: list[str] = []
        self._gt_next = 0.0
        self._last_reject_text = -1e9
        self._gt_rate = autopilot.params.get("SIM_GT_RATE_HZ")
        self._skew_us = 0 if config.lockstep else int(autopilot.params.get("SIM_STAMP_SKEW_US"))
        self._drop = _drop(autopilot.params)
        self._last_batch = b""
        self.timing = None
        if not config.lockstep and (config.telemetry_jitter > 0 or config.latency > 0):
            self.timing = LinkTiming(config.telemetry_jitter, config.latency, autopilot.dt,
                                     autopilot.sim_config.seed)
        self._commanded = False  # lockstep: a setpoint has been received (the beacon has done its job)
        self._take_hot(transport)
        self._fast: FastTelemetry | None = None
        self.logs = px4_logs.log_server(config.log_dir, self.sysid, self.unix_epoch_us)
        autopilot.params.on_change.append(self._param_changed)

    # -- lifecycle -------------------------------------------------------------------------------------------

    def attach(self, transport: Transport) -> None:
        """Serve over ``transport`` from now on, driven by the caller (``poll``, ``step``, ``step_if_commanded``)
        instead of ``run()``: the transport it had is closed, and step 0's telemetry goes out on the new one."""
        if transport is not self.transport:
            self.transport.close()
            self.transport = transport
            self._take_hot(transport)
        self.running = True
        self.publish_initial()

    def _take_hot(self, transport: Transport) -> None:
        """In lockstep, the transport hands each datagram to _hot_actuator first (a socket's blocking wait; the
        in-memory queues' receive, when no frame received before it waits for dispatch)."""
        if self.config.lockstep and hasattr(transport, "hot"):
            transport.hot = self._hot_actuator

    def stop(self, *_args: object) -> None:
        self.running = False

    def close(self) -> None:
        self.transport.close()
        if self.logs.recorder is not None:
            self.logs.recorder.close()

    @property
    def address(self) -> Address:
        return self.transport.local

    def run(self) -> int:
        self.running = True
        self.publish_initial()
        try:
            if self.config.lockstep:
                return self._run_lockstep()
            return self._run_realtime()
        finally:
            self.running = False

    def _done(self) -> bool:
        return self.config.duration is not None and self.ap.t >= self.config.duration - 1e-9

    _parent_checked = 0.0

    def _orphaned(self, now: float) -> bool:
        """The parent died (polled twice a second; on Linux PR_SET_PDEATHSIG usually signals first)."""
        if self.config.parent_pid is None or now - self._parent_checked < 0.5:
            return False
        self._parent_checked = now
        return os.getppid() != self.config.parent_pid

    def _run_realtime(self) -> int:
        self._commanded = True  # no beacon in real time: telemetry streams anyway
        dt = self.ap.dt / self.config.speed
        t0 = time.monotonic()
        k = 0
        while self.running and not self._done():
            due = t0 + k * dt
            while self.running:
                remaining = due - time.monotonic()
                if remaining <= 0:
                    break
                if self.transport.wait(min(remaining, 0.05)):
                    self.poll()
            self.poll()
            now = time.monotonic()
            if self._orphaned(now):
                return 4
            if now - due > REALTIME_MAX_LAG:
                self.counters.overruns += 1
                t0 += now - due - REALTIME_MAX_LAG
            self.step()
            k += 1
        return 0

    def _run_lockstep(self) -> int:
        waited_since = time.monotonic()
        beacon_at = waited_since + 0.5
        ever = False
        while self.running and not self._done():
            while self.running and not self._setpoint_seen:
                # One blocking read per wait (no select() before it), and the step starts on the datagram that
                # brings its setpoint: no look behind it (a system call every step). A lockstep peer sends its
                # commands before the setpoint; what comes after it is handled in the next wait, before the next
                # step, which also makes the step it lands in independent of when it arrived.
                received = self.transport.receive_datagram(0.1)
                if received is not None:
                    if received:
                        self._handle(received)
                    continue
                now = time.monotonic()
                if not ever and now >= beacon_at and self._last_batch:
                    self._send_datagrams(self._last_batch)
                    beacon_at = now + 0.5
                if self.config.lockstep_timeout is not None and now - waited_since > self.config.lockstep_timeout:
                    return 3
                if self._orphaned(now):
                    return 4
            if not self.running:
                break
            ever = self._commanded = True
            self._setpoint_seen = False
            self.step()
            waited_since = time.monotonic()
        return 0

    # -- stepping and sending --------------------------------------------------------------------------------

    def publish_initial(self) -> None:
        """Send step 0's telemetry: what a lockstep peer waits for before its first setpoint."""
        self._send_due()
        self._flush()

    def step_if_commanded(self) -> bool:
        """Lockstep: advance one physics step if a setpoint arrived since the last one; True if it did."""
        if not self._setpoint_seen:
            return False
        self._setpoint_seen = False
        self._commanded = True
        self.step()
        return True

    def step(self) -> None:
        ap = self.ap
        ap.step()
        self._send_due()
        if ap.mission.upload is not None:  # an upload in progress: a missing item is asked for again when due
            for reply in ap.mission.retry(ap.t):
                self._queue(reply)
        self._flush()
        if self.logs.transfer is not None:
            addr, chunks = self.logs.pending()
            self._send_datagrams(b"".join(self.transport.pack(m) for m in chunks), addr)

    def _param_changed(self, name: str, value: float) -> None:
        # PX4 also sends every changed parameter to all links (clients watching it, e.g. MAVSDK's Failure). It is
        # packed after the requester's echo (see _param): a client matches its PARAM_SET with the first PARAM_VALUE
        # and hears the change only from one that arrives while it has no parameter request pending.
        self._changed_params.append(name)
        if name == "SIM_FAST_RATE_HZ":
            self.streams.set_fast_rate(value)
        elif name == "SIM_GT_RATE_HZ":
            self._gt_rate = value
            self._gt_next = self.ap.t
        elif name == "SIM_STAMP_SKEW_US" and not self.config.lockstep:
            self._skew_us = int(value)
        elif name in ("SIM_DROP_MSG_ID", "SIM_DROP_AT"):
            self._drop = _drop(self.ap.params)

    def _queue(self, msg: M.MAVLink_message, compid: int | None = None) -> None:
        self._queue_frame(self.transport.pack(msg, compid))

    def _queue_frame(self, frame: bytes) -> None:
        self._outbox.append(frame)
        if self.logs.recorder is not None:
            self.logs.recorder.record(self.ap.t, frame)

    def _send_due(self) -> None:
        """Queue this step's messages; the fast trio goes last, ACTUATOR_OUTPUT_STATUS closing the step."""
        ap = self.ap
        t = ap.quad.t
        if ap.events or ap.home_changed or ap.mission.changed:
            self._queue_events()
        fast = self.streams.due(t)
        if fast != FAST_ORDER:  # lockstep: only the fast trio, every step but when a slow stream is due
            fast = self._queue_streams(fast)
        if self.timing is not None:
            fast = self.timing.fast_ids(t, fast)
        skew = self._skew_us
        if skew and telemetry._us(t) < 2 * skew:  # a PX4's estimator and outputs publish after the IMU's first
            fast = [m for m in fast if m == M.MAVLINK_MSG_ID_HIGHRES_IMU]
        drop = self._drop
        if drop is not None and t + 1e-9 >= drop[1]:  # SIM_DROP_MSG_ID: a stream that died
            fast = [m for m in fast if m != drop[0]]
        truth = self._gt_rate > 0 and self._truth_due(t)
        enc = self._fast
        if enc is None or enc.transport is not self.transport:
            enc = self._fast = self._fast_encoder()
        if enc is not None:  # the same frames, packed into one preallocated datagram (sim.autopilot.fast_encoder)
            _encode_fast(enc, ap, telemetry._us(t), fast, truth, skew)
        else:
            self._pack_fast(fast, truth)

    def _queue_events(self) -> None:
        """Status texts, a new home, mission progress: what changed since the last step."""
        ap = self.ap
        while ap.events:
            ev = ap.events.popleft()
            for chunk in _statustext(ev.severity, ev.text, self._statustext_id()):
                self._queue(chunk)
        if ap.home_changed:
            ap.home_changed = False
            self._queue(telemetry.home_position(ap))
        if ap.mission.changed:
            ap.mission.changed = False
            while ap.mission.reached:
                self._queue(M.MAVLink_mission_item_reached_message(ap.mission.reached.pop(0)))
            self._queue(telemetry.mission_current(ap))

    def _queue_streams(self, due: list[int]) -> list[int]:
        """Queue the due slow streams of ``due`` (Streams.due's list); return the due fast ids (they go last,
        packed together)."""
        fast = []
        floats = self.ap.meas.floats
        for mid in due:
            if mid in FAST_IDS:
                fast.append(mid)
            elif mid == M.MAVLINK_MSG_ID_SYSTEM_TIME:
                self._queue(telemetry.system_time(self.ap, self.unix_epoch_us))
            elif floats is not None and mid in telemetry.FIELDS:  # the 30-100 Hz streams: no message object
                spec, fields = telemetry.FIELDS[mid]
                self._queue_frame(self.transport.pack_fields(spec, fields(self.ap, floats)))
            else:
                self._queue(telemetry.BUILDERS[mid](self.ap))
        return fast

    def _truth_due(self, t: float) -> bool:
        """Ground-truth ODOMETRY (compid 25) at SIM_GT_RATE_HZ, on a grid that never bursts after a stall."""
        gt_rate = self._gt_rate
        if gt_rate > 0 and t + 1e-9 >= self._gt_next:
            self._gt_next = max(self._gt_next + 1.0 / gt_rate, t + 0.5 / gt_rate)
            return True
        return False

    def _pack_fast(self, fast: list[int], truth: bool) -> None:
        """The fast frames one by one (signed links, emulated link timing)."""
        ap, pack, skew = self.ap, self.transport.pack_fields, self._skew_us
        if M.MAVLINK_MSG_ID_HIGHRES_IMU in fast:
            self._outbox.append(pack(telemetry.HIGHRES_IMU, telemetry.highres_imu_fields(ap)))
        if M.MAVLINK_MSG_ID_ODOMETRY in fast:
            self._outbox.append(pack(telemetry.ODOMETRY, _skewed(telemetry.odometry_fields(ap), skew)))
        if truth:
            self._outbox.append(pack(telemetry.ODOMETRY, telemetry.odometry_fields(ap, truth=True), COMPID_SIM_TRUTH))
        if M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS in fast:
            self._outbox.append(pack(telemetry.ACTUATOR_OUTPUT_STATUS,
                                     _skewed(telemetry.actuator_output_status_fields(ap), 2 * skew)))

    def _fast_encoder(self) -> FastTelemetry | None:
        """Unsigned lockstep-style links pack the step's telemetry into one preallocated buffer; signing and
        emulated link timing keep pack_fields."""
        tr = self.transport
        if tr.signing is not None or self.timing is not None:  # real-time link timing delays datagrams one by one
            return None
        return FastTelemetry(tr, self.sysid, COMPID_SIM_TRUTH)

    _text_id = 0

    def _statustext_id(self) -> int:
        self._text_id = (self._text_id % 65535) + 1
        return self._text_id

    def _flush(self) -> None:
        enc = self._fast
        if enc is not None and enc.pending:
            prefix = b"".join(self._outbox) if self._outbox else b""
            self._outbox.clear()
            data = enc.datagram(prefix)
            if not self._commanded or len(data) > MAX_DATAGRAM:
                self._last_batch = bytes(data)  # the beacon repeats it until the first setpoint
                self._send_datagrams(self._last_batch)
            else:
                self.transport.send(data)
            enc.begin()
            return
        batch = b"".join(self._outbox)
        self._outbox.clear()
        if batch:
            self._last_batch = batch
        if self.timing is not None:
            batch = self.timing.downlink(self.ap.t, batch)
        if batch:
            self._send_datagrams(batch)

    def _send_datagrams(self, batch: bytes, to: Address | None = None) -> None:
        if len(batch) <= MAX_DATAGRAM:
            self.transport.send(batch, to)
            return
        # Split on frame boundaries.
        for chunk in _chunks(batch):
            self.transport.send(chunk, to)

    def _reply(self, rec: Received, msgs: list[M.MAVLink_message]) -> None:
        if msgs:
            self._send_reply(b"".join(self.transport.pack(m) for m in msgs), rec.addr)

    def _send_reply(self, data: bytes, to: Address) -> None:
        """Send a reply now; frames already queued carry lower sequence numbers, so they leave first and every
        peer sees the sequence count up by one (a handler may have queued a broadcast, e.g. PARAM_VALUE)."""
        if self._outbox and self.timing is None:
            batch = b"".join(self._outbox)
            self._outbox.clear()
            self._send_datagrams(batch)
        if data:
            self._send_datagrams(data, to)

    # -- receiving -------------------------------------------------------------------------------------------

    def poll(self) -> None:
        received = self.transport.receive_bounded(MAX_DATAGRAMS_PER_POLL)
        if self.timing is not None:
            received = self.timing.uplink(self.ap.t, received)
        self._handle(received)

    def _handle(self, received: list[Received]) -> None:
        for rec in received:
            try:
                self.dispatch(rec)
            except Exception as exc:  # noqa: BLE001 - one bad message must not stop the vehicle
                self.counters.handler_errors += 1
                self.ap.event(Severity.ERROR, f"handler error: {type(exc).__name__}")

    def dispatch(self, rec: Received) -> None:
        msg = rec.msg
        if not self._for_us(msg):
            return
        mid = msg.get_msgId()
        if mid in SETPOINT_IDS:
            self._setpoint(msg)
            return
        handler = self._handlers.get(mid)
        if handler is not None:
            handler(rec)

    def _for_us(self, msg: M.MAVLink_message) -> bool:
        """Not our own echo, and addressed to us (or to everyone); the others are counted."""
        if msg.get_srcSystem() == self.sysid and msg.get_srcComponent() == 1:
            self.counters.own_echo += 1
            return False
        target = getattr(msg, "target_system", None)
        tcomp = getattr(msg, "target_component", None)
        if (target is not None and target not in (0, self.sysid)) or (tcomp is not None and tcomp not in (0, 1)):
            self.counters.not_for_us += 1
            return False
        return True

    def _hot_actuator(self, buf: bytes | bytearray, n: int, addr: Address) -> bool:
        """The lockstep step's usual datagram, one unsigned SET_ACTUATOR_CONTROL_TARGET for us with group 0's
        controls in range, applied straight from its bytes: what decoding it, dispatch and _setpoint do, without
        building the message. False (nothing done) for anything else, which then takes the general path."""
        if (n != _HOT_ACTUATOR_LEN or buf[0] != 0xFD or buf[2] or buf[7] != _HOT_ACTUATOR_ID or buf[8] or buf[9]
                or (buf[5] == self.sysid and buf[6] == 1)):
            return False
        view = memoryview(buf)
        if _hot_crc(_HOT_ACTUATOR_CRC_EXTRA, _hot_crc(view[1:_HOT_ACTUATOR_LEN - 2])) != buf[53] | (buf[54] << 8):
            return False  # the general path counts the bad checksum
        _, r, p, y, thrust, _, _, _, _, group, target, tcomp = _HOT_ACTUATOR.unpack_from(buf, 10)
        if group or target not in (0, self.sysid) or tcomp not in (0, 1):
            return False
        sp = actuator_in_range(r, p, y, thrust)
        if sp is None:
            return False  # rejected the general way, with its reason
        ap = self.ap
        self.counters.setpoints += 1
        self._setpoint_seen = True
        ap.offboard.accept(sp, ap.t)
        return True

    def _setpoint(self, msg: M.MAVLink_message) -> None:
        ap = self.ap
        self.counters.setpoints += 1
        self._setpoint_seen = True
        if not ap.offboard.handle(msg, ap.t, ap.attitude, ap.global_to_local) and ap.offboard.last_reason:
            # Say why, at most once a second of sim time (PX4 sends a critical STATUSTEXT per bad frame).
            if ap.t - self._last_reject_text >= 1.0:
                self._last_reject_text = ap.t
                ap.event(Severity.WARNING, f"setpoint rejected: {ap.offboard.last_reason}")
            ap.offboard.last_reason = ""

    @cached_property
    def _handlers(self) -> dict[int, Callable[[Received], None]]:
        """Message id -> handler for everything but setpoints (an id in two groups goes to the first)."""
        groups: list[tuple[Iterable[int], Callable[[Received], None]]] = [
            ((M.MAVLINK_MSG_ID_COMMAND_LONG, M.MAVLINK_MSG_ID_COMMAND_INT), self._command),
            (PARAM_IDS, self._param),
            (MISSION_IDS, self._mission),
            (px4_messages.MESSAGE_IDS, self._px4_message),
            ((M.MAVLINK_MSG_ID_PING,), self._ping),
            ((M.MAVLINK_MSG_ID_TIMESYNC,), self._timesync),
        ]
        table: dict[int, Callable[[Received], None]] = {}
        for ids, handler in groups:
            for mid in ids:
                table.setdefault(mid, handler)
        return table

    def _mission(self, rec: Received) -> None:
        self._reply(rec, self.ap.mission.handle(rec.msg, self.ap.t))

    def _px4_message(self, rec: Received) -> None:
        self._reply(rec, px4_messages.handle(self, rec))

    def _ping(self, rec: Received) -> None:
        msg = rec.msg
        if msg.target_system == 0:
            self._reply(rec, [M.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(),
                                                     msg.get_srcComponent())])

    def _timesync(self, rec: Received) -> None:
        msg = rec.msg
        if msg.tc1 == 0:
            now_ns = int(self.ap.t * 1e9) if self.config.lockstep else time.monotonic_ns()
            self._reply(rec, [M.MAVLink_timesync_message(now_ns, msg.ts1)])

    def _command(self, rec: Received) -> None:
        msg = rec.msg
        self.counters.commands += 1
        cmd = commands.from_message(msg)
        res = commands.handle(self.ap, cmd)
        if res.interval_changed is not None:
            mid, interval = res.interval_changed
            if self.ap.params.get("SIM_REFUSE_INTERVAL"):
                res = commands.CommandResult(commands.DENIED, f"message intervals refused (SIM_REFUSE_INTERVAL): {mid}")
            elif not self.streams.set_interval(mid, interval):
                res = commands.CommandResult(commands.FAILED, f"cannot stream message {mid}")
        out: list[M.MAVLink_message] = [
            M.MAVLink_command_ack_message(cmd.command, res.result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        ]
        if res.interval_query is not None:
            out.append(px4_messages.message_interval(self, res.interval_query))
        for mid in res.send_after:
            if mid == M.MAVLINK_MSG_ID_SYSTEM_TIME:
                out.append(telemetry.system_time(self.ap, self.unix_epoch_us))
            else:
                out.append(telemetry.BUILDERS[mid](self.ap))
        if res.result != commands.ACCEPTED and res.text:
            self.ap.event(Severity.WARNING, res.text)
        self._reply(rec, out)

    def _param(self, rec: Received) -> None:
        store = self.ap.params
        reply = params.handle(store, rec.msg, rec.raw)
        if reply is None:
            return
        chunks = [self._pack_param(name) for name in reply.values]
        if reply.error_id is not None:
            chunks.append(
                self.transport.pack(
                    M.MAVLink_param_error_message(
                        rec.msg.get_srcSystem(),
                        rec.msg.get_srcComponent(),
                        reply.error_id,
                        reply.error_index,
                        params.MAV_PARAM_ERROR_DOES_NOT_EXIST,
                    )
                )
            )
        changed = [self._pack_param(name) for name in self._changed_params]
        self._changed_params.clear()
        if self.timing is not None:  # lockstep: the change goes out with the step's telemetry
            self._outbox.extend(changed)
            changed = []
        # The echo and the change reach the requester in one datagram, so nothing it sends in between (its next
        # PARAM_SET, say) can swallow the change; the other links hear the change alone.
        self._send_reply(b"".join(chunks + changed), rec.addr)
        if changed:
            others = b"".join(changed)
            for addr in self.transport.destinations():
                if addr != rec.addr:
                    self._send_datagrams(others, addr)

    def _pack_param(self, name: str) -> bytes:
        msg, payload = self.ap.params.value_message(name)
        return self.transport.pack_payload(msg, payload)


def _drop(store) -> tuple[int, float] | None:
    """(message id, sim time) of the fast stream SIM_DROP_MSG_ID stops, or None."""
    mid = int(store.get("SIM_DROP_MSG_ID"))
    return (mid, float(store.get("SIM_DROP_AT"))) if mid else None


def _skewed(fields: tuple, skew_us: int) -> tuple:
    """A message's fields with its time_usec (the first) skew_us earlier (SIM_STAMP_SKEW_US)."""
    return fields if not skew_us else (fields[0] - skew_us, *fields[1:])


def _encode_fast(enc: FastTelemetry, ap: Autopilot, t_us: int, fast: list[int], truth: bool,
                 skew_us: int = 0) -> None:
    """The step's fast frames into the encoder's buffer, in the order the step closes with; ODOMETRY and
    ACTUATOR_OUTPUT_STATUS stamped skew_us and twice that earlier than the IMU (SIM_STAMP_SKEW_US, real time)."""
    enc.begin()
    if fast == FAST_ORDER and not skew_us and enc.lockstep(ap, t_us, truth):  # the lockstep step's mix, in one go
        return
    if M.MAVLINK_MSG_ID_HIGHRES_IMU in fast:
        enc.highres_imu(ap, t_us)
    if M.MAVLINK_MSG_ID_ODOMETRY in fast:
        enc.odometry(ap, t_us - skew_us)
    if truth:
        enc.odometry(ap, t_us, truth=True)
    if M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS in fast:
        enc.actuator_output_status(ap, t_us - 2 * skew_us)


def _statustext(severity: int, text: str, text_id: int) -> list[M.MAVLink_message]:
    data = text.encode("ascii", errors="replace")
    if len(data) <= 50:
        return [M.MAVLink_statustext_message(int(severity), data, 0, 0)]
    # A text of a whole number of chunks ends with an empty one: its NUL is what tells a receiver it is complete.
    return [
        M.MAVLink_statustext_message(int(severity), data[i : i + 50], text_id, n)
        for n, i in enumerate(range(0, len(data) + 1, 50))
    ]


def _chunks(batch: bytes) -> list[bytes]:
    """Split concatenated frames into datagrams of at most MAX_DATAGRAM bytes, on frame boundaries."""
    out, start, i = [], 0, 0
    n = len(batch)
    while i < n:
        size = 10 + batch[i + 1] + 2 + (13 if batch[i + 2] & M.MAVLINK_IFLAG_SIGNED else 0)
        if i + size - start > MAX_DATAGRAM and i > start:
            out.append(batch[start:i])
            start = i
        i += size
    out.append(batch[start:])
    return out
