"""The log's container work in a process of its own: ``PipedWriter`` takes FastMcapWriter's calls and sends
them down a pipe to a writer process that makes them, in the same order, on a FastMcapWriter: the same file.

Why: the recorder packs each message into its MCAP record in the control loop (one ``struct`` call), but
keeping the records in time order, indexing them per channel, compressing each chunk and writing it is work
that no command waits for. In a lockstep flight the companion and the simulator share one CPU, so all of it
was on the flight's clock, with about a millisecond at every chunk, and the open chunk's quarter megabyte of
records was held in the flight's memory. The writer process runs on the other CPUs (``cpus``), at the nice
value it inherits, never under a real-time policy. And a flight process that dies, however it dies, leaves
the writer process to finish its file.

The pipe carries MCAP's own record framing (an opcode byte, a 64-bit length, the content): Message records as
the recorder packed them, ``batch`` at a time (one write a quarter second of a 1 kHz flight; at least once a
simulated second, with the recorder's flush), and one private opcode for every other call (pickled name and
arguments). The writer process ends the file when the pipe closes, whether by ``finish`` or because the
flight process died: a killed flight leaves a whole, indexed file of what reached the pipe (all but at most
``batch`` records). It runs in a session of its own, so the terminal's Ctrl-C, which the flight answers by
landing, does not end it.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import pickle
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Collection
from typing import Any, BinaryIO

from spgc_drone.log.container import (
    MESSAGE_HEADER_SIZE,
    FastMcapWriter,
    Ids,
    check_metadata,
    message_record,
)

CALL = 0x80
"""The pipe's opcode for a call other than a message (MCAP keeps 0x80-0xFF for private records)."""
_UNIT = struct.Struct("<BQ")  # a record's opcode and content length, as in MCAP
_LOG_TIME_AT = struct.Struct("<Q")  # a Message record's log_time: at byte 15
_CALLS = frozenset({"start", "register_schema", "register_channel", "add_metadata", "add_attachment", "flush",
                    "finish"})
PIPE_BYTES = 1 << 20
"""The pipe's capacity asked for (Linux): about 0.7 s of a 1 kHz flight's log (three batches) before a slow
writer process holds the flight back."""
FINISH_TIMEOUT_S = 120.0


class WriterProcessError(RuntimeError):
    """The writer process failed or went away: what it said, and its exit code."""


class PipedWriter:
    """FastMcapWriter's interface for the recorder; the file is written by a child process.

    Errors a FastMcapWriter raises for its caller's input (an unregistered channel, a time out of range,
    metadata that is not str to str) are raised here, at the call. When the writer process fails (a full disk,
    a kill), the next write to the pipe says so on stderr and sets ``failure``; the records from then on are
    dropped, so the loop that records is not stopped by its log, and ``finish`` raises WriterProcessError. The
    file then ends where the writer process stopped: a truncated log, which the report fails as such."""

    def __init__(self, stream: BinaryIO, chunk_size: int = 256 * 1024, compression: str = "zstd",
                 cpus: Collection[int] | None = None, batch: int = 2048) -> None:
        if compression not in ("zstd", "lz4", ""):
            raise ValueError(f"compression must be 'zstd', 'lz4' or '' (none), got {compression!r}")
        stream.flush()
        fd = stream.fileno()
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "spgc_drone.log.pipewriter", str(fd), str(chunk_size), compression or "none"],
            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, pass_fds=(fd,),
            bufsize=0, start_new_session=True)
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
        self._ids = Ids()
        self._out: list[bytes] = []
        self._batch = batch
        self._count = 0
        self._now = 0
        self._finished = False
        self.cpu_s: float | None = None  # the writer process's CPU time (user + system), once it has ended
        self.failure = ""  # why the writer process ended early: the records since are dropped

    # -- the hot path: a record is one append ------------------------------------------------------------
    def add_record(self, channel_id: int, log_time: int, record: bytes) -> None:
        if not 0 < channel_id <= self._ids.channels:
            raise ValueError(f"message on unregistered channel {channel_id}")
        if log_time > self._now:
            self._now = log_time
        self._count += 1
        out = self._out
        out.append(record)
        if len(out) >= self._batch:
            self._send()

    def add_records(self, log_time: int, records: list[bytes]) -> None:
        if log_time > self._now:
            self._now = log_time
        self._count += len(records)
        out = self._out
        out += records
        if len(out) >= self._batch:
            self._send()

    def add_series(self, log_times: list[int], records: list[bytes]) -> None:
        self.add_records(max(log_times), records)  # the writer process orders them, as FastMcapWriter does

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int) -> None:
        """FastMcapWriter.add_message is add_record of the record it packs (a late one clamped there alike)."""
        self.add_record(channel_id, log_time, message_record(channel_id, log_time, data, publish_time, sequence))

    # -- the rest: calls made in the writer process ------------------------------------------------------
    def start(self, profile: str = "", library: str = "spgc-drone") -> None:
        self._call("start", profile, library)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id, _ = self._ids.schema(name, encoding, data)
        self._call("register_schema", name, encoding, bytes(data), schema_id)
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        channel_id = self._ids.channel()
        self._call("register_channel", topic, message_encoding, schema_id, dict(metadata or {}), channel_id)
        return channel_id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        check_metadata(name, data)
        self._call("add_metadata", name, dict(data))

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time: int = 0, create_time: int = 0) -> None:
        self._call("add_attachment", name, media_type, bytes(data), log_time, create_time)

    def flush(self) -> None:
        """The open chunk's older messages to disk, as FastMcapWriter.flush, once the writer process reads this."""
        self._call("flush")
        self._send()

    def finish(self) -> None:
        """Write the summary and the footer, and wait for the writer process to end. Idempotent."""
        if self._finished:
            return
        self._finished = True
        try:
            self._call("finish")
            self._send()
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

    @property
    def message_count(self) -> int:
        return self._count

    @property
    def last_time(self) -> int:
        """Latest log_time added so far (ns)."""
        return self._now

    def _call(self, name: str, *args: Any) -> None:
        content = pickle.dumps((name, args), protocol=pickle.HIGHEST_PROTOCOL)
        self._out.append(_UNIT.pack(CALL, len(content)) + content)

    def _send(self) -> None:
        if not self._out:
            return
        data = memoryview(b"".join(self._out))
        self._out = []
        if self.failure:
            return  # the log ended with the writer process; the loop that records goes on
        try:
            while data:
                data = data[os.write(self._pipe, data):]
        except BrokenPipeError:
            self.failure = self._failure(self._reap(FINISH_TIMEOUT_S))
            print(f"log: {self.failure}; the log ends here, the flight goes on", file=sys.stderr, flush=True)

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


