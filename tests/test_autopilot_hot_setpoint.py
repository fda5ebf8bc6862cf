"""The lockstep wait's shortcut for the step's setpoint datagram (Server._hot_actuator): over a real UDP socket it
leaves the autopilot, the server's counters and the link's statistics exactly as the general path (decode,
dispatch, _setpoint) leaves them, for setpoints it takes and for every kind it must hand on."""

from __future__ import annotations

import argparse
import math
import socket
from dataclasses import asdict

from sim.autopilot.memory_transport import MemoryTransport
from sim.autopilot.transport import mavlink

M = mavlink


def _server():
    from sim.cli import add_arguments, build

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return build(parser.parse_args(["--lockstep", "--quiet", "--no-remote", "--bind", "127.0.0.1:0", "--seed", "3"]))


def _actuator(mav, controls, group=0, target=1, tcomp=1) -> bytes:
    return M.MAVLink_set_actuator_control_target_message(1234, group, target, tcomp, controls).pack(mav)


def _datagrams() -> list[bytes]:
    peer, echo = M.MAVLink(None, srcSystem=1, srcComponent=191), M.MAVLink(None, srcSystem=1, srcComponent=1)
    hover = [0.01, -0.02, 0.03, 0.5, 0.0, 0.0, 0.0, 0.0]
    bad_crc = bytearray(_actuator(peer, hover))
    bad_crc[20] ^= 0x10
    return [
        _actuator(peer, hover),  # the usual step: taken by the shortcut
        _actuator(peer, [0.2, 0.1, -0.3, 0.7, 0, 0, 0, 0], target=0, tcomp=0),  # trimmed frame
        _actuator(peer, [0.0, 0.0, 0.0, 1.5, 0, 0, 0, 0]),  # thrust out of range: rejected with a reason
        _actuator(peer, [math.nan, 0.0, 0.0, 0.5, 0, 0, 0, 0]),  # not finite: rejected
        _actuator(peer, hover, group=1),  # another group: nothing for a quad
        _actuator(peer, hover, target=2),  # another vehicle's
        _actuator(echo, hover),  # our own echo
        bytes(bad_crc),
        M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(peer) + _actuator(peer, hover),  # two frames
        _actuator(peer, [-0.4, 0.4, 0.0, 0.25, 0, 0, 0, 0]),
    ]


def _state(server) -> dict:
    ap, stats = server.ap, server.transport.stats
    return {"setpoint": ap.offboard.setpoint, "last_valid_t": ap.offboard.last_valid_t,
            "received": ap.offboard.received, "rejected": ap.offboard.rejected, "reasons": dict(ap.offboard.reasons),
            "counters": asdict(server.counters), "events": [e.text for e in ap.events],
            "link": {k: v for k, v in asdict(stats).items() if k != "sent_datagrams"}}


def test_hot_setpoint_path_leaves_the_same_state_as_the_general_path():
    memory = _server()
    memory.attach(MemoryTransport(memory.sysid, 1))
    udp, general = _server(), _server()
    general.transport.hot = None  # the same UDP wait without the shortcut
    assert udp.transport.hot is not None
    datagrams = _datagrams()
    probe = _server()
    taken = [probe._hot_actuator(bytearray(d), len(d), ("127.0.0.1", 1)) for d in datagrams]
    assert taken == [True] + [False] * 8 + [True]  # the shortcut takes the plain ones, hands on the rest
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        for d in datagrams:
            memory.transport.inbox.append(d)
            memory.poll()
            for srv in (udp, general):
                sock.sendto(d, srv.address)
                received = srv.transport.receive_datagram(2.0)
                assert received is not None
                srv._handle(received)
            want = _state(memory)
            assert _state(udp) == want
            assert _state(general) == want
    final = _state(memory)
    assert final["received"] == 4 and final["rejected"] == 2 and final["link"]["bad_crc"] == 1
    assert final["counters"]["own_echo"] == 1 and final["counters"]["not_for_us"] == 1
    assert final["setpoint"].thrust == 0.25  # the last one, taken by the shortcut over UDP
    for srv in (memory, udp, general, probe):
        srv.close()


def test_in_process_queues_take_the_plain_setpoint_the_socket_way_and_keep_arrival_order():
    srv = _server()
    srv.attach(MemoryTransport(srv.sysid, 1))
    taken: list[bool] = []
    real = srv._hot_actuator

    def spy(buf, n, addr):  # the real shortcut, its answers recorded
        taken.append(real(buf, n, addr))
        return taken[-1]

    srv.transport.hot = spy
    peer = M.MAVLink(None, srcSystem=1, srcComponent=191)
    nan = [math.nan] * 6
    offboard = M.MAVLink_command_long_message(1, 1, 176, 0, 129, 6, 0, *nan[:4]).pack(peer)
    arm = M.MAVLink_command_long_message(1, 1, 400, 0, 1, *nan).pack(peer)
    setpoint = _actuator(peer, [0.0, 0.0, 0.0, 0.5, 0, 0, 0, 0])
    srv.transport.inbox.append(offboard)
    srv.poll()
    assert srv.ap.mode.name == "OFFBOARD" and not srv.ap.armed
    # The arm command arrives before the first setpoint, in one poll: it is handled first and denied (no setpoint
    # yet); the setpoint behind a frame still waiting for dispatch is decoded the general way, so it stays behind.
    srv.transport.inbox.extend([arm, setpoint])
    srv.poll()
    assert not srv.ap.armed and srv.ap.offboard.received == 1
    assert taken == [False, False]
    srv.transport.inbox.append(setpoint)  # the lockstep step's usual datagram: the shortcut takes it
    srv.poll()
    assert taken == [False, False, True] and srv.ap.offboard.received == 2
    srv.transport.inbox.append(arm)
    srv.poll()
    assert srv.ap.armed  # now a setpoint is fresh
    assert srv.transport.stats.frames == 5 and srv.counters.setpoints == 2
    srv.close()
