"""Replay a flight log through a fresh companion: same measurements in, are the same commands out?

The recorded MAVLink stream is fed, in its recorded order, to a new FlightRunner built from the mission text in
the log's metadata. Every frame the runner sends is compared with the frame the original run sent at that
point. A lockstep run replays bit for bit with its own controller; with other gains (``preset``), the same
measurements give other commands, and the difference is reported per actuator channel. The replay is open
loop: the recorded vehicle did not see the new commands.
"""

from __future__ import annotations

import contextlib
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spgc_drone.companion.link import COMPANION_COMPID, MavlinkLink
from spgc_drone.companion.setpoints import ControlMode


class ReplayFinished(Exception):
    """The recorded stream is exhausted."""


@dataclass
class ReplayResult:
    frames_compared: int = 0
    identical: int = 0
    first_mismatch: int | None = None
    missing: int = 0
    extra: int = 0
    beyond_log: int = 0  # a cut-short log: commands answering frames recorded after its last command
    cut_short: bool = False  # truncated, or rebuilt by `spgc log recover` from a truncated file
    setpoint_diff: dict[str, tuple[float, float]] = field(default_factory=dict)  # name -> (RMS, peak)

    @property
    def bit_identical(self) -> bool:
        return self.frames_compared > 0 and self.identical == self.frames_compared and not (
            self.missing or self.extra)

    def text(self) -> str:
        lines = [f"replayed {self.frames_compared} commands: {self.identical} identical"
                 + (f", first difference at command {self.first_mismatch}" if self.first_mismatch is not None
                    else "")]
        if self.missing or self.extra:
            lines.append(f"{self.missing} recorded commands were not reproduced, {self.extra} new ones were sent")
        if self.beyond_log:
            lines.append(f"{self.beyond_log} command(s) answered frames the log holds after its last command (the "
                         "log is cut short: what was sent then is not in it): not compared")
        if self.setpoint_diff:
            lines.append("actuator command difference (new - recorded), RMS / max over the run:")
            for name, (rms, peak) in self.setpoint_diff.items():
                lines.append(f"  {name:<8} {rms:.6f} / {peak:.6f}")
        held = f" (the {self.frames_compared} commands this cut-short log holds)" if self.cut_short else ""
        lines.append(f"verdict: BIT-IDENTICAL{held}" if self.bit_identical else "verdict: commands differ")
        return "\n".join(lines)


class ReplayLink(MavlinkLink):
    """A link that delivers the recorded incoming frames batch by batch and collects what is sent."""

    def __init__(self, sequence: list[tuple[float, str, bytes]], target_system: int = 1) -> None:
        self._init_codec("replay", 1, COMPANION_COMPID, target_system, None)
        self._sock = None
        self._mavutil = None
        self._peer = ("replay", 0)
        self._batches: list[list[bytes]] = []
        self.recorded_out: list[bytes] = []
        batch: list[bytes] = []
        for _, direction, raw in sequence:
            if direction == "in":
                batch.append(raw)
            else:
                if batch:
                    self._batches.append(batch)
                    batch = []
                self.recorded_out.append(raw)
        if batch:  # frames after the last recorded command: what answered them is not in the log
            self._batches.append(batch)
        self._tail = len(self._batches) - 1 if batch else None
        self.sent_before_tail: int | None = None
        self._next = 0
        self.sent: list[bytes] = []

    def _emit(self, raw: bytes) -> bytes:
        self.stats.sent += 1
        self.sent.append(raw)
        return raw

    def receive(self, timeout: float) -> list:
        if self._next >= len(self._batches):
            raise ReplayFinished
        if self._next == self._tail:
            self.sent_before_tail = len(self.sent)
        out: list = []
        for raw in self._batches[self._next]:
            self._take(raw, out)
        self._next += 1
        return out

    def close(self) -> None:
        pass


def _same_frame(a: bytes, b: bytes) -> bool:
    """The same frame but for its sequence number (and so its checksum): logs recorded before the companion
    numbered its frames carry 0 in every one."""
    return a == b or (len(a) == len(b) > 12 and a[:4] == b[:4] and a[5:-2] == b[5:-2])


