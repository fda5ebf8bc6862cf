"""The hot frames' one-struct decode gives pymavlink's values, trimmed or not, and refuses a corrupted CRC."""

from __future__ import annotations

import re
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spgc_drone.companion.codec import mavlink
from spgc_drone.companion.fastmav import HOT_FIELDS, FastDecoder, FastMessage, hot_values

_INT_BITS = {"uint8_t": (0, 8), "int8_t": (1, 8), "uint16_t": (0, 16), "int16_t": (1, 16), "uint32_t": (0, 32),
             "int32_t": (1, 32), "uint64_t": (0, 64), "int64_t": (1, 64)}


def _value(kind: str) -> st.SearchStrategy:
    if kind == "float":
        return st.one_of(st.just(0.0), st.floats(width=32))  # NaN and inf too; zeros for MAVLink 2's trimming
    signed, bits = _INT_BITS[kind]
    lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
    return st.one_of(st.just(0), st.integers(lo, hi))


@st.composite
def _frame(draw, cls) -> tuple[bytes, int]:
    """A packed frame of ``cls`` with random fields (a zero tail, often: the trim reaches into the hot fields)."""
    length = dict(zip(cls.ordered_fieldnames, cls.lengths, strict=True))  # ``lengths`` is in wire order
    args = [draw(st.lists(_value(kind), min_size=length[name], max_size=length[name])) if length[name] > 1
            else draw(_value(kind)) for name, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True)]
    comp = draw(st.sampled_from((1, 25)))
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=comp)
    return cls(*args).pack(enc), comp


def _bits(values) -> list:
    """Values compared bit for bit (NaN equals NaN of the same bits; 0.0 is not -0.0)."""
    return [struct.pack("<d", v) if isinstance(v, float) else v for v in values]


def _expected(cls, ref) -> tuple:
    """The hot tuple read field by field off pymavlink's own message."""
    out: list = []
    for entry in HOT_FIELDS[cls]:
        name, n = re.fullmatch(r"(\w+)(?:\[:(\d+)\])?", entry).groups()
        value = getattr(ref, name)
        if isinstance(value, list):
            out.extend(value[:int(n)] if n else value)
        else:
            out.append(value)
    return tuple(out)


@pytest.mark.parametrize("cls", list(HOT_FIELDS), ids=lambda c: c.msgname)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_a_hot_frame_decodes_to_pymavlink_values(cls, data):
    raw, comp = data.draw(_frame(cls))
    ref = mavlink.MAVLink(None).parse_buffer(raw)[0]
    want = _bits(_expected(cls, ref))
    assert _bits(hot_values(ref)) == want  # the slow path's tuple (a signed frame, a mavutil link)
    for lazy in (frozenset(), frozenset({25})):
        fast = FastDecoder(mavlink.MAVLink(None), lazy).decode(raw)
        assert len(fast) == 1 and isinstance(fast[0], FastMessage)
        msg = fast[0]
        assert (msg._values is None) is (comp in lazy)  # the ground truth's unpack waits for its first read
        assert _bits(hot_values(msg)) == want
        assert msg.get_msgbuf() == raw and msg.get_srcComponent() == comp and msg.get_type() == cls.msgname
        for name in ref.fieldnames:  # every other field on its read, as pymavlink has it
            mine, theirs = getattr(msg, name), getattr(ref, name)
            assert _bits(list(mine) if isinstance(theirs, list) else [mine]) == \
                _bits(theirs if isinstance(theirs, list) else [theirs]), name


@pytest.mark.parametrize("cls", list(HOT_FIELDS), ids=lambda c: c.msgname)
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_a_corrupted_hot_frame_is_refused_however_it_is_cut(cls, data):
    raw, _ = data.draw(_frame(cls))
    at = data.draw(st.integers(1, len(raw) - 1))  # any byte but the start marker: header, payload or CRC
    bad = bytearray(raw)
    bad[at] ^= data.draw(st.integers(1, 255))
    fallback = mavlink.MAVLink(None)
    fallback.robust_parsing = True  # as the link has it
    got = FastDecoder(fallback, frozenset({25})).decode(bytes(bad))
    assert got and all(m is None or m.get_type() != cls.msgname for m in got)  # never raised, never taken
    if at >= 10 or at in (3, 4, 5, 6):  # the payload, the CRC, the flags, seq, system, component: the CRC's
        assert got == [None]
    # (another length or message id goes to pymavlink: BAD_DATA, or an id it does not know, as MAVLink_unknown)


def test_a_signed_hot_frame_goes_to_pymavlink_and_gives_the_same_tuple():
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    enc.signing.secret_key = bytes(range(32))
    enc.signing.sign_outgoing = True
    enc.signing.timestamp = 1
    raw = enc.highres_imu_encode(7, 0.5, -0.25, -9.75, 0.125, 0.0, -1.5, 0, 0, 0, 1013.0, 0, 0, 21.5, 0x1FFF,
                                 0).pack(enc)
    assert raw[2] & mavlink.MAVLINK_IFLAG_SIGNED
    msg = FastDecoder(mavlink.MAVLink(None)).decode(raw)[0]
    assert not isinstance(msg, FastMessage) and msg.get_type() == "HIGHRES_IMU"
    assert hot_values(msg) == (7, 0.5, -0.25, -9.75, 0.125, 0.0, -1.5)


