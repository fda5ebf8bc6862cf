"""Real time as an autopilot streams it: 250 Hz and 100 Hz telemetry with jitter and latency.

The flights are real: `python -m sim` paced to the wall clock on free loopback ports, the companion over UDP,
the error taken from the log's ground truth (/truth) against the reference. The stream emulation itself
(jitter on the sampling instant, latency each way) is checked sample by sample on the simulator's own clock.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import flight_stack_priority

from sim.autopilot.link_timing import LinkTiming
from spgc_drone.companion.run import EXIT_OK, FlyRequest, fly_mission
from spgc_drone.log import events as ev
from spgc_drone.log.reader import open_log

SHORT_HOP = """\
version: 1
name: rt_hop
kind: quadrotor
frame: enu
seed: 3
world:
  bounds: {lo: [0.0, 0.0, 0.0], hi: [6.0, 6.0, 3.0]}
  obstacles: []
start: [2.0, 3.0, 1.0]
goal: [3.0, 3.0, 1.0]
eps: 0.05
d_q: 0.27
limits: {v_max: 1.0, a_max: 1.0, j_max: 3.0}
controller: {preset: default, mode: torque}
duration_hold: 0.5
"""


def _tracking_error(log) -> tuple[np.ndarray, int]:
    """max |e| per axis over the tracking window, true error (/truth.p - /reference.p_d), and the sample count."""
    t0, t1 = (next(e.t for e in log.events if e.text.startswith(name))
              for name in (ev.TRACKING_START, ev.TRACKING_END))
    truth, ref = log.series("/truth"), log.series("/reference")
    window = (ref["t"] >= t0) & (ref["t"] <= t1)
    idx = np.clip(np.searchsorted(truth["t"], ref["t"][window]), 0, len(truth["t"]) - 1)
    e = truth["p"][idx] - ref["p_d"][window]
    return np.max(np.abs(e), axis=0), int(window.sum())


@pytest.mark.parametrize(("rate_hz", "latency"), [(250.0, 0.0), (100.0, 0.002)], ids=["250Hz", "100Hz+latency"])
def test_real_time_at_an_autopilots_stream_rate_keeps_the_bound(tmp_path, rate_hz, latency):
    mission = tmp_path / "rt_hop.yaml"
    # The law is built for the autopilot's rate: the mission says so (250 Hz is the default); the companion asks
    # the simulator for it
    mission.write_text(SHORT_HOP + ("" if rate_hz == 250.0 else f"connection: {{control_rate_hz: {rate_hz:g}}}\n"))
    sim_args = ("--telemetry-rate", str(rate_hz), "--telemetry-jitter", "0.002", "--latency", str(latency))
    with flight_stack_priority():
        out = fly_mission(FlyRequest(mission=str(mission), lockstep=False, quiet=True, log_dir=str(tmp_path),
                                     telemetry_timeout=10.0, sim_args=sim_args))
    assert out.exit_code == EXIT_OK, (out.error, out.report.text() if out.report else "")
    log = open_log(out.log_path)
    assert log.metadata["control_rate_hz"] == rate_hz
    # The controller flew what the autopilot streamed: its samples are 1/rate apart on average, jittered.
    t = np.asarray(log.series("/control/position")["t"])
    dt = np.diff(t)
    period = 1.0 / rate_hz
    assert np.median(dt) == pytest.approx(period, abs=0.0011)
    assert np.std(dt) > 2e-4  # the jitter reached the controller's sample times
    err, n = _tracking_error(log)
    assert n > 100
    assert np.all(err < 0.05), err  # the bound, from ground truth
    assert out.report.ok


def _fast_samples(rate_hz: float, jitter: float, latency: float, steps: int = 3000):
    """Step a real-time simulator by hand (no wall clock) and return (sim time sent, time_usec) of each
    HIGHRES_IMU it sent, and the sim times at which setpoints sent at known times were handled."""
    import argparse

    from sim.autopilot.memory_transport import MemoryTransport
    from sim.autopilot.transport import split_frames
    from sim.cli import add_arguments, build
    from spgc_drone.companion.codec import mavlink

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    server = build(parser.parse_args(["--quiet", "--no-remote", "--bind", "127.0.0.1:0", "--telemetry-rate",
                                      str(rate_hz), "--telemetry-jitter", str(jitter), "--latency", str(latency)]))
    server.attach(MemoryTransport(server.sysid, 1))
    dec = mavlink.MAVLink(None)
    dec.robust_parsing = True
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)
    sent, handled = [], []
    for k in range(steps):
        if k % 100 == 50:  # a heartbeat request from the companion at a known sim time
            server.transport.inbox.append(enc.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                                  mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                                                  0, 0, 0, 0, 0, 0).pack(enc))
            handled.append([server.ap.t, None])
        before = server.counters.commands
        server.poll()
        if server.counters.commands > before:
            handled[-1][1] = server.ap.t
        server.step()
        while server.transport.outbox:
            for frame in split_frames(server.transport.outbox.popleft(), server.transport.stats):
                msg = dec.parse_char(frame)
                if msg is not None and msg.get_type() == "HIGHRES_IMU":
                    sent.append((server.ap.t, msg.time_usec * 1e-6))
    return np.array(sent), handled


@pytest.mark.parametrize("rate_hz", [250.0, 100.0])
def test_jitter_moves_the_sampling_instant_and_latency_delays_both_ways(rate_hz):
    period = 1.0 / rate_hz
    sent, handled = _fast_samples(rate_hz, jitter=0.002, latency=0.003)
    stamp_dt = np.diff(sent[:, 1])
    assert np.mean(stamp_dt) == pytest.approx(period, abs=2e-4)  # no slot lost or added
    assert stamp_dt.min() >= period - 0.002 - 1e-6 and stamp_dt.max() <= period + 0.002 + 1e-6
    assert np.std(stamp_dt) > 4e-4  # jittered, not on the grid
    assert np.allclose(sent[1:, 0] - sent[1:, 1], 0.003, atol=1.1e-3)  # each left 3 ms after it was taken
    delays = [h - a for a, h in handled if h is not None]
    assert len(delays) == len(handled) and np.allclose(delays, 0.003, atol=1.1e-3)
    base, _ = _fast_samples(rate_hz, jitter=0.0, latency=0.0, steps=1000)
    assert np.allclose(np.diff(base[:, 1]), period, atol=1e-6)  # without the options: PX4's even stream
    assert np.allclose(base[1:, 0], base[1:, 1])  # (the first is step 0's, read after step 1)


def test_stream_timing_refuses_negative_values():
    with pytest.raises(ValueError, match=">= 0"):
        LinkTiming(jitter=-0.001)


@pytest.mark.parametrize("argv", [["--lockstep", "--latency", "0.01"], ["--lockstep", "--telemetry-rate", "100"],
                                  ["--telemetry-jitter", "-0.002"], ["--telemetry-rate", "0"]])
def test_the_simulator_refuses_stream_options_it_cannot_honour(argv, capsys):
    from sim.cli import main

    assert main([*argv, "--quiet", "--bind", "127.0.0.1:0"]) == 2
    assert "--" in capsys.readouterr().err  # names the flag


@pytest.mark.parametrize("argv", [["--telemetry-rate", "100"], ["--realtime", "--latency", "-1"],
                                  ["--realtime", "--inprocess", "--telemetry-jitter", "0.002"]])
def test_spgc_fly_refuses_stream_options_before_starting_anything(argv, capsys):
    from spgc_drone.cli import main

    hover = Path(__file__).resolve().parents[1] / "missions" / "hover.yaml"
    assert main(["fly", str(hover), *argv]) == 2
    err = capsys.readouterr().err
    assert "--telemetry" in err or "--latency" in err
