"""The companion's fast decoder agrees with pymavlink on every field, and refuses what pymavlink refuses."""

import random
import struct

import pytest

from spgc_drone.companion.codec import mavlink
from spgc_drone.companion.fastmav import LOGGED_STREAMS, FastDecoder, FastMessage


def _frames():
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=25)
    imu = enc.highres_imu_encode(123456789, 0.1, -0.2, -9.81, 0.01, 0.0, -0.03, 0, 0, 0, 1013.0, 0, 0, 21.5, 0xFFFF, 0)
    odo = enc.odometry_encode(987654321, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, 1.5, -2.25,
                              -5.0, [0.9, 0.1, -0.2, 0.3], 0.5, 0.0, -0.1, 0.01, 0.02, 0.0, [0.0] * 21, [0.0] * 21,
                              0, mavlink.MAV_ESTIMATOR_TYPE_NAIVE, 100)
    act = enc.actuator_output_status_encode(55, 4, [800.0, 801.5, 799.25, 810.0] + [0.0] * 28)
    return [m.pack(enc) for m in (imu, odo, act)]


@pytest.mark.parametrize("lazy", [False, True])
@pytest.mark.parametrize("index", [0, 1, 2])
def test_fast_decoder_matches_pymavlink_field_by_field(index, lazy):
    raw = _frames()[index]
    ref = mavlink.MAVLink(None).parse_buffer(raw)[0]
    fast = FastDecoder(mavlink.MAVLink(None), frozenset({25}) if lazy else frozenset()).decode(raw)[0]
    assert isinstance(fast, FastMessage)
    assert (fast._values is None) is lazy  # a lazy frame's hot tuple waits for its first read
    assert fast._fields is None  # every frame's other fields wait for the first read of one
    assert fast.get_type() == ref.get_type() and fast.get_srcComponent() == 25 and fast.get_srcSystem() == 1
    assert fast.get_msgbuf() == raw
    for name in ref.fieldnames:
        assert list(getattr(fast, name)) == list(getattr(ref, name)) if isinstance(getattr(ref, name), list) \
            else getattr(fast, name) == getattr(ref, name), name


@pytest.mark.parametrize("lazy", [frozenset(), frozenset({25})])
def test_a_corrupted_hot_frame_is_refused(lazy):
    raw = bytearray(_frames()[1])
    raw[15] ^= 0x40
    assert FastDecoder(mavlink.MAVLink(None), lazy).decode(bytes(raw)) == [None]  # checked on arrival


def test_a_lazy_frame_has_no_field_it_lacks():
    fast = FastDecoder(mavlink.MAVLink(None), frozenset({25})).decode(_frames()[1])[0]
    with pytest.raises(AttributeError):
        fast.no_such_field  # noqa: B018 - the read is the test
    assert fast.x == 1.5
    with pytest.raises(AttributeError):
        fast.no_such_field  # noqa: B018


def test_other_messages_and_noise_go_through_pymavlink():
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = enc.heartbeat_encode(2, 12, 1, 0, 4).pack(enc)
    dec = mavlink.MAVLink(None)
    dec.robust_parsing = True
    out = FastDecoder(dec).decode(hb)
    assert out[0].get_type() == "HEARTBEAT"
    rng = random.Random(3)
    noise = bytes(rng.randrange(256) for _ in range(200))
    for msg in FastDecoder(dec).decode(noise):
        assert msg is None or msg.get_type() == "BAD_DATA"


def _random_field(rng: random.Random, kind: str):
    if kind in ("float", "double"):
        return float(struct.unpack("<f", struct.pack("<f", rng.uniform(-1e3, 1e3)))[0])  # exact as a float32
    bits = int(kind.rstrip("_t").lstrip("uint"))
    lo, hi = (0, (1 << bits) - 1) if kind.startswith("u") else (-(1 << (bits - 1)), (1 << (bits - 1)) - 1)
    return rng.choice((0, lo, hi, rng.randint(lo, hi)))  # zeros too: MAVLink 2 trims trailing zero bytes


@pytest.mark.parametrize("cls", LOGGED_STREAMS, ids=lambda c: c.msgname)
def test_logged_streams_are_checked_and_unpacked_as_pymavlink_does(cls):
    """The streams the companion only logs: lazy, fields on first read equal pymavlink's, corruption refused."""
    rng = random.Random(cls.id)
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    for _ in range(20):
        args = [[_random_field(rng, kind) for _ in range(n)] if n > 1 else _random_field(rng, kind)
                for kind, n in zip(cls.fieldtypes, cls.lengths, strict=True)]
        raw = cls(*args).pack(enc)
        ref = mavlink.MAVLink(None).parse_buffer(raw)[0]
        fast = FastDecoder(mavlink.MAVLink(None)).decode(raw)[0]
        assert isinstance(fast, FastMessage) and fast._fields is None and fast._values is None
        assert fast.get_type() == ref.get_type() and fast.get_msgbuf() == raw
        for name in ref.fieldnames:
            want = getattr(ref, name)
            assert (list(getattr(fast, name)) if isinstance(want, list) else getattr(fast, name)) == want, name
        bad = bytearray(raw)
        bad[10] ^= 0x01
        assert FastDecoder(mavlink.MAVLink(None)).decode(bytes(bad)) == [None]


@pytest.mark.parametrize("lazy", [frozenset(), frozenset({25})])
def test_odometry_covariances_read_later_equal_pymavlink_even_when_trimmed(lazy):
    """A lazy frame's covariances are unpacked on their own first read (an eager frame's with the frame): the
    same values as pymavlink's, also when MAVLink 2 trimmed the frame into them (every field after them zero,
    and their own tail zero)."""
    rng = random.Random(7)
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=25)
    for tail in (0, 3, 21):  # trailing zeros of velocity_covariance (21: trimmed into pose_covariance)
        pose = [_random_field(rng, "float") for _ in range(21)]
        vel = [_random_field(rng, "float") for _ in range(21 - tail)] + [0.0] * tail
        raw = enc.odometry_encode(42, 0, 0, 1.0, 2.0, 3.0, [1.0, 0.0, 0.0, 0.0], 0.1, 0.2, 0.3, 0.0, 0.0, 0.0,
                                  pose, vel, 0, 0, 0).pack(enc)
        ref = mavlink.MAVLink(None).parse_buffer(raw)[0]
        fast = FastDecoder(mavlink.MAVLink(None), lazy).decode(raw)[0]
        assert fast.x == 1.0
        assert "pose_covariance" not in fast._fields  # not with the other fields
        assert list(fast.velocity_covariance) == ref.velocity_covariance
        assert list(fast.pose_covariance) == ref.pose_covariance
        assert fast.x == 1.0 and fast.time_usec == 42 and fast.quality == 0