def test_a_hot_message_type_must_name_its_fields_in_wire_order():
    from spgc_drone.companion import fastmav

    spec = fastmav._Spec(mavlink.MAVLink_odometry_message)
    tokens = fastmav._TOKEN.findall(mavlink.MAVLink_odometry_message.unpacker.format.lstrip("<"))
    with pytest.raises(ValueError, match="wire order"):
        spec._hot_struct(tokens, ("x", "time_usec"))
    with pytest.raises(ValueError, match="bad hot field"):
        spec._hot_struct(tokens, ("q[4]",))
    assert spec.hot is not None and spec.hot.size == 8 + 13 * 4 + 2 * 21 * 4 + 2  # up to child_frame_id


@pytest.mark.parametrize("cls", list(HOT_FIELDS), ids=lambda c: c.msgname)
def test_a_frame_trimmed_into_its_hot_fields_reads_zeros_there(cls):
    """All zero but the first byte of time_usec: MAVLink 2 sends one payload byte, the rest is restored."""
    length = dict(zip(cls.ordered_fieldnames, cls.lengths, strict=True))
    args = [[0] * length[name] if length[name] > 1 else (5 if name == "time_usec" else 0) for name in cls.fieldnames]
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    raw = cls(*args).pack(enc)
    assert raw[1] == 1  # the payload's length
    msg = FastDecoder(mavlink.MAVLink(None)).decode(raw + raw)[1]  # not the datagram's last: no short read
    assert hot_values(msg) == (5,) + (0,) * (len(hot_values(msg)) - 1)
    assert hot_values(msg) == _expected(cls, mavlink.MAVLink(None).parse_buffer(raw)[0])


_SAMPLES = (
    (mavlink.MAVLink_highres_imu_message, (9, 0.5, 0, -9.75, 0, 0, 0, 0, 0, 0, 1013.0, 0, 0, 21.5, 0, 0)),
    (mavlink.MAVLink_odometry_message, (9, 1, 12, 1.0, 2.0, 3.0, [1.0, 0, 0, 0], 0.1, 0.2, 0.3, 0, 0, 0, [0.0] * 21,
                                        [0.0] * 21, 0, 0, 100)),
    (mavlink.MAVLink_actuator_output_status_message, (9, 4, [800.0, 801.0, 802.0, 803.0] + [0.0] * 28)),
    (mavlink.MAVLink_attitude_message, (9, 0.1, 0.2, 0.3, 0, 0, 0)),
    (mavlink.MAVLink_heartbeat_message, (2, 12, 1, 0, 4, 3)),  # pymavlink decodes it
)


@st.composite
def _datagram(draw) -> bytes:
    """Frames of system 1 or 2: hot ones, a logged stream, a heartbeat (pymavlink's), some corrupted, maybe noise."""
    frames = []
    for _ in range(draw(st.integers(0, 5))):
        system = draw(st.sampled_from((1, 1, 1, 2)))
        enc = mavlink.MAVLink(None, srcSystem=system, srcComponent=draw(st.sampled_from((1, 25))))
        cls, args = draw(st.sampled_from(_SAMPLES))
        msg = cls(*args)
        raw = bytearray(msg.pack(enc))
        if draw(st.integers(0, 5)) == 0:
            raw[draw(st.integers(10, len(raw) - 1))] ^= 0x5A  # payload or CRC: the CRC refuses it
        frames.append(bytes(raw))
    if draw(st.booleans()) and draw(st.integers(0, 3)) == 0:
        frames.append(draw(st.binary(min_size=1, max_size=20)))  # noise at the end
    return b"".join(frames)


@settings(max_examples=120, deadline=None)
@given(data=_datagram())
def test_take_keeps_and_counts_what_the_link_rule_keeps_and_counts(data):
    """The fused pass (decode, filter, count) equals decoding every frame and then applying ``keep``."""
    from spgc_drone.companion.fastmav import keep
    from spgc_drone.companion.link import LinkStats

    def fallback():
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        return parser

    fused, fused_stats = [], LinkStats()
    whole = FastDecoder(fallback(), frozenset({25})).take(data, fused, 1, fused_stats)
    two_pass, stats = [], LinkStats()
    keep(FastDecoder(fallback(), frozenset({25})).decode(data), two_pass, 1, stats)
    assert [(m.get_type(), m.get_srcComponent(), m.get_msgbuf()) for m in fused] == \
        [(m.get_type(), m.get_srcComponent(), m.get_msgbuf()) for m in two_pass]
    assert vars(fused_stats) == vars(stats)
    assert all(m.get_srcSystem() == 1 for m in fused)
    if whole:  # the log's record of the datagram is the datagram
        assert b"".join(m.get_msgbuf() for m in fused) == data