def _actuator_controls(frames: list[bytes]) -> np.ndarray:
    from spgc_drone.companion.codec import mavlink

    dec = mavlink.MAVLink(None)
    rows = []
    for raw in frames:
        msgs = dec.parse_buffer(raw) or []
        for m in msgs:
            if m.get_type() == "SET_ACTUATOR_CONTROL_TARGET":
                rows.append(list(m.controls[:4]))
    return np.array(rows, dtype=float).reshape(-1, 4)


def replay_log(path: str | Path, preset: str | None = None) -> ReplayResult:
    """Replay the flight in ``path``; ``preset`` other than the recorded one replays with other gains."""
    from spgc_drone.companion.flight import FlightOptions, FlightRunner
    from spgc_drone.control.config import controller_preset
    from spgc_drone.control.quad import SPGCQuadController
    from spgc_drone.log.phases import recovered_from_crash
    from spgc_drone.log.reader import open_log
    from spgc_drone.mission import load_mission
    from spgc_drone.planning import plan_mission

    log = open_log(path)
    meta = log.metadata
    text = log.mission_text
    if not text:
        raise ValueError(f"{path}: the log holds no mission text; cannot rebuild the flight")
    with tempfile.TemporaryDirectory() as tmp:
        mfile = Path(tmp) / Path(meta.get("mission_path", "mission.yaml")).name
        mfile.write_text(text)
        mission = load_mission(mfile)
    if mission.kind != "quadrotor":
        raise ValueError(f"{path}: the log of a robot-arm run ({mission.name}, kind: {mission.kind}); replay "
                         "rebuilds quadrotor flights, the logs `spgc fly` writes")
    plan = plan_mission(mission)
    mode = ControlMode(meta.get("controller_mode", mission.controller.mode))
    recorded_preset = meta.get("controller_preset", mission.controller.preset)
    wanted = preset or recorded_preset  # the flight's own (a --preset flag is not in the mission text)
    config = mission.controller if wanted == mission.controller.preset else controller_preset(wanted)
    physics = mission.sim.rate_hz
    # The law at the rate it was built for in the flight (a log written before the companion logged it: the
    # physics rate); a real-time flight asked the autopilot for it before arming, and so does its replay.
    logged = meta.get("control_rate_hz")
    rate = float(logged) if isinstance(logged, (int, float)) and logged > 0 else physics
    asked = rate if logged is not None and meta.get("lockstep") is False else None
    controller = None if mode is ControlMode.BASELINE else SPGCQuadController(
        config, mission.eps_lo, mission.eps_hi, rate)
    ground_z = float(np.asarray(mission.world.bounds_hi)[2]) if mission.world is not None else 0.0
    assert mission.start is not None  # a quadrotor mission has one
    options = FlightOptions(mode=mode, rate_hz=rate, stream_rate_hz=asked, grid_rate_hz=physics,
                            takeoff_altitude=ground_z - float(mission.start[2]), ground_z=ground_z,
                            hold_time=mission.duration_hold, truth_rate_hz=physics, telemetry_timeout=1e9)
    link = ReplayLink(list(log.mavlink_sequence()))
    runner = FlightRunner(link, mission, plan, controller, None, options)
    with contextlib.suppress(ReplayFinished):  # the recorded stream ran out: the replay is complete
        runner.run()
    result = ReplayResult()
    rec, new = link.recorded_out, link.sent
    result.cut_short = cut_short = bool(log.stopped) or recovered_from_crash(log.other_metadata) is not None
    if cut_short and link.sent_before_tail is not None:
        result.beyond_log = len(new) - link.sent_before_tail
        new = new[:link.sent_before_tail]
    n = min(len(rec), len(new))
    result.frames_compared = n
    for i in range(n):
        if _same_frame(rec[i], new[i]):
            result.identical += 1
        elif result.first_mismatch is None:
            result.first_mismatch = i
    result.missing = max(0, len(rec) - len(new))
    result.extra = max(0, len(new) - len(rec))
    a, b = _actuator_controls(rec), _actuator_controls(new)
    k = min(len(a), len(b))
    if k and result.identical != n:
        d = b[:k] - a[:k]
        for i, name in enumerate(("roll", "pitch", "yaw", "thrust")):
            result.setpoint_diff[name] = (float(np.sqrt(np.mean(d[:, i] ** 2))), float(np.max(np.abs(d[:, i]))))
    return result
