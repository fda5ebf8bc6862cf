"""Fuzz: >= 100 000 random and mutated frames at a flying simulator; it keeps flying its offboard setpoint.

The fuzzer never sends a well-formed *valid* flight command for this vehicle (that would be a legitimate
request): it sends random bytes, bit-flipped frames (CRC-16 catches every 1-3 bit error), truncated and
length-mangled harmless frames, unknown message ids, messages for other sysids, NaN/inf/out-of-range setpoints
and floods of harmless commands. The legitimate client streams its position setpoint at 20 Hz throughout.
"""

from __future__ import annotations

import math
import random
import re
import socket
import struct
import threading
import time

from sim.autopilot.client import MavClient, SimProcess
from sim.autopilot.transport import LinkStats, mavlink, split_frames

M = mavlink
NAN, INF = math.nan, math.inf
TARGET = (0.0, 0.0, -2.0)
N_FRAMES = 100_000


def _enc(sysid=200, compid=1):
    return M.MAVLink(None, srcSystem=sysid, srcComponent=compid)


def _bad_value(rng: random.Random) -> float:
    return rng.choice([NAN, INF, -INF, 1e30, -1e30, 3.4e38, 1e7])


def _dangerous_frames(enc) -> list[bytes]:
    """Valid frames that would change the flight if delivered intact; only sent bit-flipped or to sysid 42."""
    out = []
    for target in (1, 42):
        out += [
            M.MAVLink_command_long_message(target, 1, 400, 0, 0, 21196, *[NAN] * 5).pack(enc),  # kill
            M.MAVLink_command_long_message(target, 1, 21, 0, *[NAN] * 7).pack(enc),  # land
            M.MAVLink_command_long_message(target, 1, 176, 0, 129, 4, 5, *[NAN] * 4).pack(enc),  # RTL
            M.MAVLink_set_position_target_local_ned_message(
                0, target, 1, 1, 2552, 30, 30, -10, 0, 0, 0, 0, 0, 0, 0, 0
            ).pack(enc),
            M.MAVLink_set_actuator_control_target_message(0, 0, target, 1, [0, 0, 0, 0, 0, 0, 0, 0]).pack(enc),
        ]
    return out


def _bit_flip(frame: bytes, rng: random.Random) -> bytes:
    b = bytearray(frame)
    # Distinct bits (two flips of one bit would give the valid frame back); keep STX so the CRC is checked.
    for bit in rng.sample(range(8, 8 * len(b)), rng.randint(1, 3)):
        b[bit // 8] ^= 1 << (bit % 8)
    return bytes(b)


def _harmless_valid(enc, rng: random.Random) -> bytes:
    kind = rng.randrange(8)
    if kind == 0:
        return M.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, rng.choice([1, 8, 5, 99]), rng.randrange(4096), _bad_value(rng), 0, -2, 0, 0, 0, 0, 0, 0, 0, 0
        ).pack(enc)
    if kind == 1:
        return M.MAVLink_set_attitude_target_message(
            0, 1, 1, 7, [_bad_value(rng), 0, 0, 0], 0, 0, 0, rng.choice([NAN, 2.0, -1.0])
        ).pack(enc)
    if kind == 2:
        return M.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [_bad_value(rng)] * 4 + [0] * 4).pack(enc)
    if kind == 3:  # harmless command flood for us
        cmd = rng.choice([31000, 31001, 512, 511, 400])
        p = [NAN] * 7 if cmd == 400 else [rng.choice([9999.0, NAN]), NAN, NAN, NAN, NAN, NAN, NAN]
        return M.MAVLink_command_long_message(1, 1, cmd, rng.randrange(256), *p).pack(enc)
    if kind == 4:  # valid messages for another vehicle
        return M.MAVLink_command_long_message(rng.randrange(2, 255), 1, 400, 0, 0, 21196, *[NAN] * 5).pack(enc)
    if kind == 5:
        return M.MAVLink_param_set_message(1, 1, b"NOT_A_PARAM_%d" % rng.randrange(99), 1.0, 9).pack(enc)
    if kind == 6:  # an unknown message id with a well-formed header
        payload = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
        msgid = rng.choice([9999, 50000, 200, 13])
        head = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, 200, 1, msgid & 0xFFFF, msgid >> 16)
        return head + payload + b"\x00\x00"
    return M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(enc)


def _fuzz_frame(enc, dangerous: list[bytes], rng: random.Random) -> bytes:
    r = rng.random()
    if r < 0.25:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 120)))
    if r < 0.45:
        return _bit_flip(rng.choice(dangerous), rng)
    if r < 0.55:
        f = _harmless_valid(enc, rng)
        return f[: rng.randrange(1, len(f))]  # truncated
    if r < 0.62:
        f = bytearray(_harmless_valid(enc, rng))
        f[1] = rng.randrange(256)  # mangled length
        return bytes(f)
    if r < 0.67:
        return rng.choice(dangerous[5:])  # valid but for sysid 42
    return _harmless_valid(enc, rng)


