"""Benchmarks of the simulator's MAVLink link: lockstep exchanges per second and real-time pacing jitter.

Lockstep: the simulator (its own process, 1 kHz physics) sends each step's HIGHRES_IMU, ODOMETRY and
ACTUATOR_OUTPUT_STATUS and waits for one SET_ACTUATOR_CONTROL_TARGET from a trivial controller here (constant
hover thrust, armed in OFFBOARD so the mixer and physics do real work). Target: >= 3000 steps/s (3x real time).

Real time: a pymavlink client timestamps each HIGHRES_IMU on arrival at 1 kHz fast telemetry; the spread of
the arrival intervals is the pacing jitter as a client sees it (p50, p99 of the step period).
"""

from __future__ import annotations

import time

import numpy as np

AREA = "mavlink"


def _hover_setpoint(thrust: float):  # noqa: ANN202
    from sim.autopilot.transport import mavlink

    return mavlink.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [0.0, 0.0, 0.0, thrust, 0, 0, 0, 0])


def lockstep_rate(steps: int, decode_all: bool = False) -> tuple[float, int]:
    """(steps per second, steps done) of a lockstep run with a trivial hover controller on the other end.

    decode_all: the controller decodes every frame with pymavlink (as a companion would) instead of only
    spotting the step's closing message.
    """
    from sim.autopilot.client import MavClient, SimProcess
    from sim.autopilot.transport import LinkStats, mavlink, split_frames

    args = ["--lockstep"]
    with SimProcess(*args) as sim, MavClient(sim.client_port, sim.sim_port, sysid=1, compid=191) as client:
        sp = _hover_setpoint(0.46)
        aos = mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS
        # Start the lockstep, arm, enter offboard (setpoints are fresh: we just sent one).
        client.send(sp)
        client.wait_type("ACTUATOR_OUTPUT_STATUS", 10.0)
        client.send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, *[float("nan")] * 6), sp)
        client.wait_type("ACTUATOR_OUTPUT_STATUS", 5.0)
        client.send(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 129, 6, 0, *[float("nan")] * 4), sp)
        # The trivial controller only looks for the step's closing ACTUATOR_OUTPUT_STATUS (msgid bytes in
        # the MAVLink 2 header) and answers with a pre-packed setpoint: the figure is the simulator's.
        sp_raw = sp.pack(client.mav)
        marker = aos.to_bytes(3, "little")
        stats = LinkStats()
        done = 0
        t0 = time.perf_counter()
        while done < steps:
            data = client.recv_raw(5.0)
            if data is None:
                raise TimeoutError("lockstep stalled")
            frames = split_frames(data, stats)
            if decode_all:
                for f in frames:
                    client._decoder.decode(bytearray(f))
            if any(f[7:10] == marker for f in frames):
                client.send_raw(sp_raw)
                done += 1
        elapsed = time.perf_counter() - t0
    return done / elapsed, done


def realtime_jitter(seconds: float) -> tuple[float, float, float]:
    """(p50, p99, max) in ms of HIGHRES_IMU arrival intervals at 1 kHz fast telemetry in real time."""
    from sim.autopilot.client import MavClient, SimProcess

    with SimProcess("--param", "SIM_FAST_RATE_HZ=1000") as sim, MavClient(sim.client_port, sim.sim_port) as client:
        client.wait_type("HEARTBEAT", 5.0)
        arrivals: list[float] = []
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            for m in client.recv(0.5):
                if m.get_type() == "HIGHRES_IMU":
                    arrivals.append(time.monotonic())
    d = np.diff(np.array(arrivals)) * 1e3
    return float(np.percentile(d, 50)), float(np.percentile(d, 99)), float(d.max())


def run(quick: bool = False) -> list[dict]:
    steps = 3000 if quick else 20000
    rate, done = lockstep_rate(steps)
    rate_dec, _ = lockstep_rate(steps, decode_all=True)
    p50, p99, worst = realtime_jitter(2.0 if quick else 10.0)
    return [
        {
            "area": AREA,
            "name": "lockstep steps/s (1 kHz physics, 3 msgs out + 1 in per step)",
            "value": rate,
            "unit": "steps/s",
            "baseline": 3000.0,
            "ratio": rate / 3000.0,
            "note": f"{done} steps; baseline is the 3x-real-time target",
        },
        {
            "area": AREA,
            "name": "lockstep steps/s, controller decodes every frame (pymavlink)",
            "value": rate_dec,
            "unit": "steps/s",
            "baseline": rate,
            "ratio": rate_dec / rate,
            "note": "baseline: the row above",
        },
        {"area": AREA, "name": "real-time step period p50", "value": p50, "unit": "ms", "note": "nominal 1.0"},
        {"area": AREA, "name": "real-time step period p99", "value": p99, "unit": "ms", "note": f"max {worst:.1f} ms"},
    ]


if __name__ == "__main__":
    for row in run(quick=True):
        print(row)
