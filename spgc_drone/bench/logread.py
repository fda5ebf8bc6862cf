"""Benchmarks of reading long logs: `spgc log report`, `info`, `plot` and `compare` on a 30-minute 1 kHz log.

Each command runs in its own process, so its peak resident memory (``ru_maxrss``) is its own and not the
bench's. The same-run baseline is the library limit: reading the same file and decompressing every chunk
(``mcap`` summary, then ``zstandard`` or ``lz4`` as each chunk says), in one thread, nothing decoded. The
workload is the recorder's full 1 kHz mix (spgc_drone.bench.mcap.write_workload: 9.2 messages a step,
MAVLink frames included). Wall and CPU are both reported (they differ where ``reader.STREAM_AHEAD`` reads
ahead in a second thread).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

AREA = "logread"

_PRELUDE = """
import json, resource, sys, time
import numpy, zstandard
from mcap.reader import make_reader
from spgc_drone.log.reader import open_log
from spgc_drone.log.report import safety_report
def done(t0, c0, **extra):
    print(json.dumps(dict(wall=time.perf_counter() - t0, cpu=time.process_time() - c0,
                          rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, **extra)))
path = sys.argv[1]
t0, c0 = time.perf_counter(), time.process_time()
"""

_JOBS = {
    "baseline": """
import ctypes, lz4.frame
try:  # lz4 returns a fresh 256 KiB buffer a chunk: keep glibc from mmap/munmap-ing (and faulting) each one,
    ctypes.CDLL("libc.so.6").mallopt(-3, 1 << 24)  # M_MMAP_THRESHOLD, so the baseline is the decompressor's
    ctypes.CDLL("libc.so.6").mallopt(-1, 1 << 26)  # M_TRIM_THRESHOLD; (the reader's heap does not fault so)
except OSError:
    pass
with open(path, "rb") as f:
    chunks = make_reader(f).get_summary().chunk_indexes
    total = 0
    z = zstandard.ZstdDecompressor()
    for ci in chunks:
        f.seek(ci.chunk_start_offset)
        rec = f.read(ci.chunk_length)
        data = memoryview(rec)[len(rec) - ci.compressed_size:]
        if ci.compression == "lz4":
            total += len(lz4.frame.decompress(data))
        else:
            total += len(z.decompress(data, max_output_size=ci.uncompressed_size))
done(t0, c0, bytes=total, compression=sorted({ci.compression for ci in chunks}))
""",
    "report": """
rep = safety_report(open_log(path))
done(t0, c0, ok=bool(rep.ok), samples=rep.samples)
""",
    "plot": """
import tempfile
from spgc_drone.log.plots import plot_run
with tempfile.TemporaryDirectory() as d:
    made = plot_run(open_log(path), d)
done(t0, c0, figures=len(made))
""",
    "compare": """
from spgc_drone.log.report import compare_runs
cmp = compare_runs([open_log(path), open_log(path)], ["a", "b"])
done(t0, c0, runs=len(cmp.reports))
""",
    "info": """
run = open_log(path)
n = sum(info.count for info in run.topics.values())
done(t0, c0, messages=n, duration=run.duration)
""",
}


def measure(job: str, path: Path) -> dict:
    """Run one job in a fresh interpreter; its wall and CPU seconds (after imports) and peak RSS in MB."""
    out = subprocess.run([sys.executable, "-c", _PRELUDE + _JOBS[job], str(path)], capture_output=True,
                         text=True, timeout=900)
    if out.returncode != 0:
        raise RuntimeError(f"{job}: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else out.returncode}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _row(name: str, value: float, unit: str, baseline: float, note: str, digits: int = 2) -> dict:
    """One table row against the same-run baseline (the read + decompress process)."""
    return {"area": AREA, "name": name, "value": round(value, digits), "unit": unit,
            "baseline": round(baseline, 2), "ratio": round(value / max(baseline, 1e-9), 2), "note": note}


def rows_for(path: Path, seconds: float) -> list[dict]:
    base = measure("baseline", path)
    rep = measure("report", path)
    info = measure("info", path)
    plot = measure("plot", path)
    cmp = measure("compare", path)
    size = path.stat().st_size / 1e6
    label = f"{seconds / 60:.0f}-minute" if seconds >= 60 else f"{seconds:.0f} s"
    what = f"baseline = read + decompress every chunk of the same {size:.0f} MB file ({'/'.join(base['compression'])})"
    return [
        _row(f"spgc log report, {label} 1 kHz log", rep["wall"], "s", base["wall"],
             f"wall; target < 5 s for 30 min; CPU {rep['cpu']:.2f} s; {rep['samples']} samples, ok={rep['ok']}; "
             f"{what}, wall (CPU {base['cpu']:.2f} s)"),
        _row(f"spgc log report CPU, {label} log", rep["cpu"], "s", base["cpu"],
             f"process CPU time (every thread); {what}, CPU"),
        _row(f"spgc log report peak RSS, {label} log", rep["rss_mb"], "MB", base["rss_mb"],
             "target < 500 MB for 30 min; ru_maxrss of its own process (imports included); "
             "baseline = the read + decompress process", digits=0),
        _row(f"spgc log info, {label} log", info["wall"], "s", base["wall"],
             f"summary only; peak RSS {info['rss_mb']:.0f} MB; {info['messages']} messages", digits=3),
        _row(f"spgc log plot, {label} log", plot["wall"], "s", base["wall"],
             f"CPU {plot['cpu']:.2f} s, peak RSS {plot['rss_mb']:.0f} MB (streamed reduction); "
             f"{plot['figures']} figures"),
        _row(f"spgc log compare, the {label} log against itself", cmp["wall"], "s", base["wall"],
             f"two reports; CPU {cmp['cpu']:.2f} s, peak RSS {cmp['rss_mb']:.0f} MB"),
    ]


def run(quick: bool = False) -> list[dict]:
    from spgc_drone.bench.mcap import write_workload

    seconds = 60.0 if quick else 1800.0
    with tempfile.TemporaryDirectory() as d:
        path, _, _ = write_workload(Path(d), seconds)
        return rows_for(path, seconds)


def main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m spgc_drone.bench.logread",
                                description="Read a long log with spgc log report, info, plot and compare; "
                                            "one row per measurement (writes a 30-minute log first, unless --file).")
    p.add_argument("--file", nargs=2, metavar=("LOG", "SECONDS"), help="measure an existing log of SECONDS")
    p.add_argument("--quick", action="store_true", help="a 60 s log instead of 30 minutes")
    args = p.parse_args(argv)
    rows = rows_for(Path(args.file[0]), float(args.file[1])) if args.file else run(quick=args.quick)
    for row in rows:
        print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
