"""STATUSTEXT chunks (MAVLink 2 ``id`` and ``chunk_seq``) are joined into whole texts, as MAVSDK joins them."""

import socket

from hypothesis import given, settings
from hypothesis import strategies as st

from sim.autopilot.server import _statustext
from spgc_drone.companion.codec import mavlink
from spgc_drone.companion.link import MavlinkLink
from spgc_drone.companion.telemetry import StatusTextAssembler, TelemetryAssembler

LONG = ("COLLISION: vehicle body hit obstacle 'pillar 3' at (6.02, 7.71, -1.49) m NED, "
        "speed 1.84 m/s, penetration 12.3 mm")


def _text(m) -> str:
    return m.text.decode() if isinstance(m.text, bytes) else m.text


def _texts(chunks, comp=1):
    asm = StatusTextAssembler()
    out = []
    for m in chunks:
        out += asm.feed(comp, m.severity, _text(m), m.id, m.chunk_seq)
    return out


def test_a_long_collision_text_arrives_whole_over_a_real_socket():
    assert len(LONG) > 100  # three chunks
    link = MavlinkLink("udpin://127.0.0.1:0", target_system=1)
    asm = TelemetryAssembler()
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            chunks = _statustext(mavlink.MAV_SEVERITY_CRITICAL, LONG, 42)
            assert len(chunks) == 3 and {c.id for c in chunks} == {42}
            for c in chunks:
                s.sendto(c.pack(enc), ("127.0.0.1", link.local_port))
            got = []
            for _ in range(40):
                for msg in link.receive(0.05):
                    asm.feed(msg)
                got = list(asm.new_texts)
                if got:
                    break
        assert got == [(mavlink.MAV_SEVERITY_CRITICAL, LONG)]
        assert asm.status.texts == got
    finally:
        link.close()


def test_a_short_text_is_whole_and_a_multiple_of_fifty_ends_with_an_empty_chunk():
    assert _texts(_statustext(6, "Takeoff complete", 1)) == [(6, "Takeoff complete")]
    text = "x" * 100
    chunks = _statustext(4, text, 9)
    assert [len(c.text) for c in chunks] == [50, 50, 0]  # the empty chunk carries the terminator
    assert _texts(chunks) == [(4, text)]


def test_a_lost_chunk_is_marked_and_an_interrupted_text_is_still_delivered():
    a = _statustext(3, "A" * 60 + " end of A", 5)
    b = _statustext(6, "short", 0)
    lost_middle = _statustext(2, "B" * 120, 6)
    got = _texts([a[0], *b, lost_middle[0], lost_middle[2]])
    assert got[0] == (3, "A" * 50 + " [incomplete]")  # cut by the next text, not dropped
    assert got[1] == (6, "short")
    assert got[2] == (2, "B" * 50 + "[missing]" + "B" * 20)


def test_chunks_of_different_components_do_not_mix():
    asm = StatusTextAssembler()
    one = _statustext(6, "1" * 70, 3)
    two = _statustext(6, "2" * 70, 3)
    out = []
    for x, y in zip(one, two, strict=True):
        out += asm.feed(1, x.severity, _text(x), x.id, x.chunk_seq)
        out += asm.feed(25, y.severity, _text(y), y.id, y.chunk_seq)
    assert out == [(6, "1" * 70), (6, "2" * 70)]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.text(alphabet="abcdefghij klmnop:.,()0123456789", min_size=1, max_size=240), min_size=1,
                max_size=5))
def test_any_sequence_of_texts_comes_back_unchanged(texts):
    chunks = [c for i, t in enumerate(texts) for c in _statustext(6, t, i + 1)]
    assert _texts(chunks) == [(6, t) for t in texts]
