"""The run recorder: one MCAP file per run, every topic a run logs.

    with Recorder.create("logs", "forest_1", collect_metadata(mission)) as rec:
        rec.event(0.0, "info", events.ARMED)
        rec.signal("/control/position", t, e1=out.e1, e2=out.e2, ...)   # any keywords; layout fixed by the
        rec.signals(t, ("/reference", ("p_d", "v_d"), (p_d, v_d)), ...)  # topic's first message; a step's
        rec.mavlink(t, "in", raw_frame)                                  # topics in one call
        rec.pose(t, p, q)
        rec.scene(t, world, path_points, (k_lo, k_hi))

Timestamps: MCAP log_time = publish_time = ``unix_epoch_ns`` + sim time in ns, so viewers show the run at its
real date; ``unix_epoch_ns`` (the Unix time of sim time 0: the simulator's epoch, or the wall clock when the
recorder starts) is in the metadata, and every payload keeps sim seconds (signal ``t`` fields, MavlinkFrame
``t``); Foxglove message timestamps are on the same epoch as log_time. Readers subtract the epoch and work in
sim seconds (logs without the key have sim-time log times, epoch 0). ``sequence`` is a recorder-wide counter,
so the exact order of all messages (MAVLink in against out, for replay) survives the per-topic split.
Foxglove: /vehicle/pose (foxglove.PoseInFrame, frame "world" = NED) and /tf (foxglove.FrameTransforms:
"map" (ENU, z up, for the 3D panel) -> "world" (NED) -> "base_link" (FRD)) are rate-limited to
``pose_rate_hz`` (100 Hz default: the 3D panel needs no more and /truth has every sample); /scene
(foxglove.SceneUpdate) and the static transform are re-published once per simulated second, as players
only backfill the last message of a topic on seek. Events are foxglove.Log on /events.

Crash safety: every finished chunk is on disk; the chunk in progress is closed once per simulated second,
so a killed process loses at most about a second (``spgc log recover`` rebuilds the index); a recorder run in
a writer process of its own (``RecorderProcess``) finishes the file when the recording process dies. ``close()``
runs from the context manager and at interpreter exit. One lock guards writes, so a MAVLink receive
thread may record while the control loop does.
"""

from __future__ import annotations

import atexit
import contextlib
import copy
import datetime as _dt
import functools
import math
import re
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.duration_pb2 import Duration
from google.protobuf.timestamp_pb2 import Timestamp

from spgc_drone import __version__
from spgc_drone.log import events as ev
from spgc_drone.log.container import FastMcapWriter
from spgc_drone.log.metadata import (
    METADATA_NAME,
    MISSION_ATTACHMENT,
    collect_metadata,
    encode_metadata,
    world_to_dict,
)
from spgc_drone.log.posewire import pose_messages
from spgc_drone.log.schemas import (
    MAVLINK_FRAME_TYPE,
    SignalError,
    SignalLayout,
    foxglove_schema,
    mavlink_frame_record,
    mavlink_frame_schema,
)

WORLD_FRAME = "world"  # NED
BODY_FRAME = "base_link"  # FRD
MAP_FRAME = "map"  # ENU, z up: the display frame for Foxglove's 3D panel
TOPIC_POSE = "/vehicle/pose"
TOPIC_TF = "/tf"
TOPIC_SCENE = "/scene"
TOPIC_EVENTS = "/events"
TOPIC_MAVLINK = {"in": "/mavlink/in", "out": "/mavlink/out"}
_SQRT_HALF = math.sqrt(0.5)
_MAX_TUBE_CUBES = 300


def _negative(t: float) -> None:
    raise ValueError(f"sim time {t} s out of range: MCAP times are unsigned 64-bit ns, so sim time must be >= 0")


def _count_mismatch(topic: str, names: Sequence[str], values: Sequence[Any]) -> None:
    raise SignalError(f"signal {topic!r}: {len(names)} field names {tuple(names)} for {len(values)} values")


def _stamp(ns: int) -> Timestamp:
    return Timestamp(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)


def _slug(name: str) -> str:
    slug = re.sub(r"[^0-9A-Za-z_.-]+", "_", name).strip("_.")
    return slug or "run"


