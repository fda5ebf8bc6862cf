"""The companion's MAVLink link over real UDP sockets: URLs, other systems ignored and counted, noise."""

import socket

import pytest

from spgc_drone.companion.codec import mavlink
from spgc_drone.companion.link import LinkError, MavlinkLink, parse_url


def test_urls_parse_and_bad_ones_say_what_was_expected():
    assert parse_url("udpin://127.0.0.1:14540") == ("udpin", "127.0.0.1", 14540)
    assert parse_url("udpout://localhost:14580") == ("udpout", "localhost", 14580)
    assert parse_url("tcp:127.0.0.1:5760")[0] == "mavutil"
    with pytest.raises(LinkError, match="udpin://HOST:PORT"):
        parse_url("udpin://127.0.0.1")


def test_frames_from_another_system_and_garbage_are_ignored_and_counted():
    link = MavlinkLink("udpin://127.0.0.1:0", target_system=1)
    port = link.local_port
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for sysid in (1, 2, 1, 7):
                enc = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
                s.sendto(enc.heartbeat_encode(2, 12, 1, 0, 4).pack(enc), ("127.0.0.1", port))
            s.sendto(b"\xfd\x09garbage-not-mavlink", ("127.0.0.1", port))
            msgs = []
            for _ in range(20):
                msgs += link.receive(0.05)
                if link.stats.other_system == 2 and link.stats.bad_frames >= 1 and len(msgs) == 2:
                    break
        assert [m.get_srcSystem() for m in msgs] == [1, 1]
        assert link.stats.other_system == 2
        assert link.stats.bad_frames >= 1
        assert link.connected  # it learned where to reply from a valid frame of its system
    finally:
        link.close()


def test_sequence_numbers_count_every_frame_and_mavutil_sees_no_loss():
    """MAVLink numbers each frame a component sends (mod 256); a receiver counts gaps as lost frames."""
    from pymavlink import mavutil

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    receiver = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=1, source_component=1)
    link = MavlinkLink(f"udpout://127.0.0.1:{port}")
    n = 600  # more than twice round the 8-bit counter
    try:
        seqs = []
        for k in range(n):
            link.send(link.mav.heartbeat_encode(18, 8, 0, 0, 4) if k % 2 else
                      link.mav.set_actuator_control_target_encode(k, 0, 1, 1, [0.0] * 8))
            msg = receiver.recv_match(blocking=True, timeout=2.0)
            assert msg is not None, f"frame {k} not received"
            seqs.append(msg.get_seq())
        assert seqs == [k % 256 for k in range(n)]
        assert receiver.mav_count == n
        assert receiver.mav_loss == 0
    finally:
        link.close()
        receiver.close()


@pytest.mark.parametrize("kind", ["actuator", "attitude", "position"])
def test_setpoints_are_packed_byte_for_byte_as_pymavlink_packs_them(kind):
    import math
    import random

    rng = random.Random(kind)
    link = MavlinkLink("udpout://127.0.0.1:9")  # nothing is sent: pack() only
    ref = mavlink.MAVLink(None, srcSystem=1, srcComponent=link.mav.srcComponent)
    try:
        for k in range(300):
            vals = [rng.choice([0.0, -0.0, 1.0, math.nan, rng.uniform(-1, 1)]) for _ in range(16)]
            if kind == "actuator":
                msg = mavlink.MAVLink_set_actuator_control_target_message(k * 1000, 0, 1, 1, vals[:4] + [0.0] * 4)
            elif kind == "attitude":
                msg = mavlink.MAVLink_set_attitude_target_message(k, 1, 1, 0, vals[:4], *vals[4:8])
            else:
                msg = mavlink.MAVLink_set_position_target_local_ned_message(k, 1, 1, 1, k % 7, *vals[:11])
            ours = link.pack(msg)
            theirs = msg.pack(ref)
            ref.seq = (ref.seq + 1) & 0xFF
            assert ours == theirs, k
    finally:
        link.close()


def test_the_torque_setpoint_from_its_values_is_the_frame_pymavlink_packs():
    """send_values (the 1 kHz path, no message object) puts pymavlink's bytes on the wire, numbered in turn."""
    import random
    import socket

    from spgc_drone.companion import setpoints

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(2.0)
    link = MavlinkLink(f"udpout://127.0.0.1:{rx.getsockname()[1]}")
    ref = mavlink.MAVLink(None, srcSystem=1, srcComponent=link.mav.srcComponent)
    rng = random.Random(7)
    try:
        for k in range(40):
            controls = [rng.uniform(-1, 1) for _ in range(4)] + [0.0] * 4
            sent = link.send_values(setpoints.ACTUATOR_TARGET, (k * 1000, *controls, 0, 1, 1))
            theirs = mavlink.MAVLink_set_actuator_control_target_message(k * 1000, 0, 1, 1, controls).pack(ref)
            ref.seq = (ref.seq + 1) & 0xFF
            assert sent == theirs, k
            assert rx.recvfrom(2048)[0] == theirs, k
    finally:
        link.close()
        rx.close()


def test_a_waiting_companion_sleeps_in_the_kernel():
    """No busy poll: while no telemetry comes, receive() blocks in one poll and burns (almost) no CPU."""
    import time

    link = MavlinkLink("udpin://127.0.0.1:0")
    try:
        cpu, wall = time.thread_time(), time.monotonic()
        calls = 0
        while time.monotonic() - wall < 0.5:
            assert link.receive(0.05) == []
            calls += 1
        used = time.thread_time() - cpu
        assert used < 0.05 * (time.monotonic() - wall), f"{used * 1e3:.1f} ms of CPU in {calls} waits"
    finally:
        link.close()


def test_one_receive_drains_every_datagram_already_queued():
    """In lockstep a step's telemetry must all be seen in the step it arrived: nothing left for the next call."""
    link = MavlinkLink("udpin://127.0.0.1:0", target_system=1)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
            for k in range(5):
                s.sendto(enc.heartbeat_encode(2, 12, 1, k, 4).pack(enc), ("127.0.0.1", link.local_port))
            # Loopback UDP queues a datagram at the receiver before sendto returns: all five wait now.
            first = link.receive(1.0)
        assert [m.custom_mode for m in first] == [0, 1, 2, 3, 4]
        assert link.receive(0.0) == []
    finally:
        link.close()
