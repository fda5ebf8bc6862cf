"""When the telemetry counts as lost: no complete measurement for a while, whatever else still comes.

A measurement is HIGHRES_IMU, ODOMETRY and ACTUATOR_OUTPUT_STATUS together (spgc_drone.companion.telemetry).
An autopilot whose estimator died still sends heartbeats and the IMU; a link that lost one stream still carries
the others. So the flight's clock of "telemetry" runs from the last complete measurement, not from the last
frame, and when it runs out the watch names what did come in that time and what did not.

Three limits, all wall seconds: nothing at all from the link (``connect_timeout``: is anything there?), no first
measurement since the first frame (``first_timeout``: the autopilot answers but does not stream what the law
needs), and no measurement since the last one (``timeout``, the flight's ``telemetry_timeout``).
"""

from __future__ import annotations

from spgc_drone.companion.streamrate import MEASUREMENT_MESSAGES
from spgc_drone.companion.telemetry import SIM_TRUTH_COMPID

MEASUREMENT_NAMES = tuple(MEASUREMENT_MESSAGES.values())
"""HIGHRES_IMU, ODOMETRY, ACTUATOR_OUTPUT_STATUS: what one measurement is made of."""
FIRST_MEASUREMENT_TIMEOUT = 10.0
"""Wall s from the autopilot's first frame to its first complete measurement (a PX4 streams within a second
or two of its first heartbeat; its estimator's odometry within a few)."""


def _names(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


class MeasurementWatch:
    """Wall times of the last frame and of the last complete measurement, and which messages came since then.

    ``batch`` once per receive; ``expired`` says why the flight must end, or None. Only the batches without a
    measurement are looked into, so a flowing measurement costs a few assignments per receive."""

    def __init__(self, now: float, connect_timeout: float, first_timeout: float, timeout: float) -> None:
        self.connect_timeout = connect_timeout
        self.first_timeout = max(first_timeout, timeout)
        self.timeout = timeout
        self.last_rx = now
        self.connected = False  # a frame has come
        self.measured = False  # a complete measurement has come
        self.last_meas = now
        self._since: set[str] = set()  # message types since the last measurement (the first frame at first)

    def batch(self, now: float, msgs: list, measured: bool) -> None:
        if not msgs:
            return
        self.last_rx = now
        if measured:
            self.measured = self.connected = True
            self.last_meas = now
            if self._since:
                self._since.clear()
            return
        if not self.connected:
            self.connected = True
            self.last_meas = now  # the first measurement is awaited from the first frame on
        since = self._since
        for msg in msgs:
            name = msg.get_type()
            if name != "ODOMETRY" or msg.get_srcComponent() != SIM_TRUTH_COMPID:  # the simulator's truth is no part
                since.add(name)

    def expired(self, now: float, phase: str) -> str | None:
        """Why the telemetry counts as lost now (a sentence for the event and the exit message), or None."""
        if not self.connected and not self.measured:
            if now - self.last_rx <= self.connect_timeout:
                return None
            return (f"no autopilot answered in {self.connect_timeout:.1f} s: nothing received on the link (is the "
                    "autopilot running, and is the URL right?)")
        limit = self.timeout if self.measured else self.first_timeout
        if now - self.last_meas <= limit:
            return None
        what = self.missing()
        if not self.measured:
            return (f"no complete measurement in {limit:.1f} s since the autopilot answered: "
                    f"{what}; the law needs {_names(list(MEASUREMENT_NAMES))} (the vehicle was not armed)")
        return (f"telemetry lost for {limit:.1f} s in phase {phase}: {what}: stopped commanding (the autopilot's "
                "failsafe acts)")

    def missing(self) -> str:
        """What came since the last measurement and what did not, e.g. 'no ODOMETRY (heartbeats and HIGHRES_IMU
        came)'."""
        since = self._since
        if not since:
            return "nothing received"
        absent = [n for n in MEASUREMENT_NAMES if n not in since]
        came = (["heartbeats"] if "HEARTBEAT" in since else []) + [n for n in MEASUREMENT_NAMES if n in since]
        if not absent:
            return (f"{_names(list(MEASUREMENT_NAMES))} came but never made a complete measurement (their "
                    "time_usec never matched, or never all renewed)")
        others = "" if came else " (other messages only)"
        return f"no {_names(absent)}{others}" + (f" ({_names(came)} came)" if came else "")
