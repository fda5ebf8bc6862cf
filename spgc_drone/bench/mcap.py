"""Benchmarks of the run log: recorder throughput, container cost against mcap's Writer, report time.

The workload is a full-rate 1 kHz step as the companion logs it: /control/position (13 fields),
/control/attitude, /reference, /tube, /truth, 3 MAVLink frames in and 1 out, and the (rate-limited) pose.
"""

from __future__ import annotations

import io
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import cast

import numpy as np

AREA = "mcap"


def _frames() -> tuple[list[bytes], bytes]:
    from pymavlink.dialects.v20 import common as mav

    sim = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    comp = mav.MAVLink(None, srcSystem=1, srcComponent=191)
    q = [1.0, 0.0, 0.0, 0.0]
    ins = [
        bytes(sim.highres_imu_encode(1, *[0.1] * 9, 1013.0, 0.0, 0.0, 20.0, 0xFFFF, 0).pack(sim)),
        bytes(
            sim.odometry_encode(
                1, 1, 2, 1.0, 2.0, 3.0, q, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, [0.0] * 21, [0.0] * 21, 0, 0, 100
            ).pack(sim)
        ),
        bytes(sim.actuator_output_status_encode(1, 4, [500.0] * 4 + [0.0] * 28).pack(sim)),
    ]
    out = bytes(comp.set_actuator_control_target_encode(1, 0, 1, 1, [0.1] * 8).pack(comp))
    return ins, out


def write_workload(log_dir: Path, seconds: float, rate_hz: float = 1000.0) -> tuple[Path, int, float]:
    """Log `seconds` of sim time at `rate_hz`; returns (file, messages, wall seconds of recorder calls)."""
    from spgc_drone.log import events
    from spgc_drone.log.recorder import Recorder
    from spgc_drone.log.synthetic import WORLD

    ins, out = _frames()
    rng = np.random.default_rng(0)
    bank = rng.normal(size=(1009, 16, 3))  # values change every step, as in a flight (a reader cannot fold them)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    q_pose = cast("Sequence[float]", q)  # an array, as a flight passes it
    n = int(seconds * rate_hz)
    eps = np.full(3, 0.05)
    k_tube = np.full(3, 0.2)
    meta = {"name": "bench", "world": WORLD, "eps_lo": [0.05] * 3, "eps_hi": [0.05] * 3}
    with Recorder.create(log_dir, "bench", meta) as rec:
        rec.scene(0.0, WORLD, np.zeros((10, 3)), (np.ones((10, 3)), np.ones((10, 3))))
        rec.event(0.0, "info", events.TRACKING_START)
        t0 = time.perf_counter()
        for k in range(n):
            t = k / rate_hz
            v = bank[k % 1009]
            for f in ins:
                rec.mavlink(t, "in", f)
            rec.signal(
                "/control/position",
                t,
                e1=v[0] * 0.001,
                e2=v[1],
                P=v[2],
                z=v[3],
                z_dot=v[4],
                u=v[5],
                du=v[6],
                x2dot_0=v[7],
                u_0=v[8],
                eps_lo=eps,
                eps_hi=eps,
                violation=False,
                margin=v[9],
            )
            rec.signal(
                "/control/attitude", t, q_des=q, omega=v[10], alpha_des=v[11], alpha_f=v[12], tau=v[13], thrust=14.7
            )
            rec.signal("/reference", t, p_d=v[0], v_d=v[1], a_d=v[2], j_d=v[3])
            rec.signal("/tube", t, k_lo=k_tube + 0.01 * v[15], k_hi=k_tube - 0.01 * v[14])
            rec.signal("/truth", t, p=v[0], v=v[1], q=q, w=v[2], min_distance=0.5, collision=False)
            rec.pose(t, v[0], q_pose)
            rec.mavlink(t, "out", out)
        wall = time.perf_counter() - t0
        count = rec.message_count
        path = rec.path
    return path, count, wall


