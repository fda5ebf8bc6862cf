"""The run's recorder in a process of its own: ``RecorderProcess`` takes the Recorder's calls and sends them down a
pipe to a writer process that makes them, in the same order, on a Recorder: the same file.

Why: everything a recorder does with a sample (fixing its time and sequence number, packing its MCAP record,
holding the received frames, the once-a-second re-publications, ordering, indexing and compressing the chunks,
writing them) is work no command waits for. In a lockstep flight the companion and the simulator share one CPU,
so all of it was on the flight's clock, about a sixth of the companion's step. Here a call is an append to a list;
the list is pickled once a batch (``batch`` calls, about a sixth of a second of a 1 kHz flight; at least every
half second of wall time, and at once for an event) and written to the pipe. The writer process runs on the
other CPUs (``cpus``), at the nice value it inherits, never under a real-time policy. And a flight process that
dies, however it dies, leaves the writer process to finish its file.

The calls' arguments are pickled when their batch is sent, not when they are made: a caller passes values that
nothing changes afterwards (bytes, tuples, floats, strings, the lists and arrays of one step's output), as the
flight does. A Recorder's own checks of its input (a negative time, a sample whose fields do not match its topic)
run in the writer process: a call that fails there ends the file at the calls before it, and the recording
process learns it at its next batch (``failure``) and at ``close`` (WriterProcessError), as for a writer process
that dies.

The pipe carries units framed as MCAP frames a record (an opcode byte, a 64-bit length, the content), with one
private opcode: a pickled batch of calls, each ``(name, args, keywords or None)``. The first call opens the
Recorder. The writer process closes the Recorder when the pipe closes, whether by ``close`` or because the
recording process died: a killed flight leaves a whole, indexed file of what reached the pipe. It runs in a
session of its own, so the terminal's Ctrl-C, which the flight answers by landing, does not end it.
"""

from __future__ import annotations

import atexit
import contextlib
import fcntl
import os
import pickle
import signal
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from spgc_drone.log.recorder import Recorder, new_log_file

CALLS = 0x80
"""The pipe's opcode for a batch of calls (MCAP keeps 0x80-0xFF for private records)."""
_UNIT = struct.Struct("<BQ")  # a unit's opcode and content length, as MCAP frames a record
_OPEN = "open"
_FORWARDED = frozenset({"signal", "signals", "signal_series", "signal_columns", "declare", "declare_pose", "mavlink",
                        "write_frame", "event", "pose", "transforms", "scene", "ended_by"})
_OPTIONS = frozenset({"chunk_size", "compression", "pose_rate_hz", "republish_period"})
PIPE_BYTES = 1 << 20
"""The pipe's capacity asked for (Linux): about four batches before a slow writer process holds the flight back."""
BATCH_CALLS = 512
BATCH_WALL_S = 0.5
FINISH_TIMEOUT_S = 120.0


class WriterProcessError(RuntimeError):
    """The writer process failed or went away: what it said, and its exit code."""


