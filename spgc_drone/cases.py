"""The controller acceptance cases and the stress cases of the ablation, as data.

Each case is a hidden plant change (sim.params) and a circle reference; tests, ``spgc ablation`` and the
benchmarks all read this one list, so the figures in the README and the tests cannot drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from sim.params import Disturbances, Gust, Payload, Push, SensorNoise, SimConfig
from spgc_drone.planning.circle import CircleReference

PAPER_NOISE = SensorNoise(accel=0.05, gyro=0.005, position=0.005, velocity=0.01)
"""Case 6 noise, 1-sigma per 1 kHz sample: accel 0.05 m/s^2, gyro 0.005 rad/s, position 5 mm, velocity 1 cm/s."""


@dataclass(frozen=True)
class Case:
    """One closed-loop scenario: the true plant, the reference and how long to fly it."""

    name: str
    sim: SimConfig
    reference: CircleReference
    duration: float = 15.0
    stress: bool = False
    control_rate_hz: float | None = None  # None: the physics rate
    settle_from: float | None = None  # from here on (3 s after the disturbance ended) e must stay inside eps
    lost_error: float = 1.0  # m: a true error beyond this is a loss of control (the harness stops)


def _sim(seed: int = 0, **disturbances) -> SimConfig:
    return SimConfig(disturbances=Disturbances(**disturbances), seed=seed)


_CIRCLE = CircleReference()
_WIND = (3.0, 0.0, 0.0)


def acceptance_cases() -> list[Case]:
    """Hover then a 2 m circle at 2 m/s, under each uncertainty of the acceptance table."""
    return [
        Case("nominal", _sim(), _CIRCLE),
        Case("mass +30%", _sim(mass_scale=1.3), _CIRCLE),
        Case("mass -30%", _sim(mass_scale=0.7), _CIRCLE),
        Case("payload 0.3 kg at 5 s", _sim(payload=Payload(0.3, 5.0)), _CIRCLE),
        Case("wind 3 + 1-cos gust 2", _sim(wind=_WIND, gusts=(Gust(8.0, (2.0, 0, 0), "one_minus_cos", 1.0),)),
             _CIRCLE),
        Case("wind 3 + step gust 2", _sim(wind=_WIND, gusts=(Gust(8.0, (2.0, 0, 0), "step"),)), _CIRCLE),
        Case("sensor noise", replace(_sim(seed=1), sensors=PAPER_NOISE), _CIRCLE),
        Case("motor tau 60 ms (assumed 30)", _sim(motor_tau=0.06), _CIRCLE),
        Case("step gust 5", _sim(gusts=(Gust(8.0, (5.0, 0, 0), "step"),)), _CIRCLE),
    ]


def stress_cases() -> list[Case]:
    """Beyond the acceptance envelope: a faster circle and large step gusts."""
    return [
        Case("circle 3 m/s", _sim(), replace(_CIRCLE, speed=3.0), stress=True),
        Case("step gust 8", _sim(gusts=(Gust(8.0, (8.0, 0, 0), "step"),)), _CIRCLE, stress=True),
        Case("step gust 10", _sim(gusts=(Gust(8.0, (10.0, 0, 0), "step"),)), _CIRCLE, stress=True),
        Case("step gust 12", _sim(gusts=(Gust(8.0, (12.0, 0, 0), "step"),)), _CIRCLE, stress=True),
        Case("step gust 16", _sim(gusts=(Gust(8.0, (16.0, 0, 0), "step"),)), _CIRCLE, stress=True),
        Case("step gust 18", _sim(gusts=(Gust(8.0, (18.0, 0, 0), "step"),)), _CIRCLE, stress=True),
        Case("circle 4 m/s", _sim(), replace(_CIRCLE, speed=4.0), stress=True),
    ]


def _tug_ramp(force: float, t_up: float = 2.0, t_hold: float | None = None, t_down: float = 0.0, t0: float = 8.0,
              steps: int = 40, axis: int = 1) -> tuple[Push, ...]:
    """A sideways tug that grows linearly to ``force`` N over ``t_up`` s, then stays (``t_hold`` None) or holds
    ``t_hold`` s and shrinks to zero over ``t_down`` s: a staircase of ``steps`` equal pushes each way, a
    disturbance of bounded rate (force / t_up N/s)."""
    forever = 1e6
    out = []

    def push(start: float, f: float) -> Push:
        vec = [0.0, 0.0, 0.0]
        vec[axis] = f
        return Push(t_start=start, duration=forever, force=(vec[0], vec[1], vec[2]))

    for k in range(steps):
        out.append(push(t0 + k * t_up / steps, force / steps))
    if t_hold is not None:
        t1 = t0 + t_up + t_hold
        for k in range(steps):
            out.append(push(t1 + (k + 1) * t_down / steps, -force / steps))
    return tuple(out)


def _tug(force: float, duration: float, t0: float = 8.0, axis: int = 1) -> tuple[Push, ...]:
    f = [0.0, 0.0, 0.0]
    f[axis] = force
    return (Push(t_start=t0, duration=duration, force=(f[0], f[1], f[2])),)


def family_cases(seed: int = 1, scale: float = 1.0) -> list[Case]:
    """The disturbance families the barrier is judged on (``spgc ablation --families``).

    ``scale`` multiplies every magnitude (gust speeds, forces, circle speeds above 2 m/s, noise levels) and
    ``seed`` drives the sensor noise, so the table can be re-flown off its own points.
    """
    s = scale
    noisy = lambda k: replace(_sim(seed=seed), sensors=_scaled_noise(k * s))  # noqa: E731
    cases = [Case(f"step gust {v * s:g}", _sim(gusts=(Gust(8.0, (v * s, 0, 0), "step"),)), _CIRCLE)
             for v in (5.0, 8.0, 12.0, 16.0, 18.0)]
    cases += [Case(f"1-cos gust {v * s:g} over 1 s",
                   _sim(gusts=(Gust(8.0, (v * s, 0, 0), "one_minus_cos", 1.0),)), _CIRCLE) for v in (8.0, 12.0, 16.0)]
    cases += [Case(f"tug ramp {f * s:g} N over 2 s", _sim(pushes=_tug_ramp(f * s)), _CIRCLE) for f in (8.0, 12.0, 16.0)]
    cases += [Case(f"tug {10 * s:g} N over 0.5 s, 1 s, off", _sim(pushes=_tug_ramp(10.0 * s, 0.5, 1.0, 0.5, steps=20)),
                   _CIRCLE),
              Case(f"shove {30 * s:g} N for 0.4 s", _sim(pushes=_tug(30.0 * s, 0.4)), _CIRCLE, lost_error=5.0)]
    cases += [Case(f"circle {2 + (v - 2) * s:g} m/s", _sim(), replace(_CIRCLE, speed=2 + (v - 2) * s))
              for v in (3.0, 3.5, 4.0, 4.5)]
    cases += [Case("motor lag 80 ms", _sim(motor_tau=0.08), _CIRCLE),
              Case(f"motor lag 80 ms + tug ramp {10 * s:g} N", _sim(motor_tau=0.08, pushes=_tug_ramp(10.0 * s)),
                   _CIRCLE),
              Case(f"mass +30% + tug ramp {10 * s:g} N", _sim(mass_scale=1.3, pushes=_tug_ramp(10.0 * s)), _CIRCLE)]
    cases += [Case(f"noise {k * s:g}x", noisy(k), _CIRCLE) for k in (4.0, 6.0, 8.0)]
    cases += [Case(f"rate {r:g} Hz + step gust {8 * s:g}", _sim(gusts=(Gust(8.0, (8.0 * s, 0, 0), "step"),)), _CIRCLE,
                   control_rate_hz=r) for r in (100.0, 250.0, 500.0, 1000.0)]
    return [replace(c, duration=FAMILY_DURATION, settle_from=_settle_from(c)) for c in cases]


FAMILY_DURATION = 16.0


def _settle_from(case: Case) -> float | None:
    """3 s after the case's disturbance has ended (a gust or a tug that stays on has ended once it is fully
    on); None if it has none."""
    d = case.sim.disturbances
    ends = [p.t_start + (p.duration if p.duration < 1e5 else 0.0) for p in d.pushes]
    ends += [g.t_start + (0.0 if g.shape == "step" else g.duration) for g in d.gusts]
    return max(ends) + 3.0 if ends else None


def _scaled_noise(k: float) -> SensorNoise:
    n = PAPER_NOISE
    return replace(n, accel=k * n.accel, gyro=k * n.gyro, position=k * n.position, velocity=k * n.velocity)