def _container_rows(quick: bool) -> list[dict]:
    from mcap.writer import CompressionType, Writer

    from spgc_drone.log.container import FastMcapWriter

    n = 50_000 if quick else 200_000
    payload = np.random.default_rng(1).normal(size=40).tobytes()  # ~320 B, like /control/position
    results = {}
    for name in ("mcap.Writer", "FastMcapWriter"):
        buf = io.BytesIO()
        if name == "mcap.Writer":
            w: Writer | FastMcapWriter = Writer(buf, chunk_size=256 * 1024, compression=CompressionType.ZSTD)
        else:
            w = FastMcapWriter(buf)
        w.start()
        sid = w.register_schema("x", "protobuf", b"")
        cid = w.register_channel("/x", "protobuf", sid)
        t0 = time.perf_counter()
        for k in range(n):
            w.add_message(cid, k * 1000, payload, k * 1000, k)
        w.finish()
        results[name] = n / (time.perf_counter() - t0)
    fast, ref = results["FastMcapWriter"], results["mcap.Writer"]
    return [
        {
            "area": AREA,
            "name": "container add_message (zstd, 320 B)",
            "value": round(fast),
            "unit": "msg/s",
            "baseline": round(ref),
            "ratio": round(fast / ref, 2),
            "note": "baseline: mcap.writer.Writer",
        }
    ]


def _loop_rows(quick: bool) -> list[dict]:
    """The in-process 1 kHz loop (physics + controller) with and without logging every sample."""
    try:
        from sim.params import SimConfig
        from spgc_drone.control.config import controller_preset
        from spgc_drone.control.quad import SPGCQuadController
        from spgc_drone.harness import run_closed_loop
        from spgc_drone.planning.circle import CircleReference
    except ImportError as exc:  # another area not there yet
        return [
            {
                "area": AREA,
                "name": "1 kHz loop with logging",
                "value": float("nan"),
                "unit": "%",
                "note": f"skipped: {exc}",
            }
        ]
    from spgc_drone.log.recorder import Recorder

    eps = np.full(3, 0.05)
    duration = 2.0 if quick else 10.0
    reference = CircleReference()

    def fly(on_step=None) -> float:
        ctrl = SPGCQuadController(controller_preset("default"), eps, eps, 1000.0)
        t0 = time.process_time()
        run_closed_loop(SimConfig(), ctrl, reference, duration, eps, eps, on_step=on_step)
        return time.process_time() - t0

    with tempfile.TemporaryDirectory() as d:
        rec = Recorder.create(d, "loop")
        P_d, V_d, A_d, J_d = reference.evaluate(np.arange(int(duration * 1000)) / 1000.0)

        def log_step(t, meas, step, state) -> None:
            k = min(int(round(t * 1000)), len(P_d) - 1)
            o = step.position
            rec.signal("/reference", t, p_d=P_d[k], v_d=V_d[k], a_d=A_d[k], j_d=J_d[k])
            rec.signal(
                "/control/position",
                t,
                e1=o.e1,
                e2=o.e2,
                P=o.P,
                z=o.z,
                z_dot=o.z_dot,
                u=step.u_applied,
                du=o.du,
                x2dot_0=step.x2dot_0,
                u_0=step.u_0,
                eps_lo=eps,
                eps_hi=eps,
                violation=bool(o.violation),
                margin=o.margin,
            )
            a = step.attitude
            rec.signal(
                "/control/attitude",
                t,
                q_des=step.q_des,
                omega=meas.gyro,
                alpha_des=a.alpha_des,
                alpha_f=a.alpha_f,
                tau=a.tau,
                thrust=step.thrust,
            )
            rec.signal("/truth", t, p=state.p, v=state.v, q=state.q, w=state.w, min_distance=1.0, collision=False)
            rec.pose(t, state.p, state.q)

        # interleaved, best of 3 each: the machine is shared and CPU time still jitters by tens of %
        bare, logged = float("inf"), float("inf")
        for _ in range(3):
            bare = min(bare, fly())
            logged = min(logged, fly(log_step))
        rec.close()
    extra = 100.0 * (logged / bare - 1.0)
    return [
        {
            "area": AREA,
            "name": "1 kHz in-process loop, logging every sample",
            "value": round(extra, 1),
            "unit": "% slower",
            "baseline": round(bare / duration * 1e3, 1),
            "ratio": round(logged / bare, 3),
            "note": f"target <= 25 %; {logged / duration * 1e3:.1f} us/step logged, baseline = us/step bare, CPU time",
        }
    ]


