"""Replay of a lockstep flight log reproduces the companion's commands bit for bit; other gains differ."""

from pathlib import Path

import pytest

from spgc_drone.companion.replay import replay_log
from spgc_drone.companion.run import EXIT_OK, FlyRequest, fly_mission

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


@pytest.fixture(scope="module")
def hover_log(tmp_path_factory):
    out = fly_mission(FlyRequest(mission=str(MISSIONS / "hover.yaml"), quiet=True, inprocess=True,
                                 log_dir=str(tmp_path_factory.mktemp("replay"))))
    assert out.exit_code == EXIT_OK, out.error
    return out.log_path


def test_replay_reproduces_every_command_bit_for_bit(hover_log):
    result = replay_log(hover_log)
    assert result.frames_compared > 15_000
    assert result.bit_identical, result.text()


def test_replay_with_other_gains_shows_the_difference(hover_log):
    result = replay_log(hover_log, preset="paper")
    assert not result.bit_identical
    assert result.setpoint_diff["thrust"][0] > 0.0


def test_frames_differing_only_in_the_sequence_number_are_the_same_command():
    """Logs recorded before the companion numbered its frames (seq 0 in each) still compare command by command."""
    from spgc_drone.companion.codec import mavlink
    from spgc_drone.companion.replay import _same_frame

    old, new = mavlink.MAVLink(None, 1, 191), mavlink.MAVLink(None, 1, 191)
    new.seq = 77
    msg = mavlink.MAVLink_set_actuator_control_target_message(5, 0, 1, 1, [0.1, 0.0, 0.0, 0.5, 0, 0, 0, 0])
    a, b = msg.pack(old), msg.pack(new)
    assert a != b and _same_frame(a, b)
    other = mavlink.MAVLink_set_actuator_control_target_message(5, 0, 1, 1, [0.1, 0.0, 0.0, 0.6, 0, 0, 0, 0])
    assert not _same_frame(a, other.pack(new))


def test_a_cut_short_log_replays_bit_for_bit_up_to_its_last_command(hover_log, tmp_path):
    """A killed run's log (cut at any byte, as a crash leaves it) holds frames after its last recorded command:
    what answered them is not in the file, so it is not compared, and every command it holds is reproduced."""
    data = Path(hover_log).read_bytes()
    tails = 0
    for k in (3, 5, 7):  # tenths of the file
        cut = tmp_path / f"cut_{k}.mcap"
        cut.write_bytes(data[:len(data) * k // 10])
        result = replay_log(cut)
        assert result.cut_short and result.frames_compared > 0
        assert result.bit_identical, (k, result.text())
        assert "cut-short log holds" in result.text()
        tails += result.beyond_log > 0
    assert tails > 0  # some cuts fall between a measurement and its command: the case this guards


def test_replay_of_an_arm_log_is_refused_in_one_line(tmp_path):
    """The real CLI: an arm run's log (kind: arm) is not a flight to replay; it says so, exit 2, no traceback."""
    import subprocess
    import sys

    spgc = [sys.executable, "-m", "spgc_drone"]
    run = subprocess.run([*spgc, "arm", str(MISSIONS / "arm_task1.yaml"), "--duration", "0.2", "--log-dir",
                          str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    (log,) = tmp_path.glob("*.mcap")
    out = subprocess.run([*spgc, "replay", str(log)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip() == (f"spgc replay: {log}: the log of a robot-arm run (arm_task1, kind: arm); replay "
                                  "rebuilds quadrotor flights, the logs `spgc fly` writes")
