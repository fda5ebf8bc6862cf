"""Benchmarks of the simulator's MAVLink link: lockstep exchanges per second and real-time pacing jitter.

Lockstep: the simulator (its own process, 1 kHz physics) sends each step's HIGHRES_IMU, ODOMETRY and
ACTUATOR_OUTPUT_STATUS and waits for one SET_ACTUATOR_CONTROL_TARGET from a trivial controller here (constant
hover thrust, armed in OFFBOARD so the mixer and physics do real work). Target: >= 10,000 steps/s.

Its same-run baselines, each a second process answered by the same trivial controller:
- raw UDP loopback: a process that answers each datagram of a step's size at once (no MAVLink, no physics),
  the wire's limit for a lockstep exchange between two processes;
- pymavlink: a process that packs the same message mix with pymavlink and decodes the setpoint with it (no
  physics), what a simulator built on pymavlink's codec would reach at best.

The code before a change: with SPGC_BENCH_BEFORE set to another checkout of this repository, its simulator
runs the same lockstep bench interleaved with this one's (before, after, before, after: the same load for
both), and so does its in-process step; the rows compare the two.

Real time: a pymavlink client timestamps each HIGHRES_IMU on arrival at 1 kHz fast telemetry; the spread of
the arrival intervals is the pacing jitter as a client sees it (p50, p99 of the step period).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from spgc_drone.bench.fly import busy_loops
from spgc_drone.companion.cores import shared_core
from spgc_drone.companion.priority import flight_priority

AREA = "mavlink"
PACED_WORK_US = 300.0  # a companion's CPU per control step is a few hundred us (the fly bench's rows)


def _hover_setpoint(thrust: float):  # noqa: ANN202
    from sim.autopilot.transport import mavlink

    return mavlink.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [0.0, 0.0, 0.0, thrust, 0, 0, 0, 0])


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process so far (Linux /proc; NaN elsewhere)."""
    import os

    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return float("nan")


def _peer(sock, far, sp_raw: bytes, steps: int, decode_all: bool, decoder=None, work_us: float = 0.0) -> float:
    """The trivial controller: answer each step's closing ACTUATOR_OUTPUT_STATUS with a pre-packed setpoint.

    It only looks for the closing message's id in the MAVLink 2 headers (or, with decode_all, decodes every
    frame with pymavlink as a companion would); ``work_us``: busy for that long before each answer, as a
    companion computing its law is; returns steps per second."""
    import select

    from sim.autopilot.transport import LinkStats, mavlink, split_frames

    marker = mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS.to_bytes(3, "little")
    stats = LinkStats()
    buf = bytearray(65536)  # recv(65536) would allocate 64 KiB per datagram: more than the call itself
    view = memoryview(buf)
    done = 0
    t0 = time.perf_counter()
    while done < steps:
        if not select.select([sock], [], [], 5.0)[0]:
            raise TimeoutError("lockstep stalled")
        data = bytes(view[:sock.recv_into(buf)])
        frames = split_frames(data, stats)
        if decode_all:
            for f in frames:
                decoder.decode(bytearray(f))
        if any(f[7:10] == marker for f in frames):
            if work_us:
                until = time.perf_counter() + work_us * 1e-6
                while time.perf_counter() < until:
                    pass
            sock.sendto(sp_raw, far)
            done += 1
    return done / (time.perf_counter() - t0)


def lockstep_rate(steps: int, decode_all: bool = False, root: str | None = None,
                  work_us: float = 0.0, share_core: bool = True) -> tuple[float, int, float]:
    """(steps per second, steps done, simulator CPU seconds per step) of a lockstep run with a trivial hover
    controller on the other end.

    decode_all: the controller decodes every frame with pymavlink (as a companion would) instead of only
    spotting the step's closing message. root: run the simulator from that source tree (default: this one).
    work_us: the controller is busy that long before each answer (a companion's pace; see _peer).
    share_core: the simulator and the controller on one CPU, as `spgc fly` runs them (False: the scheduler
    places each).
    """
    from sim.autopilot.client import MavClient, SimProcess
    from sim.autopilot.transport import mavlink

    args = ["--lockstep"]
    tree = Path(root) if root else None
    with shared_core(share_core), SimProcess(*args, root=tree) as sim, \
            MavClient(sim.client_port, sim.sim_port, sysid=1, compid=191) as client:
        sp = _hover_setpoint(0.46)
        # Start the lockstep, arm, enter offboard (setpoints are fresh: we just sent one).
        client.send(sp)
        client.wait_type("ACTUATOR_OUTPUT_STATUS", 10.0)
        client.send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, *[float("nan")] * 6), sp)
        client.wait_type("ACTUATOR_OUTPUT_STATUS", 5.0)
        client.send(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 129, 6, 0, *[float("nan")] * 4), sp)
        cpu = _cpu_s(sim.proc.pid)
        rate = _peer(client.sock, client.sim, sp.pack(client.mav), steps, decode_all, client._decoder, work_us)
        cpu = _cpu_s(sim.proc.pid) - cpu
    return rate, steps, cpu / steps