def read_and_decompress_s(path: Path) -> float:
    """Seconds to read an MCAP file and decompress every chunk, skipping all other records unparsed: the floor
    of any report that has to look at every message."""
    import struct

    import zstandard

    t0 = time.perf_counter()
    dec = zstandard.ZstdDecompressor()
    data = Path(path).read_bytes()
    u32, u64 = struct.Struct("<I"), struct.Struct("<Q")
    i, n, total = 8, len(data), 0  # after the magic
    while i + 9 <= n:
        opcode, length = data[i], u64.unpack_from(data, i + 1)[0]
        body = i + 9
        if opcode == 0x06:  # Chunk: start, end, uncompressed size, crc, compression, records
            size = u64.unpack_from(data, body + 16)[0]
            k = body + 28
            clen = u32.unpack_from(data, k)[0]
            compression = data[k + 4:k + 4 + clen]
            k += 4 + clen
            rlen = u64.unpack_from(data, k)[0]
            records = data[k + 8:k + 8 + rlen]
            total += len(dec.decompress(records, max_output_size=size) if compression == b"zstd" else records)
        elif opcode == 0x0F:  # DataEnd: the summary that follows is not needed
            break
        i = body + length
    elapsed = time.perf_counter() - t0
    return elapsed if total > 0 else float("nan")


def run(quick: bool = False) -> list[dict]:
    from spgc_drone.log.reader import open_log
    from spgc_drone.log.report import safety_report

    rows = _container_rows(quick) + _loop_rows(quick)
    with tempfile.TemporaryDirectory() as d:
        seconds = 30.0 if quick else 600.0
        path, count, wall = write_workload(Path(d), seconds)
        writer = rows[0].get("baseline") or float("nan")  # mcap.Writer's add_message rate, same run
        rows.append(
            {
                "area": AREA,
                "name": f"recorder, 1 kHz mix ({count} msgs)",
                "value": round(count / wall),
                "unit": "msg/s",
                "baseline": writer,
                "ratio": round(count / wall / writer, 2),
                "note": "target >= 100k msg/s; baseline: mcap.Writer.add_message of ready bytes (no encoding)",
            }
        )
        per_step = count / (seconds * 1000)
        rows.append(
            {
                "area": AREA,
                "name": "recorder cost per 1 kHz step",
                "value": round(wall / (seconds * 1000) * 1e6, 1),
                "unit": "us",
                "baseline": round(per_step / writer * 1e6, 1),
                "ratio": round(wall / (seconds * 1000) / (per_step / writer), 2),
                "note": f"{per_step:.1f} messages a step; baseline: mcap.Writer for as many ready messages",
            }
        )
        size = path.stat().st_size
        rows.append(
            {
                "area": AREA,
                "name": f"file size, {seconds:.0f} s at 1 kHz",
                "value": round(size / 1e6, 1),
                "unit": "MB",
                "note": f"{size / count:.0f} B/message, zstd",
            }
        )
        c0, t0 = time.process_time(), time.perf_counter()
        rep = safety_report(open_log(path))
        cpu, elapsed = time.process_time() - c0, time.perf_counter() - t0
        floor = read_and_decompress_s(path)
        rows.append(
            {
                "area": AREA,
                "name": f"open + report, {seconds:.0f} s log",
                "value": round(elapsed, 2),
                "unit": "s",
                "baseline": round(floor, 3),
                "ratio": round(elapsed / floor, 1) if floor > 0 else None,
                "note": ("target < 5 s for 600 s" if not quick else "full run measures 600 s")
                + f"; CPU {cpu:.2f} s; report ok={rep.ok}; baseline: reading and decompressing the file",
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m spgc_drone.bench.mcap",
                                description="The MCAP recorder's and reader's speed; one row per measurement.")
    p.add_argument("--quick", action="store_true", help="shorter runs (noisier figures)")
    args = p.parse_args(argv)
    for row in run(quick=args.quick):
        print(row)
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
