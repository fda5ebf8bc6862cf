"""The controller acceptance cases of issue 2 and the stress cases of the ablation, as data.

Each case is a hidden plant change (sim.params) and a circle reference; tests, ``spgc ablation`` and the
benchmarks all read this one list, so the figures in the README and the tests cannot drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from sim.params import Disturbances, Gust, Payload, SensorNoise, SimConfig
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


def _sim(seed: int = 0, **disturbances) -> SimConfig:
    return SimConfig(disturbances=Disturbances(**disturbances), seed=seed)


_CIRCLE = CircleReference()
_WIND = (3.0, 0.0, 0.0)


def acceptance_cases() -> list[Case]:
    """Hover then a 2 m circle at 2 m/s, under each uncertainty the issue lists."""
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