def step_split(steps: int) -> tuple[float, float]:
    """(physics CPU us, whole lockstep step CPU us) per step of the simulator's Server in this process (the same
    code as ``python -m sim --lockstep``, sockets replaced by queues): what MAVLink costs beside the physics and
    so the fastest the simulator could step with a free wire (1e6 / physics us)."""
    from sim.autopilot.inprocess_peer import InProcessPeer
    from sim.autopilot.transport import mavlink

    peer = InProcessPeer("--lockstep")
    srv, ap = peer.server, peer.server.ap
    sp = _hover_setpoint(0.46)
    peer.send(sp)
    srv.step_if_commanded()
    peer.send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, *[float("nan")] * 6), sp)
    srv.step_if_commanded()
    peer.send(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 129, 6, 0, *[float("nan")] * 4), sp)
    srv.step_if_commanded()
    raw = sp.pack(peer.mav)
    inbox, outbox = peer.transport.inbox, peer.transport.outbox
    physics_ns = 0
    clock = time.process_time_ns
    real_step = ap.step

    def timed_step() -> None:
        nonlocal physics_ns
        t = clock()
        real_step()
        physics_ns += clock() - t

    ap.step = timed_step
    t0 = clock()
    for _ in range(steps):
        inbox.append(raw)
        srv.poll()
        srv.step_if_commanded()
        outbox.clear()
    whole = (clock() - t0) / steps / 1e3
    # The clock's own cost inside timed_step is charged to the physics: take it off.
    c0 = clock()
    for _ in range(steps):
        clock() - clock()
    overhead = (clock() - c0) / steps / 1e3
    return physics_ns / steps / 1e3 - overhead, whole - overhead


_FAR_END = """
import os, socket, sys
os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as M
mav, truth, dec = M.MAVLink(None, 1, 1), M.MAVLink(None, 1, 25), M.MAVLink(None)
cov = [float("nan")] + [0.0] * 20
q = [1.0, 0.0, 0.0, 0.0]
def batch(k):
    t = k * 1000
    odo = (t, 20, 12, 0.1 + k * 1e-6, -0.2, -5.0, q, 0.01, 0.02, -0.03, 0.001, -0.002, 0.003, cov, cov, 0, 1, 100)
    return b"".join((
        M.MAVLink_highres_imu_message(t, 0.1, -0.05, -9.81, 0.001, 0.002, -0.003, 0.21, 0.0, 0.43, 1013.0, 0.0,
                                      488.0, 25.0, 0x1FFF, 0).pack(mav),
        M.MAVLink_odometry_message(*odo).pack(mav),
        M.MAVLink_odometry_message(*odo[:-2], 3, 100).pack(truth),
        M.MAVLink_actuator_output_status_message(t, 15, [700.0, 701.0, 702.0, 703.0] + [0.0] * 28).pack(mav),
    ))
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1], flush=True)
codec = sys.argv[1] == "pymavlink"
fixed = batch(0)
k = 0
buf = bytearray(65536)
n, peer = s.recvfrom_into(buf)
while n:
    if codec:
        dec.parse_buffer(buf[:n])
    s.sendto(batch(k) if codec else fixed, peer)
    k += 1
    n, peer = s.recvfrom_into(buf)
"""


def baseline_rate(mode: str, steps: int, share_core: bool = True) -> tuple[float, float]:
    """Steps per second of the same trivial controller against a bare second process instead of the simulator:
    'udp' answers each setpoint at once with a fixed datagram of the step's mix (the wire's limit), 'pymavlink'
    packs the mix with pymavlink and decodes the setpoint with it each step (no physics). Returns (steps per
    second, the far end's CPU seconds per step). ``share_core``: both ends on one CPU, as lockstep_rate."""
    from sim.autopilot.transport import mavlink

    sp_raw = _hover_setpoint(0.46).pack(mavlink.MAVLink(None, srcSystem=1, srcComponent=191))
    with shared_core(share_core):
        return _far_end_rate(mode, steps, sp_raw)


