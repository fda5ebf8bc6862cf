"""A step's bookkeeping behind its setpoint: the queue keeps order, and the log it writes is the direct one."""

from __future__ import annotations

import hashlib
from pathlib import Path

from mcap.reader import make_reader

from spgc_drone.companion.aftersend import AfterSetpoint, HeldRecorder
from spgc_drone.log.recorder import Recorder


def test_held_calls_wait_for_the_release_and_run_in_order():
    after, seen = AfterSetpoint(), []
    after.call(seen.append, "now")
    assert seen == ["now"]
    after.hold()
    after.call(seen.append, "a")
    after.call(lambda: after.call(seen.append, "b, asked for by a queued call"))
    after.call(seen.append, "c")
    assert seen == ["now"]  # nothing runs while the step is held
    after.release()
    assert seen == ["now", "a", "b, asked for by a queued call", "c"]
    after.release()  # idempotent: nothing runs twice
    assert len(seen) == 4


def _messages(path: Path) -> list[tuple]:
    with open(path, "rb") as fh:
        return [(ch.topic, m.log_time, m.sequence, hashlib.sha1(m.data).hexdigest())
                for _, ch, m in make_reader(fh).iter_messages(log_time_order=False)]


def _steps(rec, after: AfterSetpoint | None) -> None:
    """Three steps as the flight loop writes them: frames in, an event, the setpoint out, then the signals."""
    held = HeldRecorder(rec, after) if after is not None else rec
    for k in range(3):
        t = 0.4 * k  # crosses the recorder's once-a-second periodic writes
        if after is not None:
            after.hold()
        held.mavlink(t, "in", bytes([0xFD, k, 1, 2]))
        held.event(t, "info", f"phase change {k}")
        held.signal("/truth", t, p=(1.0, 2.0, float(k)), collision=False)
        held.mavlink(t, "out", bytes([0xFD, 9, k]))
        if after is not None:
            after.release()
        rec.signal("/reference", t, p_d=(0.0, 0.0, float(k)))
        rec.pose(t, (0.0, 0.0, float(k)), (1.0, 0.0, 0.0, 0.0))


def test_the_held_log_is_the_direct_log_message_for_message(tmp_path):
    paths = []
    for name, after in (("direct", None), ("held", AfterSetpoint())):
        rec = Recorder.create(tmp_path / name, "steps", {"mission_name": "steps"}, unix_epoch_ns=10**18)
        _steps(rec, after)
        rec.close()
        paths.append(rec.path)
    direct, held = (_messages(p) for p in paths)
    assert len(direct) > 12
    assert held == direct


def test_a_prefetched_grid_block_is_a_lookup_with_the_same_numbers():
    """prefetch (after a setpoint) fills the block the next step reads: at() there then evaluates nothing, and
    returns what a timeline that filled the block itself returns, bit for bit."""
    import numpy as np

    from spgc_drone.companion.timeline import SampledTimeline
    from spgc_drone.mission import load_mission
    from spgc_drone.planning import plan_mission
    from spgc_drone.planning.whole_flight import plan_flight

    mission = load_mission(Path(__file__).resolve().parents[1] / "missions" / "hover.yaml")
    fp = plan_flight(plan_mission(mission), ground_z=0.0, hold_time=mission.duration_hold)

    class Counted:  # the plan's own reference, its evaluations counted
        def __init__(self, ref):
            self.ref, self.calls, self.duration = ref, 0, ref.duration

        def evaluate(self, t):
            self.calls += 1
            return self.ref.evaluate(t)

    counted = Counted(fp.reference)
    ahead = SampledTimeline(counted, 1000.0, fp.tube, fp.tracking_start, fp.tracking_end)
    plain = SampledTimeline(fp.reference, 1000.0, fp.tube, fp.tracking_start, fp.tracking_end)
    t = fp.tracking_start + 0.2501  # inside the tube's window, in a block not filled at construction
    ahead.prefetch(t)
    calls = counted.calls
    got = ahead.at(t), ahead.tube_at(t)
    assert counted.calls == calls  # a lookup: the block was filled by prefetch
    want = plain.at(t), plain.tube_at(t)
    assert got == want and all(np.isfinite(want[0][0]))


def test_a_prefetch_skipped_inside_the_ready_span_never_leaves_a_block_unfilled():
    """prefetch returns at once inside the span its last fill made ready: every time in that span must find
    its reference and tube blocks filled (walked here step by step across block and tube-window edges)."""
    from spgc_drone.companion.timeline import SampledTimeline
    from spgc_drone.mission import load_mission
    from spgc_drone.planning import plan_mission
    from spgc_drone.planning.whole_flight import plan_flight

    mission = load_mission(Path(__file__).resolve().parents[1] / "missions" / "hover.yaml")
    fp = plan_flight(plan_mission(mission), ground_z=0.0, hold_time=mission.duration_hold)
    for rate, step in ((1000.0, 1e-3), (250.0, 1.3e-3)):  # on the grid, and off it (a jittered stream)
        timeline = SampledTimeline(fp.reference, rate, fp.tube, fp.tracking_start, fp.tracking_end, block_s=0.05)
        t, skipped = -0.01, 0
        while t < fp.duration + 1.5:
            skipped += timeline._ready_lo <= t < timeline._ready_hi  # the quick return
            timeline.prefetch(t)
            assert timeline.index(t) // timeline._block in timeline._blocks, t
            if timeline.tube_start - 0.5 / rate <= t <= timeline.tube_end + 0.5 / rate:
                k = min(max(round((t - timeline.tube_start) * rate), 0), timeline._n_tube - 1)
                assert k // timeline._block in timeline._tube_blocks, t
            t += step
        assert skipped > 0.8 * (fp.duration / step)  # most calls are the quick return