def serve(source_fd: int, writer: FastMcapWriter) -> None:
    """Make the calls the pipe carries on ``writer`` until it closes, then finish the file (also after a
    failed call: the file then holds what came before it)."""
    pending = b""
    try:
        while True:
            block = os.read(source_fd, PIPE_BYTES)
            if not block:
                break
            data = pending + block if pending else block
            pending = data[apply_units(data, writer):]
        if pending:
            print(f"log writer: the pipe closed inside a record ({len(pending)} bytes dropped)", file=sys.stderr)
    finally:
        writer.finish()


def apply_units(data: bytes, writer: FastMcapWriter) -> int:
    """Make the calls of the whole units in ``data`` on ``writer``; the offset of the first incomplete one.
    Consecutive messages of one log time (a step's topics) go in one ``add_records``, which writes what
    ``add_record`` of each in turn writes."""
    pos, n = 0, len(data)
    unit, at = _UNIT.unpack_from, _LOG_TIME_AT.unpack_from
    run: list[bytes] = []  # messages of one log time, not yet added
    run_time = -1
    while pos + 9 <= n:
        opcode, length = unit(data, pos)
        end = pos + 9 + length
        if end > n:
            break
        if opcode == 5 and length >= MESSAGE_HEADER_SIZE - 9:
            (log_time,) = at(data, pos + 15)
            if log_time != run_time and run:
                writer.add_records(run_time, run)
                run = []
            run_time = log_time
            run.append(data[pos:end])
        else:
            if run:
                writer.add_records(run_time, run)
                run = []
            if opcode != CALL:
                raise ValueError(f"log writer: unexpected record (opcode {opcode:#x}, {length} bytes) at {pos}")
            _apply_call(writer, *pickle.loads(data[pos + 9:end]))
        pos = end
    if run:
        writer.add_records(run_time, run)
    return pos


def _apply_call(writer: FastMcapWriter, name: str, args: tuple) -> None:
    if name not in _CALLS:
        raise ValueError(f"log writer: unknown call {name!r}")
    if name in ("register_schema", "register_channel"):
        *given, expected = args
        got = getattr(writer, name)(*given)
        if got != expected:
            raise ValueError(f"log writer: {name} gave id {got}, the recorder counted {expected}")
        return
    getattr(writer, name)(*args)


def main(argv: list[str]) -> int:
    """``python -m spgc_drone.log.pipewriter FD CHUNK_SIZE COMPRESSION``: calls on stdin, the file on FD."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the flight's to answer; this process ends with its pipe
    with contextlib.suppress(AttributeError, OSError):
        # Inherited from a real-time flight (SCHED_RR): a chunk's compression must never hold its CPU from the
        # control loop, so the file is written under the normal policy, at the nice value inherited.
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    fd, chunk_size, compression = int(argv[0]), int(argv[1]), argv[2]
    with os.fdopen(fd, "wb") as stream:
        serve(sys.stdin.fileno(), FastMcapWriter(stream, chunk_size=chunk_size,
                                               compression="" if compression == "none" else compression))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