def _far_end_rate(mode: str, steps: int, sp_raw: bytes) -> tuple[float, float]:
    """baseline_rate's run: the far end started, answered ``steps`` times by the trivial controller, stopped."""
    import socket
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-c", _FAR_END, mode], stdout=subprocess.PIPE, text=True)
    try:
        far = ("127.0.0.1", int(proc.stdout.readline()))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", 0))
            sock.sendto(sp_raw, far)
            cpu = _cpu_s(proc.pid)
            rate = _peer(sock, far, sp_raw, steps, False)
            cpu = _cpu_s(proc.pid) - cpu
            sock.sendto(b"", far)  # an empty datagram ends the far end
    finally:
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return rate, cpu / steps


_ECHO_PEER = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1], flush=True)
sim = ("127.0.0.1", int(sys.argv[1]))
frames = [bytes.fromhex(h) for h in sys.argv[2].split(",")]
marker = (375).to_bytes(3, "little")  # ACTUATOR_OUTPUT_STATUS closes a step
buf = bytearray(65536)
for f in frames[:-1]:  # one message per step until armed in offboard, then the setpoint every step
    s.sendto(f, sim)
    while marker not in buf[:s.recv_into(buf)]:
        pass
while True:
    s.sendto(frames[-1], sim)
    while marker not in buf[:s.recv_into(buf)]:
        pass
"""


def udp_step_sections(steps: int) -> tuple[float, dict[str, float]]:
    """(process CPU us per step, {section: thread CPU us per step}) of the simulator's UDP lockstep loop run in
    this process against a trivial peer process: where a step's CPU goes once a socket and a wait are in the
    loop. Each section is timed by a wrapper (two clock reads, about 1 us, counted in the section)."""
    import socket
    import subprocess
    import sys
    from dataclasses import replace

    from sim.autopilot.transport import mavlink
    from sim.cli import setup_from_argv
    from sim.setup import build_server

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
    sp = _hover_setpoint(0.46).pack(mav)
    nan = [float("nan")] * 6
    arm = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, *nan).pack(mav)
    offboard = mavlink.MAVLink_command_long_message(1, 1, 176, 0, 129, 6, 0, *nan[:4]).pack(mav)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    setup = replace(setup_from_argv(["--lockstep", "--bind", f"127.0.0.1:{port}"]), quiet=True, remote=None)
    srv = build_server(setup)
    clock = time.thread_time_ns
    spent: dict[str, int] = {}

    def timed(obj: object, name: str, label: str) -> None:
        real = getattr(obj, name)

        def wrapper(*args: object) -> object:
            t = clock()
            try:
                return real(*args)
            finally:
                spent[label] = spent.get(label, 0) + clock() - t

        setattr(obj, name, wrapper)

    tr = srv.transport
    timed(tr, "receive_datagram", "blocking receive (wait, wake-up, decode)")
    timed(srv, "_handle", "dispatch and setpoint")
    timed(srv.ap, "step", "autopilot and physics step")
    timed(srv, "_send_due", "telemetry encode")
    timed(tr, "send", "sendto")
    frames = ",".join(f.hex() for f in (sp + arm, sp + offboard, sp))
    peer = subprocess.Popen([sys.executable, "-c", _ECHO_PEER, str(port), frames], stdout=subprocess.PIPE,  # noqa: S603
                            text=True)
    try:
        assert peer.stdout is not None
        peer.stdout.readline()
        srv.config = replace(srv.config, duration=(steps + 3) * srv.ap.dt, lockstep_timeout=10.0)
        srv.running = True
        srv.publish_initial()
        c0 = time.process_time_ns()
        if srv._run_lockstep() != 0:
            raise TimeoutError("udp_step_sections: the peer stopped answering")
        cpu = (time.process_time_ns() - c0) / 1e3
    finally:
        peer.kill()
        peer.wait()
        srv.close()
    n = srv.ap._step_count
    if not (srv.ap.armed and srv.ap.mode.name == "OFFBOARD"):
        raise RuntimeError(f"udp_step_sections: the vehicle is not armed in offboard ({srv.ap.mode.name})")
    return cpu / n, {k: v / n / 1e3 for k, v in spent.items()}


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


def step_split_in(root: str, steps: int) -> tuple[float, float]:
    """step_split of the simulator in another source tree (its own process, the same interpreter)."""
    import subprocess
    import sys

    code = "import sys; from spgc_drone.bench.mavlink import step_split; print(*step_split(int(sys.argv[1])))"
    env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", code, str(steps)], cwd=root, env=env, capture_output=True,  # noqa: S603
                         text=True, check=True, timeout=600).stdout.split()
    return float(out[0]), float(out[1])


def _lockstep_rounds(steps: int, before: str | None) -> tuple[tuple[float, float], tuple[float, float] | None]:
    """((steps/s, CPU s per step) of this simulator, the same of the tree ``before`` or None), each the mean of
    two runs interleaved with the other tree's (before, this, before, this) when ``before`` is given."""
    mine: list[tuple[float, float]] = []
    theirs: list[tuple[float, float]] = []
    for _ in range(2 if before else 1):
        if before:
            r, _, c = lockstep_rate(steps, root=before)
            theirs.append((r, c))
        r, _, c = lockstep_rate(steps)
        mine.append((r, c))

    def mean(runs: list[tuple[float, float]]) -> tuple[float, float]:
        return float(np.mean([r for r, _ in runs])), float(np.mean([c for _, c in runs]))

    return mean(mine), (mean(theirs) if theirs else None)