def _sync(fuzz: socket.socket, port: int, enc, token: int) -> None:
    fuzz.sendto(M.MAVLink_ping_message(token, 0, 0, 0).pack(enc), ("127.0.0.1", port))
    decoder = M.MAVLink(None)
    deadline = time.monotonic() + 10.0
    fuzz.settimeout(1.0)
    while time.monotonic() < deadline:
        try:
            data = fuzz.recv(65536)
        except TimeoutError:
            continue
        for frame in split_frames(data, LinkStats()):
            try:
                msg = decoder.decode(bytearray(frame))
            except M.MAVError:
                continue
            if msg.get_type() == "PING" and msg.time_usec == token:
                return
    raise AssertionError("the simulator stopped answering PING during the fuzz")


class Streamer(threading.Thread):
    def __init__(self, client: MavClient) -> None:
        super().__init__(daemon=True)
        self.client = client
        self.stop_event = threading.Event()

    def run(self) -> None:
        enc = _enc(255, 190)
        msg = M.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 2552, *TARGET, 0, 0, 0, 0, 0, 0, 0, 0)
        while not self.stop_event.wait(0.05):
            self.client.send_raw(msg.pack(enc))


def test_sim_keeps_flying_its_setpoint_through_100k_fuzzed_frames():
    rng = random.Random(1234)
    sim = SimProcess()
    sim.start()
    streamer = None
    try:
        gcs = MavClient(sim.client_port, sim.sim_port)
        gcs.wait_type("HEARTBEAT", 10.0)
        streamer = Streamer(gcs)
        streamer.start()
        time.sleep(0.3)
        assert gcs.command(400, [1]) == 0
        assert gcs.command(176, [129, 6, 0]) == 0
        deadline = time.monotonic() + 10
        while True:
            m = gcs.wait_type("LOCAL_POSITION_NED", 2.0)
            if abs(m.z - TARGET[2]) < 0.1 and math.hypot(m.vx, m.vy) < 0.1 and abs(m.vz) < 0.1:
                break
            assert time.monotonic() < deadline, f"did not reach the setpoint: {m}"

        fuzz = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        fuzz.bind(("127.0.0.1", 0))
        enc = _enc()
        dangerous = _dangerous_frames(enc)
        sent_frames = sent_datagrams = 0
        worst = 0.0
        t_end = time.monotonic() + 60
        while sent_frames < N_FRAMES and time.monotonic() < t_end:
            batch = [_fuzz_frame(enc, dangerous, rng) for _ in range(rng.randint(1, 30))]
            fuzz.sendto(b"".join(batch), ("127.0.0.1", sim.sim_port))
            sent_frames += len(batch)
            sent_datagrams += 1
            if sent_datagrams % 40 == 0:
                # Flow control: a PING is answered only after everything queued before it was parsed, so
                # the fuzz never overruns the socket buffer (the frames really reach the parser).
                _sync(fuzz, sim.sim_port, enc, sent_datagrams)
                for msg in gcs.recv(0.0):
                    if msg.get_type() == "LOCAL_POSITION_NED":
                        worst = max(worst, math.dist((msg.x, msg.y, msg.z), TARGET))
        fuzz.close()
        assert sent_frames >= N_FRAMES

        # Still armed, still in offboard, still on its setpoint.
        hb = gcs.wait_type("HEARTBEAT", 3.0, lambda m: m.get_srcComponent() == 1)
        assert hb.base_mode & 128 and hb.custom_mode == 393216
        m = gcs.wait_type("LOCAL_POSITION_NED", 2.0)
        assert math.dist((m.x, m.y, m.z), TARGET) < 0.15
        assert worst < 0.3, f"the vehicle wandered {worst:.2f} m during the fuzz"
    finally:
        if streamer is not None:
            streamer.stop_event.set()
            streamer.join()
        sim.stop()
    line = sim.output.strip().splitlines()[-1]
    print(line, f"(sent {sent_frames} frames in {sent_datagrams} datagrams)")
    got = re.search(
        r"datagrams (\d+), frames (\d+), bad (\d+), unknown (\d+), not for us (\d+), "
        r"rejected setpoints (\d+).*handler errors (\d+)",
        line,
    )
    assert got, sim.output
    datagrams, frames, bad, unknown, not_for_us, rejected, errors = map(int, got.groups())
    assert datagrams >= 0.95 * sent_datagrams, line  # the fuzz really reached the parser
    assert bad > 0.3 * N_FRAMES and unknown > 0 and not_for_us > 0 and rejected > 0.05 * N_FRAMES, line
    assert errors == 0, line
