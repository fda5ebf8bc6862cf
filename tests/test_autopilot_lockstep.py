"""Lockstep: one physics step per setpoint, and two runs with the same seed give bit-identical telemetry."""

from __future__ import annotations

import math

from sim.autopilot.client import MavClient, SimProcess
from sim.autopilot.transport import LinkStats, mavlink, split_frames

M = mavlink
AOS = M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS


def _actuators(thrust: float) -> M.MAVLink_message:
    return M.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [0.0, 0.0, 0.0, thrust, 0, 0, 0, 0])


def _run(seed: int, steps: int) -> tuple[list[bytes], list[int], list[float]]:
    """Fly a trivial altitude controller in lockstep; return every frame from step 1 on, step times, accel z."""
    args = [
        "--lockstep",
        "--seed",
        str(seed),
        "--accel-noise",
        "0.3",
        "--gyro-noise",
        "0.02",
        "--unix-epoch-us",
        "1700000000000000",
        "--param",
        "SIM_GT_RATE_HZ=250",
        "--lockstep-timeout",
        "20",
    ]
    frames: list[bytes] = []
    times: list[int] = []
    accel_z: list[float] = []
    stats = LinkStats()
    with SimProcess(*args) as sim, MavClient(sim.client_port, sim.sim_port, sysid=1, compid=191) as ctl:
        decoder = M.MAVLink(None)
        z = 0.0
        step = 0
        while step < steps:
            ready = ctl.recv_raw(10.0)
            assert ready is not None, f"lockstep stalled at step {step}"
            closing = None
            for frame in split_frames(ready, stats):
                msg = decoder.decode(bytearray(frame))
                mid = msg.get_msgId()
                if mid == M.MAVLINK_MSG_ID_ODOMETRY and msg.get_srcComponent() == 1:
                    z = msg.z
                if mid == M.MAVLINK_MSG_ID_HIGHRES_IMU:
                    accel_z.append(msg.zacc)
                if mid == AOS:
                    closing = msg.time_usec
                frames.append(frame)
            if closing is None:
                continue
            times.append(closing)
            step += 1
            # A deterministic function of what was received: climb to 1 m, then hold it.
            thrust = min(0.9, max(0.0, 0.46 + 0.1 * (z + 1.0)))
            out = []
            if step == 1:
                out.append(M.MAVLink_command_long_message(1, 1, 400, 0, 1, *[math.nan] * 6))
            if step == 2:
                out.append(M.MAVLink_command_long_message(1, 1, 176, 0, 129, 6, 0, *[math.nan] * 4))
            out.append(_actuators(thrust))
            ctl.send(*out)
    # Drop what came before the first step (the start-up beacon may repeat step 0 a variable number of times).
    first = next(i for i, f in enumerate(frames) if _is_step(f, 1000))
    return frames[first:], times, accel_z


def _is_step(frame: bytes, time_usec: int) -> bool:
    msg = M.MAVLink(None).decode(bytearray(frame))
    return msg.get_msgId() == M.MAVLINK_MSG_ID_HIGHRES_IMU and msg.time_usec == time_usec


def test_one_step_per_setpoint_and_bit_identical_runs_with_the_same_seed():
    frames_a, times_a, acc_a = _run(seed=7, steps=1500)
    frames_b, times_b, _ = _run(seed=7, steps=1500)
    # Exactly one 1 ms physics step per setpoint: the step timestamps advance by 1000 us each time.
    steps = [b - a for a, b in zip(times_a[1:], times_a[2:], strict=False)]
    assert set(steps) == {1000}
    assert len(frames_a) > 3 * 1499 + 300  # fast trio each step + truth at 250 Hz + slow streams
    # The noise is really there (so identity is not trivial) and the runs are bit-identical.
    assert max(acc_a) - min(acc_a) > 0.5
    n = min(len(frames_a), len(frames_b))
    assert n > len(frames_a) - 10
    assert frames_a[:n] == frames_b[:n]
    # It really flew: the last ODOMETRY is about 1 m up.
    odo = [M.MAVLink(None).decode(bytearray(f)) for f in frames_a[-20:]]
    z = [m.z for m in odo if m.get_msgId() == M.MAVLINK_MSG_ID_ODOMETRY and m.get_srcComponent() == 1]
    assert z and -1.5 < z[-1] < -0.5


def test_another_seed_gives_other_noise():
    _, _, acc_a = _run(seed=7, steps=300)
    _, _, acc_c = _run(seed=8, steps=300)
    assert acc_a[:300] != acc_c[:300]


def test_a_message_behind_the_setpoint_is_handled_before_the_next_step_not_this_one():
    """The step starts on its setpoint's datagram: a PING sent right behind it (its own datagram) is answered
    after that step's telemetry, in the wait for the next setpoint (as in-process, where each datagram is
    handled as it comes)."""
    with SimProcess("--lockstep", "--lockstep-timeout", "20") as sim, \
            MavClient(sim.client_port, sim.sim_port, sysid=1, compid=191) as ctl:
        decoder = M.MAVLink(None)
        stats = LinkStats()

        def next_datagram() -> list:
            data = ctl.recv_raw(10.0)
            assert data is not None, "the simulator stopped answering"
            return [decoder.decode(bytearray(f)) for f in split_frames(data, stats)]

        while not any(m.get_msgId() == AOS for m in next_datagram()):
            pass  # step 0's telemetry (the beacon)
        for step, token in enumerate((11, 12, 13), start=1):
            ctl.send(_actuators(0.0))
            ctl.send(M.MAVLink_ping_message(token, 0, 0, 0))
            first = next_datagram()
            while first[-1].get_msgId() == AOS and first[-1].time_usec == 0:
                first = next_datagram()  # a repeat of step 0's beacon sent before the first setpoint came
            assert [first[-1].get_msgId(), first[-1].time_usec] == [AOS, step * 1000]  # the step's telemetry first
            pong = next_datagram()
            assert [(m.get_type(), m.time_usec) for m in pong] == [("PING", token)]