def _before_rows(before: str, rate: float, sim_cpu: float, whole_us: float, old: tuple[float, float],
                 old_split: tuple[float, float]) -> list[dict]:
    old_rate, old_cpu = old
    note = f"baseline: the code in {before}, run interleaved with this one (mean of two runs each)"
    return [
        {"area": AREA, "name": "lockstep steps/s against the code before", "value": rate, "unit": "steps/s",
         "baseline": old_rate, "ratio": rate / old_rate, "note": note},
        {"area": AREA, "name": "simulator CPU per lockstep step against the code before", "value": sim_cpu * 1e6,
         "unit": "us", "baseline": old_cpu * 1e6, "ratio": sim_cpu / old_cpu, "note": note},
        {"area": AREA, "name": "in-process lockstep step against the code before", "value": whole_us, "unit": "us",
         "baseline": old_split[1], "ratio": whole_us / old_split[1],
         "note": f"baseline: the code in {before}; each in a fresh process, the code before first"},
    ]


def run(quick: bool = False) -> list[dict]:
    steps = 3000 if quick else 20000
    before = os.environ.get("SPGC_BENCH_BEFORE") or None
    udp, _ = baseline_rate("udp", steps)
    pym, pym_cpu = baseline_rate("pymavlink", steps)
    (rate, sim_cpu), old = _lockstep_rounds(steps, before)
    done = steps
    rate_dec, _, _ = lockstep_rate(steps, decode_all=True)
    rate_apart, _, cpu_apart = lockstep_rate(steps, share_core=False)
    udp_apart, _ = baseline_rate("udp", steps, share_core=False)
    with busy_loops(2):
        rate_busy, _, cpu_busy = lockstep_rate(steps)
        with flight_priority() as raised:  # as `spgc fly` runs the pair: above the busy loops
            rate_raised, _, _ = lockstep_rate(steps)
    _, _, paced_cpu = lockstep_rate(steps // 5, work_us=PACED_WORK_US)
    old_split = new_split = None
    if before:  # each in a fresh process of its own, one after the other (this process has run much already)
        from sim.autopilot.client import ROOT

        old_split, new_split = step_split_in(before, steps), step_split_in(str(ROOT), steps)
    physics_us, whole_us = step_split(steps)
    with shared_core():  # the peer it starts shares this thread's CPU, as a flight's simulator does
        udp_cpu, sections = udp_step_sections(steps)
    p50, p99, worst = realtime_jitter(2.0 if quick else 10.0)
    wire_us = sim_cpu * 1e6 - whole_us  # what the same step costs more with a socket and a wait between steps
    extra = (_before_rows(before, rate, sim_cpu, new_split[1], old, old_split)
             if before and old and old_split and new_split else [])
    return extra + [
        {
            "area": AREA,
            "name": "lockstep steps/s (1 kHz physics, 3 msgs out + 1 in per step)",
            "value": rate,
            "unit": "steps/s",
            "baseline": pym,
            "ratio": rate / pym,
            "note": f"{done} steps, the simulator and its peer on one CPU (as `spgc fly` runs them), target "
                    "10,000; baseline: pymavlink packing the same mix in a second process (no physics), same peer",
        },
        {
            "area": AREA,
            "name": "lockstep steps/s against the raw UDP limit",
            "value": rate,
            "unit": "steps/s",
            "baseline": udp,
            "ratio": rate / udp,
            "note": "baseline: a second process answering each setpoint at once with a fixed datagram of the mix",
        },
        {
            "area": AREA,
            "name": "simulator CPU per lockstep step (physics + MAVLink)",
            "value": sim_cpu * 1e6,
            "unit": "us",
            "baseline": pym_cpu * 1e6,
            "ratio": sim_cpu / pym_cpu if pym_cpu > 0 else None,
            "note": "process CPU time (steady under load); baseline: the pymavlink far end's, without physics; "
                    f"the same step in-process (no sockets) {whole_us:.0f} us, so {wire_us:.0f} us go to the "
                    "socket calls and waking up for each step",
        },
        {
            "area": AREA,
            "name": "lockstep steps/s, the scheduler's placement (--separate-cores)",
            "value": rate_apart,
            "unit": "steps/s",
            "baseline": rate,
            "ratio": rate_apart / rate,
            "note": f"baseline: the first row (the simulator and its peer on one CPU); simulator CPU "
                    f"{cpu_apart * 1e6:.0f} us a step; the raw UDP limit so placed {udp_apart:,.0f} steps/s (a "
                    "hand-over to another core wakes it)",
        },
        {
            "area": AREA,
            "name": "lockstep steps/s, two busy loops beside it",
            "value": rate_busy,
            "unit": "steps/s",
            "baseline": rate,
            "ratio": rate_busy / rate,
            "note": f"one CPU for both, as the first row, beside two processes spinning at the same nice; "
                    f"simulator CPU {cpu_busy * 1e6:.0f} us a step; baseline: the first row",
        },
        {
            "area": AREA,
            "name": "lockstep steps/s, two busy loops beside it, at `spgc fly`'s raised priority",
            "value": rate_raised,
            "unit": "steps/s",
            "baseline": rate_busy,
            "ratio": rate_raised / rate_busy,
            "note": f"the simulator and its peer at {raised.text()}; the busy loops at nice "
                    f"{os.getpriority(os.PRIO_PROCESS, 0)}; baseline: the row above, at the same nice as the loops",
        },
        {
            "area": AREA,
            "name": "lockstep steps/s, controller decodes every frame (pymavlink)",
            "value": rate_dec,
            "unit": "steps/s",
            "baseline": rate,
            "ratio": rate_dec / rate,
            "note": "baseline: the first row",
        },
        {
            "area": AREA,
            "name": f"simulator CPU per lockstep step, the peer busy {PACED_WORK_US:.0f} us before each answer",
            "value": paced_cpu * 1e6,
            "unit": "us",
            "baseline": sim_cpu * 1e6,
            "ratio": paced_cpu / sim_cpu,
            "note": "baseline: the same simulator answered at once (the first rows); the same work costs more CPU "
                    "when the simulator waits for a peer at a companion's pace (it starts each step cold), which "
                    "is why a flight's simulator CPU per step is above the trivial peer's",
        },
        {
            "area": AREA,
            "name": "simulator physics CPU per lockstep step (in-process, no sockets)",
            "value": physics_us,
            "unit": "us",
            "baseline": whole_us,
            "ratio": physics_us / whole_us,
            "note": f"baseline: the whole step (physics + MAVLink encode/decode + dispatch) in the same process, "
                    f"{whole_us:.0f} us; a free wire would give at most {1e6 / physics_us:,.0f} steps/s",
        },
        {
            "area": AREA,
            "name": "UDP lockstep step CPU by section (server in the bench's process, trivial peer, one CPU)",
            "value": udp_cpu,
            "unit": "us",
            "baseline": whole_us,
            "ratio": udp_cpu / whole_us,
            "note": "baseline: the same step in-process; sections (thread CPU per step): "
                    + ", ".join(f"{k} {v:.0f}" for k, v in sections.items()),
        },
        {"area": AREA, "name": "real-time step period p50", "value": p50, "unit": "ms", "baseline": 1.0,
         "ratio": p50 / 1.0, "note": "baseline: the nominal 1 ms"},
        {"area": AREA, "name": "real-time step period p99", "value": p99, "unit": "ms", "baseline": 1.0,
         "ratio": p99 / 1.0, "note": f"max {worst:.1f} ms; baseline: the nominal 1 ms"},
    ]


if __name__ == "__main__":
    for row in run(quick=True):
        print(row)
