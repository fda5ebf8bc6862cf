"""`spgc fly --connect URL` where nothing answers: it says what it waits for and how long, and ends saying that no
autopilot answered (not that telemetry was lost, which it never had), with no figures of steps it never took;
what it printed before, the whole flight's line, reads as a person writes it (no -0.0), and its report says
nothing was flown (no segment in the air) and gives no PASS."""

from __future__ import annotations

import socket
from pathlib import Path

from spgc_drone.companion.run import EXIT_ABORTED, FlyRequest, fly_mission

HOVER = Path(__file__).resolve().parents[1] / "missions" / "hover.yaml"


def _silent_port() -> int:
    """A loopback UDP port nothing listens on (bound once to pick it, then released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_connect_to_a_port_nothing_listens_on_says_no_autopilot_answered(tmp_path, capsys):
    url = f"udpout://127.0.0.1:{_silent_port()}"
    out = fly_mission(FlyRequest(mission=str(HOVER), connect=url, startup_timeout=1.0, telemetry_timeout=1.0,
                                 log_dir=str(tmp_path)))
    printed = capsys.readouterr().out
    assert out.exit_code == EXIT_ABORTED
    assert out.error.startswith("no autopilot answered in 1.0 s") and "telemetry lost" not in out.error
    assert f"connecting to {url}: waiting up to 1 s for the autopilot" in printed
    assert "no control step" in printed and "us CPU per control step" not in printed
    assert "descent to the landing spot [5.0, 6.0, 0.0])" in printed  # the floor is z = 0.0, not -0.0
    assert "nothing flown (no arming and no vehicle data in the log)" in printed
    assert "a segment flown in the air" not in printed
    assert "VERDICT: INCOMPLETE" in printed
