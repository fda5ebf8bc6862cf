"""MAVLink 2 signing: with a key configured, unsigned or wrongly signed commands are refused."""

from __future__ import annotations

import math

import pytest
from conftest import flight_stack_priority

from sim.autopilot.client import MavClient, SimProcess
from sim.autopilot.transport import Signing, mavlink

M = mavlink
KEY = Signing.key_from_passphrase("correct horse battery staple")


@pytest.fixture(scope="module", autouse=True)
def _flight_stack_priority():
    with flight_stack_priority():  # the simulators these clients talk to run in real time
        yield


@pytest.fixture(scope="module")
def signed_sim(_flight_stack_priority):
    with SimProcess("--signing-key", "correct horse battery staple") as sim:
        yield sim


def _arm(client: MavClient) -> None:
    client.send(M.MAVLink_command_long_message(1, 1, 400, 0, 1, *[math.nan] * 6))


def _armed(client: MavClient) -> bool:
    hb = client.wait_type("HEARTBEAT", 3.0, lambda m: m.get_srcComponent() == 1)
    return bool(hb.base_mode & 128)


def test_unsigned_and_wrongly_signed_commands_are_refused(signed_sim):
    for key in (None, Signing.key_from_passphrase("wrong")):
        with MavClient(signed_sim.client_port, signed_sim.sim_port, signing_key=key, speed=1.0) as client:
            client.wait_type("HEARTBEAT", 5.0)
            _arm(client)
            with pytest.raises(TimeoutError):
                client.wait_type("COMMAND_ACK", 1.0)
            assert not _armed(client)


def test_signed_command_is_accepted_and_telemetry_is_signed(signed_sim):
    with MavClient(signed_sim.client_port, signed_sim.sim_port, signing_key=KEY, speed=1.0) as client:
        raw = None
        while raw is None or raw[0] != 0xFD:
            raw = client.recv_raw(3.0)
        assert raw[2] & M.MAVLINK_IFLAG_SIGNED  # what the vehicle sends is signed too
        assert client.command(400, [1]) == M.MAV_RESULT_ACCEPTED
        assert _armed(client)
        assert client.command(400, [0]) == M.MAV_RESULT_ACCEPTED
