"""The simulator's own flight logs and PX4's log-download protocol over MAVLink.

With ``--log-dir DIR`` every run records what the autopilot streams (everything but the per-step sensor trio)
as a MAVLink telemetry log, ``DIR/sim-<UTC date>-<time>-sys<N>.tlog`` (each frame preceded by its Unix time in
microseconds, 8 bytes big-endian: the format MAVProxy writes and pymavlink, MAVExplorer and QGroundControl read).

Download, as PX4's ``MavlinkLogHandler``: LOG_REQUEST_LIST answers one LOG_ENTRY per log (ids 0..n-1, oldest
first, ``*.tlog`` and ``*.ulg`` in DIR, the current run's included; time_utc from the file's start time);
LOG_REQUEST_DATA streams LOG_DATA chunks of 90 bytes from the requested offset (count 0 at EOF), paced
LOG_DATA_PER_STEP per physics step so a client's socket is not flooded; LOG_REQUEST_END stops a transfer.
Without a log directory the list is empty (one LOG_ENTRY with num_logs 0, as PX4 answers).
"""

from __future__ import annotations

import calendar
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

from sim.autopilot.transport import mavlink

if TYPE_CHECKING:
    from sim.autopilot.transport import Address, Received

M = mavlink
CHUNK = 90
LOG_DATA_PER_STEP = 8
LOG_SUFFIXES = (".tlog", ".ulg")


class LogRecorder:
    """Appends the frames the autopilot queues to a .tlog, stamped with the sim's Unix time."""

    def __init__(self, directory: Path, sysid: int, unix_epoch_us: int) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(unix_epoch_us / 1e6))
        path = directory / f"sim-{stamp}-sys{sysid}.tlog"
        n = 1
        while path.exists():
            path = directory / f"sim-{stamp}-sys{sysid}-{n}.tlog"
            n += 1
        self.path = path
        self._file: BinaryIO | None = path.open("wb")
        self.epoch_us = unix_epoch_us

    def record(self, t: float, frame: bytes) -> None:
        if self._file is not None:
            self._file.write(struct.pack(">Q", self.epoch_us + int(round(t * 1e6))) + frame)

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def _time_utc(path: Path) -> int:
    """Start of a log in Unix seconds: the name's UTC stamp for the simulator's logs, else the file's mtime."""
    parts = path.stem.split("-")
    if len(parts) >= 3 and parts[0] == "sim":
        try:
            return calendar.timegm(time.strptime(parts[1] + parts[2], "%Y%m%d%H%M%S"))
        except ValueError:
            pass
    return int(path.stat().st_mtime)


def _oldest_first(path: Path) -> tuple[int, int, str]:
    """The list's order: start time, then (runs started in the same second) LogRecorder's -N, 0 for none; by
    name alone ``...-sys1-1.tlog`` would come before the ``...-sys1.tlog`` it followed."""
    parts = path.stem.split("-")
    again = int(parts[4]) if len(parts) == 5 and parts[0] == "sim" and parts[4].isdigit() else 0
    return _time_utc(path), again, path.name


@dataclass
class Transfer:
    peer: tuple[int, int]
    addr: Address
    log_id: int
    path: Path
    offset: int
    end: int


class LogServer:
    """LOG_REQUEST_LIST / LOG_REQUEST_DATA / LOG_REQUEST_END for one simulator."""

    def __init__(self, directory: Path | None, recorder: LogRecorder | None) -> None:
        self.directory = directory
        self.recorder = recorder
        self.transfer: Transfer | None = None

    def logs(self) -> list[Path]:
        if self.directory is None or not self.directory.is_dir():
            return []
        files = [p for p in self.directory.iterdir() if p.suffix in LOG_SUFFIXES and p.is_file()]
        return sorted(files, key=_oldest_first)

    def handle(self, rec: Received) -> list[mavlink.MAVLink_message]:
        msg = rec.msg
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mid = msg.get_msgId()
        if self.recorder is not None:
            self.recorder.flush()
        if mid == M.MAVLINK_MSG_ID_LOG_REQUEST_LIST:
            logs = self.logs()
            if not logs:
                return [M.MAVLink_log_entry_message(0, 0, 0, 0, 0)]
            last = len(logs) - 1
            hi = min(int(msg.end), last)
            return [
                M.MAVLink_log_entry_message(i, len(logs), last, _time_utc(logs[i]), logs[i].stat().st_size)
                for i in range(max(int(msg.start), 0), hi + 1)
            ]
        if mid == M.MAVLINK_MSG_ID_LOG_REQUEST_DATA:
            logs = self.logs()
            log_id = int(msg.id)
            if not 0 <= log_id < len(logs):
                return [M.MAVLink_log_data_message(log_id, int(msg.ofs), 0, [0] * CHUNK)]
            path = logs[log_id]
            size = path.stat().st_size
            start = min(int(msg.ofs), size)
            end = min(size, start + int(msg.count))
            self.transfer = Transfer(src, rec.addr, log_id, path, start, end)
            return self._chunks(LOG_DATA_PER_STEP)
        if mid == M.MAVLINK_MSG_ID_LOG_REQUEST_END:
            self.transfer = None
        return []

    def _chunks(self, n: int) -> list[mavlink.MAVLink_message]:
        tr = self.transfer
        if tr is None:
            return []
        out = []
        with tr.path.open("rb") as f:
            f.seek(tr.offset)
            for _ in range(n):
                data = f.read(min(CHUNK, tr.end - tr.offset))
                count = len(data)
                out.append(M.MAVLink_log_data_message(tr.log_id, tr.offset, count, list(data.ljust(CHUNK, b"\0"))))
                tr.offset += count
                if count == 0 or tr.offset >= tr.end:
                    self.transfer = None
                    break
        return out

    def pending(self) -> tuple[Address, list[mavlink.MAVLink_message]] | None:
        """The next paced chunks of a running transfer and where they go."""
        tr = self.transfer
        if tr is None:
            return None
        return tr.addr, self._chunks(LOG_DATA_PER_STEP)


def log_server(log_dir: str | None, sysid: int, unix_epoch_us: int) -> LogServer:
    """The LogServer of a run: recording into log_dir (and serving it), or serving nothing."""
    if log_dir is None:
        return LogServer(None, None)
    directory = Path(log_dir)
    return LogServer(directory, LogRecorder(directory, sysid, unix_epoch_us))


LOG_IDS = frozenset(
    {M.MAVLINK_MSG_ID_LOG_REQUEST_LIST, M.MAVLINK_MSG_ID_LOG_REQUEST_DATA, M.MAVLINK_MSG_ID_LOG_REQUEST_END}
)