def _unique_path(log_dir: Path, mission_name: str) -> tuple[Path, Any]:
    """Open a new file named by UTC time and mission; never overwrites (exclusive create)."""
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%S.%fZ")
    base = f"{stamp}_{_slug(mission_name)}"
    for k in range(1000):
        path = log_dir / (f"{base}.mcap" if k == 0 else f"{base}-{k}.mcap")
        try:
            return path, open(path, "xb")  # noqa: SIM115 - closed by Recorder.close
        except FileExistsError:
            continue
    raise FileExistsError(f"{log_dir}: could not find a free file name for {base}.mcap")


def new_log_file(log_dir: str | Path, mission_name: str, metadata: Any = None) -> tuple[Path, Any, dict[str, Any]]:
    """A new log file for ``Recorder.create`` (its path and its stream, opened for writing) and the metadata it
    records: ``metadata`` as given (a mapping), collected from a Mission, or the basics when None."""
    log_dir = Path(log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    if metadata is None:
        meta = collect_metadata()
    elif isinstance(metadata, Mapping):
        meta = dict(metadata)
    else:  # a Mission: collect what it holds
        meta = collect_metadata(metadata)
    meta.setdefault("mission_name", mission_name)
    path, stream = _unique_path(log_dir, mission_name)
    return path, stream, meta


class Recorder:
    """Writes one run to one MCAP file; see the module docstring for topics and timing. ``writer_cpus``: the CPUs
    of the writer process this recorder runs in (RecorderProcess), recorded in the metadata; None where the
    recording process writes its own file."""

    def __init__(
        self,
        path: Path,
        stream: Any,
        metadata: Mapping[str, Any],
        *,
        chunk_size: int = 256 * 1024,
        compression: str = "lz4",
        pose_rate_hz: float | None = 100.0,
        republish_period: float = 1.0,
        unix_epoch_ns: int | None = None,
        writer_cpus: Sequence[int] | None = None,
    ) -> None:
        self.path = Path(path)
        self.unix_epoch_ns = int(unix_epoch_ns) if unix_epoch_ns is not None else time.time_ns()
        self._epoch = self.unix_epoch_ns
        self._stream = stream
        self._writer = FastMcapWriter(stream, chunk_size=chunk_size, compression=compression)
        self._writer.start(profile="", library=f"spgc-drone/{__version__}")
        self._lock = threading.Lock()
        self._seq = 0
        self._closed = False
        self._signals: dict[str, tuple[int, Any]] = {}  # topic: (channel, record encoder)
        self._values: dict[str, tuple[int, Any, tuple[str, ...]]] = {}  # topic: (channel, values encoder, names)
        self._columns: dict[str, Any] = {}  # topic: columns encoder (None: the topic's layout has none)
        self._layouts: dict[str, SignalLayout] = {}
        self._firsts: dict[str, dict[str, Any]] = {}
        self._channels: dict[str, int] = {}
        self._period_ns = int(republish_period * 1e9)
        self._next_periodic_ns = 0
        self._pose_interval_ns = int(1e9 / pose_rate_hz) if pose_rate_hz else 0
        self._next_pose_ns = 0
        self._scene: SceneUpdate | None = None
        self._held: list[tuple[int, float, bytes]] = []  # MAVLink frames received, not yet written
        meta = dict(metadata)
        meta["unix_epoch_ns"] = self.unix_epoch_ns
        meta.setdefault(
            "recorder",
            {
                "pose_rate_hz": pose_rate_hz,
                "chunk_size": chunk_size,
                "compression": compression or "none",
                "encoding": "protobuf",
                "writer": "inline" if writer_cpus is None else "process",
                **({} if writer_cpus is None else {"writer_cpus": [int(c) for c in writer_cpus]}),
            },
        )
        self._writer.add_metadata(METADATA_NAME, encode_metadata(meta))
        if isinstance(meta.get("mission_text"), str):
            self._writer.add_attachment(MISSION_ATTACHMENT, "application/yaml", meta["mission_text"].encode())
        atexit.register(self.close)

    @classmethod
    def create(cls, log_dir: str | Path, mission_name: str, metadata: Any = None, **options: Any) -> Recorder:
        """New file ``<log_dir>/<UTC time>_<mission>.mcap`` (directory created; never overwrites).

        ``metadata``: a mapping such as collect_metadata(mission) returns, or a Mission (collected for
        you); None collects the basics (code revision, package versions). Options: chunk_size,
        compression ('lz4', the default: chunks decompress about 2.4x faster than 'zstd' for about 12 % more
        bytes; 'zstd'; or '' for none), pose_rate_hz (None: every pose), republish_period (s), unix_epoch_ns
        (Unix time of sim time 0; default: now).
        """
        return cls(*new_log_file(log_dir, mission_name, metadata), **options)

    # -- context manager ---------------------------------------------------------------------------------
    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc is not None and not self._closed:
            with contextlib.suppress(Exception):  # never mask the original exception
                self.ended_by(repr(exc))
        self.close()

    def ended_by(self, what: str) -> None:
        """An error event at the latest time logged: the run ended by ``what`` (an exception's repr)."""
        self.event(max(self._writer.last_time - self._epoch, 0) / 1e9, ev.LogLevel.ERROR, f"run ended by {what}")

    writer_cpu_s: float | None = None
    """The CPU time a writer process of its own spent on the file (RecorderProcess): None, this process writes it."""

    @property
    def message_count(self) -> int:
        return self._writer.message_count + len(self._held)

    # -- topics -------------------------------------------------------------------------------------------
    def signal(self, topic: str, t: float, **fields: Any) -> None:
        """One sample of a signal topic (/control/position, /control/attitude, /reference,
        /tube, /truth, or any other). Arrays are per-axis; the first call fixes the topic's fields."""
        ns = round(t * 1e9)
        if ns < 0:
            _negative(t)
        ns += self._epoch
        with self._lock:
            if self._held:
                self._write_held()
            entry = self._signals.get(topic)
            if entry is None:
                entry = self._new_signal(topic, fields)
            if ns >= self._next_periodic_ns:
                self._periodic(ns)
            self._seq += 1
            self._writer.add_record(entry[0], ns, entry[1](self._seq, ns, t, fields))

    def signals(self, t: float, *samples: tuple[str, tuple[str, ...], Sequence[Any]]) -> None:
        """Samples of several signal topics at one time t, each ``(topic, field names, values)``: the file
        is what ``signal(topic, t, **dict(zip(names, values)))`` for each in turn writes, message for message,
        with the per-message work (time, lock, periodic check) done once for the batch."""
        if not samples:
            return
        ns = round(t * 1e9)
        if ns < 0:
            _negative(t)
        ns += self._epoch
        with self._lock:
            known = self._values
            for topic, names, _ in samples:
                entry = known.get(topic)
                if entry is None or (entry[2] is not names and entry[2] != names):
                    break
            else:
                if self._held:
                    self._write_held()
                if ns >= self._next_periodic_ns:
                    self._periodic(ns)
                records: list[bytes] = []
                try:
                    for topic, names, values in samples:
                        record = known[topic][1]
                        self._seq += 1
                        try:
                            records.append(record(self._seq, ns, t, *values))
                        except TypeError:
                            if len(values) == len(names):
                                raise
                            self._seq -= 1
                            _count_mismatch(topic, names, values)
                finally:  # what came before a bad sample is written, as one call per topic would
                    if records:
                        self._writer.add_records(ns, records)
                return
        for topic, names, values in samples:  # a topic's first sample, or other names: one at a time
            self._signal_values(topic, t, names, values)

    def signal_series(self, topic: str, names: tuple[str, ...], ts: Sequence[float],
                      rows: Sequence[Sequence[Any]]) -> None:
        """Samples of one signal topic at the times ``ts``, the values of each in ``names`` order: the file is
        what ``signal`` of each in turn writes."""
        if not ts:
            return
        with self._lock:
            entry = self._values.get(topic)
            if entry is not None and (entry[2] is names or entry[2] == names):
                channel, record, _ = entry
                if self._held:
                    self._write_held()
                epoch = self._epoch
                if self._series_at_once(ts, rows, record):
                    return
                add = self._writer.add_record
                for t, values in zip(ts, rows, strict=True):
                    ns = round(t * 1e9)
                    if ns < 0:
                        _negative(t)
                    ns += epoch
                    if ns >= self._next_periodic_ns:
                        self._periodic(ns)
                    self._seq += 1
                    add(channel, ns, record(self._seq, ns, t, *values))
                return
        for t, values in zip(ts, rows, strict=True):
            self._signal_values(topic, t, names, values)

    def signal_columns(self, topic: str, names: tuple[str, ...], ts: np.ndarray, columns: Sequence[np.ndarray]) -> None:
        """Samples of one signal topic at the times ``ts`` (N,), each field of ``names`` a column: (N,) for a number
        or a bool, (N, n) for an array. The file is what ``signal_series`` of the rows writes; packed as one array
        where the topic's layout is known and no periodic write falls among the samples, else row by row."""
        if not len(ts):
            return
        with self._lock:
            if self._columns_at_once(topic, names, ts, columns):
                return
        rows = list(zip(*(np.asarray(c).tolist() for c in columns), strict=True))
        self.signal_series(topic, names, np.asarray(ts).tolist(), rows)

    def _at_once_times(self, ts: Sequence[float]) -> list[int] | None:
        """The log times of samples at sim times ``ts``, or None where one is negative or a periodic write falls
        among them (those are written one by one, each checked)."""
        epoch = self._epoch
        log_times = [round(t * 1e9) + epoch for t in ts]
        if min(log_times) < epoch or max(log_times) >= self._next_periodic_ns:
            return None
        return log_times

    def _series_at_once(self, ts: Sequence[float], rows: Sequence[Sequence[Any]], record: Any) -> bool:
        """signal_series' samples packed and handed to the writer in one call, when no periodic write falls
        among them (nor a negative time, nor a sample its encoder refuses): the same messages, the same
        sequence numbers. False (nothing written) otherwise: the caller writes them one by one."""
        log_times = self._at_once_times(ts)
        if log_times is None or len(rows) != len(ts):
            return False
        seq = self._seq
        try:
            records = [record(seq + k, ns, t, *values)
                       for k, (ns, t, values) in enumerate(zip(log_times, ts, rows, strict=True), start=1)]
        except Exception:  # the one-by-one path writes what comes before it and raises as signal does
            return False
        self._seq = seq + len(records)
        self._writer.add_series(log_times, records)
        return True

    def _columns_at_once(self, topic: str, names: tuple[str, ...], ts: np.ndarray,
                         columns: Sequence[np.ndarray]) -> bool:
        """signal_columns' samples packed as one array (SignalLayout.columns_encoder) and handed to the writer in
        one call, as _series_at_once does for rows; False (nothing written) where that cannot be."""
        entry, encode = self._values.get(topic), self._columns.get(topic)
        if entry is None or encode is None or not (entry[2] is names or entry[2] == names):
            return False
        log_times = self._at_once_times(ts.tolist())
        if log_times is None or len(columns) != len(names):
            return False
        try:
            records = encode(self._seq + 1, np.array(log_times, dtype=np.uint64), ts, *columns)
        except ValueError:  # columns of another shape: row by row, which says what is wrong
            return False
        if self._held:
            self._write_held()
        self._seq += len(records)
        self._writer.add_series(log_times, records)
        return True

    def _signal_values(self, topic: str, t: float, names: tuple[str, ...], values: Sequence[Any]) -> None:
        """``signal`` of one sample given as names and values; registers the values encoder for the batch
        paths (``signals``, ``signal_series``) once the topic's layout is known."""
        if len(names) != len(values):
            _count_mismatch(topic, names, values)
        self.signal(topic, t, **dict(zip(names, values, strict=True)))
        if topic not in self._values:
            self._register_values(topic, names)

    def _register_values(self, topic: str, names: tuple[str, ...]) -> None:
        channel, _ = self._signals[topic]
        layout = self._layouts[topic]
        if tuple(names) == tuple(f.name for f in layout.fields):
            self._values[topic] = (channel, layout.values_encoder(channel, self._firsts[topic]), tuple(names))
            self._columns[topic] = layout.columns_encoder(channel, self._firsts[topic])

    def declare(self, topic: str, names: tuple[str, ...], values: Sequence[Any]) -> None:
        """Fix a signal topic's layout and compile its encoders from an example sample (the names and values
        ``signals`` will be given), writing nothing: what the topic's first sample would do, done before it
        (compiling takes milliseconds, which a real-time loop must not spend mid-flight). A topic already
        known is left as it is; its samples are then written exactly as without the declaration."""
        if len(names) != len(values):
            _count_mismatch(topic, names, values)
        with self._lock:
            if topic in self._signals:
                return
            self._new_signal(topic, dict(zip(names, values, strict=True)))
            self._register_values(topic, tuple(names))

    def declare_pose(self) -> None:
        """Register /vehicle/pose and /tf and check the pose's wire encoder now, writing nothing: the first
        ``pose`` then costs what every later one does."""
        _pose_wire_agrees()
        with self._lock:
            for topic, cls in ((TOPIC_POSE, PoseInFrame), (TOPIC_TF, FrameTransforms)):
                if topic not in self._channels:
                    name, fds = foxglove_schema(cls)
                    self._new_channel(topic, name, fds, {})

    def mavlink(self, t: float, direction: str, raw: bytes) -> None:
        """Raw MAVLink frames received ("in") or sent ("out") by the companion: one frame, or the accepted frames
        of one datagram back to back (the reader splits them again)."""
        topic, ns = self._frame_stamp(direction, t)
        with self._lock:
            if direction == "in" and not self._closed:
                # Held until the next write of any message, so a companion writes what it received after its
                # setpoint is out (off the control loop's latency); the file is the same, message for message.
                self._held.append((ns, t, bytes(raw)))
                return
            if self._held:
                self._write_held()
            self._write_frame(topic, direction, ns, t, raw)

    def write_frame(self, t: float, direction: str, raw: bytes) -> None:
        """``mavlink`` for a caller that writes once its setpoint is out (the held recorder's release): a
        received frame is written now instead of held for the next message, which is where ``mavlink`` would
        have written it, so the file is the same."""
        topic, ns = self._frame_stamp(direction, t)
        with self._lock:
            if self._held:
                self._write_held()
            self._write_frame(topic, direction, ns, t, raw)

    def _frame_stamp(self, direction: str, t: float) -> tuple[str, int]:
        """A frame's topic and log time (ns since the epoch), or a clear error for a bad direction or time."""
        topic = TOPIC_MAVLINK.get(direction)
        if topic is None:
            raise ValueError(f"MAVLink direction must be 'in' or 'out', got {direction!r}")
        ns = round(t * 1e9)
        if ns < 0:
            _negative(t)
        return topic, ns + self._epoch

    def _write_held(self) -> None:
        held, self._held = self._held, []
        for ns, t, raw in held:
            self._write_frame(TOPIC_MAVLINK["in"], "in", ns, t, raw)

    def _write_frame(self, topic: str, direction: str, ns: int, t: float, raw: bytes) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._new_channel(topic, MAVLINK_FRAME_TYPE, mavlink_frame_schema(), {"direction": direction})
        if ns >= self._next_periodic_ns:
            self._periodic(ns)
        self._seq += 1
        self._writer.add_record(channel, ns, mavlink_frame_record(channel, self._seq, ns, t, raw))

    def event(self, t: float, level: int | str | ev.LogLevel, text: str) -> None:
        """A mission event (foxglove.Log on /events); use the texts in spgc_drone.log.events."""
        ns = self._ns(t)
        msg = Log(timestamp=_stamp(ns), level=int(ev.level_of(level)), message=str(text), name="spgc")
        self._foxglove(TOPIC_EVENTS, Log, ns, msg.SerializeToString())

    def pose(self, t: float, p: Sequence[float], q: Sequence[float]) -> None:
        """Vehicle pose: p NED (m), q Hamilton (w, x, y, z) body FRD to world NED. Rate-limited."""
        ns = self._ns(t)
        if ns < self._next_pose_ns:
            return
        self._next_pose_ns = ns + self._pose_interval_ns
        p = np.asarray(p, dtype=float)
        if p.size == 2:  # planar cases (the arm's end effector): z = 0
            p = np.append(p, 0.0)
        w, x, y, z = (float(c) for c in q)
        position, orientation = (float(p[0]), float(p[1]), float(p[2])), (x, y, z, w)
        build = pose_messages if _pose_wire_agrees() else pose_messages_library
        pose, tf = build(ns, WORLD_FRAME, BODY_FRAME, MAP_FRAME, position, orientation)
        self._foxglove(TOPIC_POSE, PoseInFrame, ns, pose)
        self._foxglove(TOPIC_TF, FrameTransforms, ns, tf)

    def transforms(self, t: float, transforms: Sequence[FrameTransform]) -> None:
        """Extra frames on /tf (e.g. the arm's links from forward kinematics), as one FrameTransforms
        message that also carries the map -> world transform. Not rate-limited. Their timestamps, if set,
        are sim time: they are moved onto the log's epoch."""
        ns = self._ns(t)
        moved = []
        for tr in transforms:
            if tr.HasField("timestamp"):
                tr = copy.deepcopy(tr)
                tr.timestamp.CopyFrom(_stamp(self._epoch + tr.timestamp.seconds * 1_000_000_000 + tr.timestamp.nanos))
            moved.append(tr)
        tf = FrameTransforms(transforms=[self._map_transform(ns), *moved])
        self._foxglove(TOPIC_TF, FrameTransforms, ns, tf.SerializeToString())

    def scene(
        self,
        t: float,
        world: Any,
        path_points: np.ndarray | None = None,
        tube: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """Obstacles, world box, planned path and tube (k_lo, k_hi per path point) as foxglove.SceneUpdate;
        re-published once per simulated second from then on."""
        ns = self._ns(t)
        with self._lock:
            if self._held:
                self._write_held()  # before the scene joins the periodic re-publication
        self._scene = build_scene(world, path_points, tube)
        self._publish_scene(ns)

    def close(self) -> None:
        """Finish the file (summary, indexes, footer). Idempotent; also runs at interpreter exit."""
        with self._lock:
            if self._closed:
                return
            try:
                if self._held:
                    self._write_held()
            finally:
                self._closed = True
            try:
                self._writer.finish()
            finally:
                self._stream.close()
                atexit.unregister(self.close)

    # -- internals ----------------------------------------------------------------------------------------
    def _ns(self, t: float) -> int:
        """log_time of sim time t (s): the epoch plus t in ns."""
        ns = round(t * 1e9)
        if ns < 0:
            _negative(t)
        return self._epoch + ns

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"recorder for {self.path} is closed")

    def _new_signal(self, topic: str, fields: Mapping[str, Any]) -> tuple[int, Any]:
        self._check_open()
        if topic in self._channels:
            raise ValueError(f"topic {topic!r} is already used by a non-signal message type")
        layout = SignalLayout.infer(topic, fields)
        channel = self._new_channel(topic, layout.full_name, layout.file_descriptor_set(), {})
        entry = (channel, layout.record_encoder(channel, fields))
        self._signals[topic] = entry
        self._layouts[topic] = layout
        self._firsts[topic] = dict(fields)  # the lengths the packers are built for
        return entry

    def _new_channel(self, topic: str, schema_name: str, schema_data: bytes, metadata: dict[str, str]) -> int:
        self._check_open()
        schema_id = self._writer.register_schema(schema_name, "protobuf", schema_data)
        channel = self._writer.register_channel(topic, "protobuf", schema_id, metadata)
        self._channels[topic] = channel
        return channel

    def _foxglove(self, topic: str, cls: Any, ns: int, data: bytes) -> None:
        with self._lock:
            if self._held:
                self._write_held()
            channel = self._channels.get(topic)
            if channel is None:
                name, fds = foxglove_schema(cls)
                channel = self._new_channel(topic, name, fds, {})
            if ns >= self._next_periodic_ns and topic != TOPIC_SCENE:
                self._periodic(ns)
            self._seq += 1
            self._writer.add_message(channel, ns, data, ns, self._seq)

    def _periodic(self, ns: int) -> None:
        """Once per simulated second: close the chunk (bounds crash loss) and re-publish static content."""
        self._check_open()
        first = self._next_periodic_ns == 0 and self._seq == 0
        self._next_periodic_ns = ns + self._period_ns
        if not first:
            self._writer.flush()
        if self._scene is not None:
            self._stamp_scene(ns)
            self._add_locked(TOPIC_SCENE, SceneUpdate, ns, self._scene.SerializeToString())
        tf = FrameTransforms(transforms=[self._map_transform(ns)])
        self._add_locked(TOPIC_TF, FrameTransforms, ns, tf.SerializeToString())

    def _add_locked(self, topic: str, cls: Any, ns: int, data: bytes) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            name, fds = foxglove_schema(cls)
            channel = self._new_channel(topic, name, fds, {})
        self._seq += 1
        self._writer.add_message(channel, ns, data, ns, self._seq)

    def _publish_scene(self, ns: int) -> None:
        self._stamp_scene(ns)
        self._foxglove(TOPIC_SCENE, SceneUpdate, ns, self._scene.SerializeToString())

    def _stamp_scene(self, ns: int) -> None:
        for entity in self._scene.entities:
            entity.timestamp.CopyFrom(_stamp(ns))

    @staticmethod
    def _map_transform(ns: int, map_frame: str = MAP_FRAME, world: str = WORLD_FRAME) -> FrameTransform:
        # map (ENU) <- world (NED): R = [[0,1,0],[1,0,0],[0,0,-1]], a half turn about (1,1,0)/sqrt(2)
        return FrameTransform(
            timestamp=_stamp(ns),
            parent_frame_id=map_frame,
            child_frame_id=world,
            translation=Vector3(x=0.0, y=0.0, z=0.0),
            rotation=Quaternion(x=_SQRT_HALF, y=_SQRT_HALF, z=0.0, w=0.0),
        )


def pose_messages_library(ns: int, world: str, body: str, map_frame: str, position: tuple[float, float, float],
                          orientation: tuple[float, float, float, float]) -> tuple[bytes, bytes]:
    """posewire.pose_messages through the protobuf library's objects: the definition it must match."""
    px, py, pz = position
    x, y, z, w = orientation
    translation = Vector3(x=px, y=py, z=pz)
    rotation = Quaternion(x=x, y=y, z=z, w=w)
    pose = PoseInFrame(timestamp=_stamp(ns), frame_id=world, pose=Pose(position=translation, orientation=rotation))
    to_map = Recorder._map_transform(ns, map_frame, world)
    to_body = FrameTransform(timestamp=_stamp(ns), parent_frame_id=world, child_frame_id=body,
                             translation=translation, rotation=rotation)
    return pose.SerializeToString(), FrameTransforms(transforms=[to_map, to_body]).SerializeToString()


@functools.cache
def _pose_wire_agrees() -> bool:
    """Whether posewire writes what the installed protobuf writes (zeros of both signs, a NaN, 0 ns and a
    present-day time); checked once."""
    cases = [(0, (0.0, -0.0, 1.5), (-0.0, 0.0, math.nan, 1.0)),
             (1_766_000_000_123_456_789, (-2.5, 1e-300, math.inf), (0.5, -0.5, 0.5, -0.5))]
    return all(pose_messages(ns, WORLD_FRAME, BODY_FRAME, MAP_FRAME, p, q)
               == pose_messages_library(ns, WORLD_FRAME, BODY_FRAME, MAP_FRAME, p, q) for ns, p, q in cases)


def _color(r: float, g: float, b: float, a: float) -> Color:
    return Color(r=r, g=g, b=b, a=a)


def _identity_pose(center: Sequence[float]) -> Pose:
    return Pose(
        position=Vector3(x=float(center[0]), y=float(center[1]), z=float(center[2])),
        orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
    )


def build_scene(
    world: Any, path_points: np.ndarray | None = None, tube: tuple[np.ndarray, np.ndarray] | None = None
) -> SceneUpdate:
    """foxglove.SceneUpdate in frame "world" (NED): entities 'obstacles', 'world_box', 'path', 'tube'."""
    wd = world if isinstance(world, Mapping) else world_to_dict(world)
    forever = Duration(seconds=0, nanos=0)
    entities = [_obstacle_entity(wd, forever)]
    if "bounds_lo" in wd:
        entities.append(_world_box_entity(wd, forever))
    if path_points is not None and len(path_points):
        entities += _path_entities(path_points, tube, forever)
    return SceneUpdate(entities=entities)


def _obstacle_entity(wd: Mapping, forever: Duration) -> SceneEntity:
    obstacles = SceneEntity(frame_id=WORLD_FRAME, id="obstacles", lifetime=forever)
    grey = _color(0.55, 0.45, 0.35, 0.9)
    for ob in wd.get("obstacles", []):
        kind = ob["type"]
        if kind == "box":
            lo, hi = np.asarray(ob["lo"], float), np.asarray(ob["hi"], float)
            size = hi - lo
            obstacles.cubes.append(
                CubePrimitive(
                    pose=_identity_pose((lo + hi) / 2),
                    size=Vector3(x=size[0], y=size[1], z=size[2]),
                    color=grey,
                )
            )
        elif kind == "sphere":
            d = 2.0 * float(ob["radius"])
            obstacles.spheres.append(
                SpherePrimitive(pose=_identity_pose(ob["center"]), size=Vector3(x=d, y=d, z=d), color=grey)
            )
        elif kind == "cylinder":
            d = 2.0 * float(ob["radius"])
            cx, cy = (float(c) for c in ob["center_xy"])
            z_lo, z_hi = float(ob["z_lo"]), float(ob["z_hi"])
            obstacles.cylinders.append(
                CylinderPrimitive(
                    pose=_identity_pose((cx, cy, (z_lo + z_hi) / 2)),
                    size=Vector3(x=d, y=d, z=z_hi - z_lo),
                    bottom_scale=1.0,
                    top_scale=1.0,
                    color=grey,
                )
            )
    return obstacles


def _line(kind: int, thickness: float, color: Color, points: list[Point3] | None = None) -> LinePrimitive:
    """A line in the world frame, its width in metres."""
    return LinePrimitive(type=kind, pose=_identity_pose((0, 0, 0)), thickness=thickness, scale_invariant=False,
                         color=color, points=points or [])


def _world_box_entity(wd: Mapping, forever: Duration) -> SceneEntity:
    lo, hi = np.asarray(wd["bounds_lo"], float), np.asarray(wd["bounds_hi"], float)
    corners = [np.array([x, y, z]) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    edges = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    box = _line(LinePrimitive.LINE_LIST, 0.03, _color(0.6, 0.6, 0.6, 1.0))
    for a, b in edges:
        for c in (corners[a], corners[b]):
            box.points.append(Point3(x=float(c[0]), y=float(c[1]), z=float(c[2])))
    return SceneEntity(frame_id=WORLD_FRAME, id="world_box", lifetime=forever, lines=[box])


def _path_entities(path_points: np.ndarray, tube: tuple[np.ndarray, np.ndarray] | None,
                   forever: Duration) -> list[SceneEntity]:
    pts = np.asarray(path_points, dtype=float)
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    line = _line(LinePrimitive.LINE_STRIP, 0.04, _color(0.1, 0.4, 1.0, 1.0),
                 [Point3(x=p[0], y=p[1], z=p[2]) for p in pts.tolist()])
    out = [SceneEntity(frame_id=WORLD_FRAME, id="path", lifetime=forever, lines=[line])]
    if tube is None:
        return out
    k_lo, k_hi = (np.asarray(k, dtype=float).reshape(len(pts), -1) for k in tube)
    if k_lo.shape[1] == 2:
        k_lo = np.column_stack([k_lo, np.zeros(len(k_lo))])
        k_hi = np.column_stack([k_hi, np.zeros(len(k_hi))])
    step = max(1, math.ceil(len(pts) / _MAX_TUBE_CUBES))
    tube_entity = SceneEntity(frame_id=WORLD_FRAME, id="tube", lifetime=forever)
    cyan = _color(0.2, 0.8, 0.9, 0.15)
    for p, lo_, hi_ in zip(pts[::step], k_lo[::step], k_hi[::step], strict=True):
        size = lo_ + hi_
        tube_entity.cubes.append(
            CubePrimitive(
                pose=_identity_pose(p + (hi_ - lo_) / 2),
                size=Vector3(x=size[0], y=size[1], z=size[2]),
                color=cyan,
            )
        )
    return out + [tube_entity]
