"""The MAVLink bench's measurement paths run the real thing: a UDP lockstep loop against a peer process."""

from __future__ import annotations

import contextlib
import socket

from sim.autopilot.transport import Transport, mavlink
from spgc_drone.bench.mavlink import udp_step_sections


def test_udp_step_sections_time_every_part_of_an_armed_offboard_lockstep_run() -> None:
    cpu, sections = udp_step_sections(200)
    every_step = {"blocking receive (wait, wake-up, decode)", "autopilot and physics step", "telemetry encode",
                  "sendto"}
    # The plain setpoint is applied inside the receive; dispatch runs for the arm and mode commands, a drain
    # never (the step starts on its setpoint's datagram; nothing is drained behind it).
    assert set(sections) == every_step | {"dispatch and setpoint"}
    assert all(v > 0 for v in sections.values()), sections
    # The nested sections never add up to more than the process spent.
    outer = sum(v for k, v in sections.items() if k not in ("telemetry encode", "sendto"))
    assert outer < cpu * 1.05, (outer, cpu)


def test_transport_receives_each_datagram_whole_and_in_order_from_its_reused_buffer() -> None:
    tr = Transport(("127.0.0.1", 0), None, 1, 1)
    mav = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
    big = mavlink.MAVLink_statustext_message(6, b"x" * 50, 0, 0).pack(mav)
    small = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        tx.sendto(big + small, tr.local)
        tx.sendto(small, tr.local)  # shorter than the first: must not carry the first one's bytes
        first = tr.receive_datagram(1.0)
        rest = tr.receive_bounded()
    assert first is not None and [r.raw for r in first] == [big, small]
    assert [r.raw for r in rest] == [small]
    assert tr.receive_bounded() == []  # nothing waiting: answered by poll(), no exception
    tr.close()


def test_a_busy_peer_paces_the_lockstep_at_its_own_pace() -> None:
    from spgc_drone.bench.mavlink import lockstep_rate

    rate, steps, _ = lockstep_rate(40, work_us=5000.0)
    # Busy 5 ms before each answer: 40 steps cannot take less than 0.2 s (a bound, not a speed measurement).
    assert steps == 40 and 0.0 < rate <= 200.0, rate


def test_transport_sends_a_step_to_the_remote_once_and_to_every_other_peer() -> None:
    mav = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
    hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as companion, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs:
        companion.bind(("127.0.0.1", 0))
        gcs.bind(("127.0.0.1", 0))
        companion.settimeout(2.0)
        gcs.settimeout(2.0)
        tr = Transport(("127.0.0.1", 0), companion.getsockname(), 1, 1)
        companion.sendto(hb, tr.local)  # the remote talks first: it is then a peer too, and is sent to once
        assert tr.receive_datagram(1.0)
        tr.send(b"step 1")
        assert companion.recv(100) == b"step 1"
        gcs.sendto(hb, tr.local)  # a second peer joins
        assert tr.receive_datagram(1.0)
        tr.send(b"step 2")
        assert companion.recv(100) == b"step 2" and gcs.recv(100) == b"step 2"
        companion.settimeout(0.2)
        with contextlib.suppress(TimeoutError):
            extra = companion.recv(100)
            raise AssertionError(f"the remote got a step twice: {extra!r}")
        assert tr.stats.sent_datagrams == 3
        tr.close()