class RecorderProcess:
    """The Recorder's interface; the file is written by a Recorder in a child process (see the module docstring).

    ``path`` and ``unix_epoch_ns`` are known here; ``writer_cpu_s`` once closed. When the writer process fails (a
    full disk, a kill, a call it refused), the next batch says so on stderr and sets ``failure``; the calls from
    then on are dropped, so the loop that records is not stopped by its log, and ``close`` raises
    WriterProcessError. The file then ends where the writer process stopped: a truncated log, which the report
    fails as such."""

    def __init__(self, path: Path, stream: BinaryIO, metadata: Mapping[str, Any], *,
                 cpus: Collection[int] | None = None, batch: int = BATCH_CALLS, unix_epoch_ns: int | None = None,
                 **options: Any) -> None:
        unknown = set(options) - _OPTIONS
        if unknown:
            raise TypeError(f"RecorderProcess: unknown options {sorted(unknown)} (known: {sorted(_OPTIONS)})")
        if options.get("compression", "lz4") not in ("zstd", "lz4", ""):
            raise ValueError(f"compression must be 'zstd', 'lz4' or '' (none), got {options['compression']!r}")
        self.path = Path(path)
        self.unix_epoch_ns = int(unix_epoch_ns) if unix_epoch_ns is not None else time.time_ns()
        stream.flush()
        fd = stream.fileno()
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "spgc_drone.log.recorder_process", str(fd)], stdin=subprocess.PIPE,
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, pass_fds=(fd,), bufsize=0, start_new_session=True)
        finally:
            stream.close()  # the writer process has its own descriptor of the file
        self.pid = self._proc.pid
        assert self._proc.stdin is not None  # stdin=PIPE
        self._stdin = self._proc.stdin
        self._pipe = self._stdin.fileno()
        with contextlib.suppress(OSError, AttributeError):  # a smaller pipe only holds the flight back sooner
            fcntl.fcntl(self._pipe, fcntl.F_SETPIPE_SZ, PIPE_BYTES)
        if cpus:
            with contextlib.suppress(OSError):  # off the flight's CPU where it has one of its own
                os.sched_setaffinity(self.pid, set(cpus))
        self.cpus = tuple(sorted(os.sched_getaffinity(self.pid))) if hasattr(os, "sched_getaffinity") else ()
        self._lock = threading.Lock()
        self._batch = batch
        self._calls: list[tuple[str, tuple, dict[str, Any] | None]] = []
        self._sent_at = time.monotonic()
        self._closed = False
        self.cpu_s: float | None = None  # the writer process's CPU time (user + system), once it has ended
        self.failure = ""  # why the writer process ended early: the calls since are dropped
        opened = {**options, "unix_epoch_ns": self.unix_epoch_ns, "writer_cpus": list(self.cpus)}
        self._put(_OPEN, (str(self.path), dict(metadata), opened))
        self._send()  # the file's header and metadata written at once, before the first sample
        atexit.register(self.close)

    @classmethod
    def create(cls, log_dir: str | Path, mission_name: str, metadata: Any = None, **options: Any) -> RecorderProcess:
        """Recorder.create's file and metadata, recorded by a writer process (options: ``cpus``, ``batch`` and
        Recorder.create's)."""
        return cls(*new_log_file(log_dir, mission_name, metadata), **options)

    def __enter__(self) -> RecorderProcess:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc is not None and not self._closed:
            self.ended_by(repr(exc))
        self.close()

    @property
    def writer_cpu_s(self) -> float | None:
        """The CPU time the writer process spent on the file, once closed."""
        return self.cpu_s

    # -- the Recorder's calls: each one an append ----------------------------------------------------------
    def signal(self, topic: str, t: float, **fields: Any) -> None:
        self._put("signal", (topic, t), fields)

    def signals(self, t: float, *samples: tuple[str, tuple[str, ...], Sequence[Any]]) -> None:
        self._put("signals", (t, *samples))

    def signal_series(self, topic: str, names: tuple[str, ...], ts: Sequence[float],
                      rows: Sequence[Sequence[Any]]) -> None:
        self._put("signal_series", (topic, names, ts, rows))

    def signal_columns(self, topic: str, names: tuple[str, ...], ts: np.ndarray, columns: Sequence[np.ndarray]) -> None:
        self._put("signal_columns", (topic, names, ts, columns))

    def declare(self, topic: str, names: tuple[str, ...], values: Sequence[Any]) -> None:
        self._put("declare", (topic, names, values))

    def declare_pose(self) -> None:
        self._put("declare_pose", ())

    def mavlink(self, t: float, direction: str, raw: bytes) -> None:
        self._put("mavlink", (t, direction, raw))

    def write_frame(self, t: float, direction: str, raw: bytes) -> None:
        self._put("write_frame", (t, direction, raw))

    def pose(self, t: float, p: Sequence[float], q: Sequence[float]) -> None:
        self._put("pose", (t, p, q))

    def transforms(self, t: float, transforms: Sequence[Any]) -> None:
        self._put("transforms", (t, transforms))

    def event(self, t: float, level: Any, text: str) -> None:
        """Recorder.event, sent at once with what came before it: an event is what a killed flight's log must
        not lose."""
        self._put("event", (t, level, text))
        self._send()

    def scene(self, t: float, world: Any, path_points: np.ndarray | None = None,
              tube: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self._put("scene", (t, world, path_points, tube))

    def ended_by(self, what: str) -> None:
        self._put("ended_by", (what,))

    def close(self) -> None:
        """Finish the file (the writer process closes its Recorder) and wait for the writer process to end.
        Idempotent; also runs at interpreter exit."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            atexit.unregister(self.close)
            try:
                self._send_locked()
            finally:
                with contextlib.suppress(OSError):
                    self._stdin.close()
        try:
            if self.failure:
                raise WriterProcessError(self.failure)
            code = self._reap(FINISH_TIMEOUT_S)
            if code is None:
                self._proc.kill()
                self._proc.wait()
                raise WriterProcessError(f"the log writer process did not finish within {FINISH_TIMEOUT_S:.0f} s")
            if code != 0:
                raise WriterProcessError(self._failure(code))
        finally:
            if self._proc.stderr is not None:
                self._proc.stderr.close()

    # -- the pipe ------------------------------------------------------------------------------------------
    def _put(self, name: str, args: tuple, keywords: dict[str, Any] | None = None) -> None:
        with self._lock:
            if self._closed:
                raise RuntimeError(f"recorder for {self.path} is closed")
            calls = self._calls
            calls.append((name, args, keywords))
            if len(calls) >= self._batch or time.monotonic() - self._sent_at >= BATCH_WALL_S:
                self._send_locked()

    def _send(self) -> None:
        with self._lock:
            self._send_locked()

    def _send_locked(self) -> None:
        calls, self._calls = self._calls, []
        self._sent_at = time.monotonic()
        if not calls or self.failure:
            return  # the log ended with the writer process; the loop that records goes on
        try:
            content = pickle.dumps(calls, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # an argument that cannot cross (a lambda, a lock): that call is said and left out
            content = pickle.dumps(_sendable(calls), protocol=pickle.HIGHEST_PROTOCOL)
        data = memoryview(_UNIT.pack(CALLS, len(content)) + content)
        try:
            while data:
                data = data[os.write(self._pipe, data):]
        except BrokenPipeError:
            self.failure = self._failure(self._reap(FINISH_TIMEOUT_S))
            print(f"log: {self.failure}; the log ends here, the flight goes on", file=sys.stderr, flush=True)

    def _reap(self, timeout: float) -> int | None:
        """Wait for the writer process to end (its exit code, None after ``timeout`` s), and keep the CPU time it
        spent (``cpu_s``): wait4 gives the one child's, where the process's children total holds them all."""
        deadline = time.monotonic() + timeout
        while self._proc.returncode is None:
            try:
                pid, status, usage = os.wait4(self.pid, os.WNOHANG)
            except ChildProcessError:  # reaped elsewhere: its code, without its CPU time
                return self._proc.wait()
            if pid == self.pid:
                self._proc.returncode = os.waitstatus_to_exitcode(status)
                self.cpu_s = usage.ru_utime + usage.ru_stime
            elif time.monotonic() > deadline:
                return None
            else:
                time.sleep(0.005)
        return self._proc.returncode

    def _failure(self, code: int | None) -> str:
        if code is None:
            return f"the log writer process closed its pipe and did not end within {FINISH_TIMEOUT_S:.0f} s"
        lines: list[str] = []
        if self._proc.stderr is not None:
            with contextlib.suppress(OSError, ValueError):
                lines = self._proc.stderr.read().decode(errors="replace").strip().splitlines()
        said = lines[-1] if lines else ""
        how = f"killed by signal {-code}" if code < 0 else f"exit code {code}"
        return f"the log writer process ended ({how})" + (f": {said}" if said else "")


def _sendable(calls: list) -> list:
    """The calls whose arguments pickle; each other one is said on stderr, with why."""
    out = []
    for call in calls:
        try:
            pickle.dumps(call, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:
            print(f"log: Recorder.{call[0]} left out of the log: its arguments cannot be sent to the writer process "
                  f"({type(exc).__name__}: {exc})", file=sys.stderr, flush=True)
            continue
        out.append(call)
    return out


# -- the writer process --------------------------------------------------------------------------------------
def serve(source_fd: int, stream: BinaryIO) -> None:
    """Make the calls the pipe carries on a Recorder of ``stream`` until it closes, then close it (also after a
    failed call: the file then holds what came before it)."""
    pending = b""
    holder: list[Recorder] = []
    try:
        while True:
            block = os.read(source_fd, PIPE_BYTES)
            if not block:
                break
            data = pending + block if pending else block
            pending = data[apply_units(data, stream, holder):]
        if pending:
            print(f"log writer: the pipe closed inside a batch ({len(pending)} bytes dropped)", file=sys.stderr)
    finally:
        if holder:
            holder[0].close()
        else:
            stream.close()


def apply_units(data: bytes, stream: BinaryIO, holder: list[Recorder]) -> int:
    """Make the calls of the whole units in ``data``, on the Recorder in ``holder`` (the first call, ``open``,
    puts it there); the offset of the first incomplete unit."""
    pos, n = 0, len(data)
    unit = _UNIT.unpack_from
    while pos + _UNIT.size <= n:
        opcode, length = unit(data, pos)
        end = pos + _UNIT.size + length
        if end > n:
            break
        if opcode != CALLS:
            raise ValueError(f"log writer: unexpected unit (opcode {opcode:#x}, {length} bytes) at {pos}")
        for name, args, keywords in pickle.loads(data[pos + _UNIT.size:end]):
            _apply_call(stream, holder, name, args, keywords or {})
        pos = end
    return pos


def _apply_call(stream: BinaryIO, holder: list[Recorder], name: str, args: tuple, keywords: dict[str, Any]) -> None:
    if not holder:
        if name != _OPEN:
            raise ValueError(f"log writer: the first call must open the recorder, got {name!r}")
        path, metadata, options = args
        holder.append(Recorder(Path(path), stream, metadata, **options))
        return
    if name not in _FORWARDED:
        raise ValueError(f"log writer: unknown call {name!r}")
    getattr(holder[0], name)(*args, **keywords)


def main(argv: list[str]) -> int:
    """``python -m spgc_drone.log.recorder_process FD``: calls on stdin, the file on FD."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the flight's to answer; this process ends with its pipe
    with contextlib.suppress(AttributeError, OSError):
        # Inherited from a real-time flight (SCHED_RR): a chunk's compression must never hold its CPU from the
        # control loop, so the file is written under the normal policy, at the nice value inherited.
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    serve(sys.stdin.fileno(), os.fdopen(int(argv[0]), "wb"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
