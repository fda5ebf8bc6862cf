"""The 30-100 Hz streams packed from the measurement's floats (telemetry.FIELDS) are the bytes their message
builders pack, for any state (attitude, heading across north, speeds beyond the int16 cm/s range)."""

from __future__ import annotations

import argparse
import math

from hypothesis import given, settings
from hypothesis import strategies as st

from sim.autopilot import telemetry
from sim.autopilot.memory_transport import MemoryTransport
from sim.physics.sensors import Measurement

_SERVER = None


def _server():
    global _SERVER
    if _SERVER is None:
        from sim.cli import add_arguments, build

        parser = argparse.ArgumentParser()
        add_arguments(parser)
        _SERVER = build(parser.parse_args(["--lockstep", "--quiet", "--no-remote", "--bind", "127.0.0.1:0"]))
        _SERVER.attach(MemoryTransport(_SERVER.sysid, 1))
    return _SERVER


_pos = st.floats(-2000.0, 2000.0, allow_nan=False)
_vel = st.floats(-400.0, 400.0, allow_nan=False)
_unit = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(p=st.tuples(_pos, _pos, _pos), v=st.tuples(_vel, _vel, _vel), q=st.tuples(_unit, _unit, _unit, _unit),
       w=st.tuples(_vel, _vel, _vel), home_z=_pos)
def test_stream_fields_pack_the_bytes_of_the_builders(p, v, q, w, home_z):
    server = _server()
    ap, tr = server.ap, server.transport
    n = math.sqrt(sum(c * c for c in q)) or 1.0
    floats = [*p, *v, *(c / n for c in q), *w, 0.1, -0.2, -9.8, 700.0, 701.0, 702.0, 703.0]
    ap.meas = Measurement.of_floats(ap.t, floats)
    ap.home[2] = home_z
    enc = tr.encoder(tr.compid)
    assert set(telemetry.FIELDS) <= set(telemetry.BUILDERS)
    for mid, (spec, fields) in telemetry.FIELDS.items():
        seq = enc.seq
        fast = tr.pack_fields(spec, fields(ap, ap.meas.floats))
        enc.seq = seq
        assert fast == tr.pack(telemetry.BUILDERS[mid](ap)), mid
