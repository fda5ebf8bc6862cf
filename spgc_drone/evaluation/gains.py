"""The baselines' tunable gains, how a controller is built from them, and the tuned-gains files.

``spgc tune`` (spgc_drone.evaluation.tuning) searches these gains; the registry's ``px4-tuned``, ``se3-tuned``
and ``indi-tuned`` build their controllers from the files it writes (spgc_drone/evaluation/tuned/*.yaml).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

TUNED_DIR = Path(__file__).resolve().parent / "tuned"


@dataclass(frozen=True)
class Tunable:
    """One searched gain: its box [lo, hi], searched on a log scale when ``log``, and the untuned default."""

    name: str
    lo: float
    hi: float
    default: float
    log: bool = False

    def decode(self, x: float) -> float:
        """The gain at the normalised coordinate x in [0, 1]."""
        if self.log:
            return float(math.exp(math.log(self.lo) + x * (math.log(self.hi) - math.log(self.lo))))
        return float(self.lo + x * (self.hi - self.lo))

    def encode(self, value: float) -> float:
        if self.log:
            return (math.log(value) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (value - self.lo) / (self.hi - self.lo)


# PX4's parameter names and ranges (sim/autopilot/params.py), narrowed where PX4's range is far beyond a
# stable value for this vehicle (noted): roll and pitch share their gains, as on a symmetric quad.
PX4_TUNABLES = (
    Tunable("MPC_XY_P", 0.1, 2.0, 0.95),
    Tunable("MPC_XY_VEL_P_ACC", 1.2, 5.0, 1.8),
    Tunable("MPC_XY_VEL_I_ACC", 0.0, 10.0, 0.4),  # PX4 allows 0-60
    Tunable("MPC_XY_VEL_D_ACC", 0.1, 2.0, 0.2),
    Tunable("MPC_Z_P", 0.1, 1.5, 1.0),
    Tunable("MPC_Z_VEL_P_ACC", 2.0, 15.0, 4.0),
    Tunable("MPC_Z_VEL_I_ACC", 0.2, 3.0, 2.0),
    Tunable("MC_ROLL_P", 2.0, 12.0, 6.5),  # and MC_PITCH_P
    Tunable("MC_ROLLRATE_P", 0.05, 0.6, 0.15, log=True),  # and MC_PITCHRATE_P
    Tunable("MC_ROLLRATE_I", 0.0, 2.0, 0.2),  # and MC_PITCHRATE_I; PX4 allows 0-10
    Tunable("MC_ROLLRATE_D", 0.0, 0.02, 0.003),  # and MC_PITCHRATE_D; PX4 allows 0-0.1
)
SE3_TUNABLES = (
    Tunable("kx", 2.0, 120.0, 6.5, log=True),
    Tunable("kv", 1.0, 30.0, 4.0, log=True),
    Tunable("kR", 50.0, 2000.0, 220.0, log=True),  # roll and pitch; yaw keeps 40
    Tunable("kW", 5.0, 100.0, 26.0, log=True),  # roll and pitch; yaw keeps 10
)
INDI_TUNABLES = (
    Tunable("kx", 2.0, 120.0, 37.0, log=True),
    Tunable("kv", 1.0, 30.0, 12.0, log=True),
    Tunable("ki", 0.0, 60.0, 0.0),
    Tunable("kj", 0.0, 1.0, 0.0),
    Tunable("att_kp", 50.0, 2000.0, 220.0, log=True),
    Tunable("att_kd", 5.0, 100.0, 26.0, log=True),
    Tunable("filter_hz", 8.0, 60.0, 25.0, log=True),
)
TUNABLES: dict[str, tuple[Tunable, ...]] = {"px4": PX4_TUNABLES, "se3": SE3_TUNABLES, "indi": INDI_TUNABLES}
_MIRRORED = {"MC_ROLL_P": "MC_PITCH_P", "MC_ROLLRATE_P": "MC_PITCHRATE_P", "MC_ROLLRATE_I": "MC_PITCHRATE_I",
             "MC_ROLLRATE_D": "MC_PITCHRATE_D"}


def defaults(controller: str) -> dict[str, float]:
    return {t.name: t.default for t in tunables(controller)}


def tunables(controller: str) -> tuple[Tunable, ...]:
    try:
        return TUNABLES[controller]
    except KeyError:
        raise ValueError(f"cannot tune {controller!r}; expected one of {sorted(TUNABLES)}") from None


# -- gains -> controller ----------------------------------------------------------------------------------

def px4_gains(values: dict[str, float]):
    """PX4Gains with the given parameters (SI units as PX4Gains holds them); roll gains also set pitch."""
    from sim.autopilot.px4_control import PX4Gains

    kw = {k: float(v) for k, v in values.items()}
    for roll, pitch in _MIRRORED.items():
        if roll in kw:
            kw.setdefault(pitch, kw[roll])
    return replace(PX4Gains(), **kw)


def se3_gains(values: dict[str, float]):
    """SE3Gains: kx, kv on all three axes; kR, kW on roll and pitch (yaw keeps the default's)."""
    from spgc_drone.evaluation.se3 import SE3Gains

    g = SE3Gains()
    kw: dict[str, Any] = {}  # SE3Gains.replace takes each field by name
    for name in ("kx", "kv"):
        if name in values:
            kw[name] = (float(values[name]),) * 3
    for name in ("kR", "kW"):
        if name in values:
            kw[name] = (float(values[name]), float(values[name]), getattr(g, name)[2])
    return replace(g, **kw)


def build(controller: str, values: dict[str, float], vehicle, eps_lo, eps_hi, rate_hz: float,
          n: int | None = None):
    """A fresh ``controller`` (px4, se3, indi) with the given gains for the nominal ``vehicle``.

    ``n``: px4's cascade and the INDI peer for N vehicles at once (se3 flies any N as it is).
    """
    if controller == "px4":
        from spgc_drone.evaluation.baseline import PX4Baseline

        return PX4Baseline(vehicle, eps_lo, eps_hi, rate_hz, gains=px4_gains(values), n=n)
    if controller == "se3":
        from spgc_drone.evaluation.se3 import SE3Controller

        return SE3Controller(vehicle, np.asarray(eps_lo, float), np.asarray(eps_hi, float), se3_gains(values))
    if controller == "indi":
        from spgc_drone.evaluation.indi_peer import INDIPositionPeer, indi_gains_from_dict

        return INDIPositionPeer(vehicle, eps_lo, eps_hi, rate_hz, indi_gains_from_dict(values), n=n)
    raise ValueError(f"cannot build {controller!r}; expected one of {sorted(TUNABLES)}")


# -- the training set and the objective -------------------------------------------------------------------


def load_gains(path) -> tuple[str, dict[str, float]]:
    """(controller, gains) of a tuned-gains file; ValueError names the file and what was expected."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the tuned gains ({exc}); make it with `spgc tune CONTROLLER "
                         f"--out {path}`") from None
    if not isinstance(doc, dict) or doc.get("controller") not in TUNABLES or not isinstance(doc.get("gains"), dict):
        raise ValueError(f"{path}: expected a mapping with 'controller' (one of {sorted(TUNABLES)}) and 'gains'")
    names = {t.name for t in TUNABLES[doc["controller"]]}
    unknown = set(doc["gains"]) - names
    if unknown:
        raise ValueError(f"{path}: unknown gains {sorted(unknown)} for {doc['controller']}; expected {sorted(names)}")
    return doc["controller"], {k: float(v) for k, v in doc["gains"].items()}


def tuned_file(controller: str) -> Path:
    return TUNED_DIR / f"{controller}.yaml"


def make_tuned(controller: str, vehicle, eps_lo, eps_hi, rate_hz: float, path=None, n: int | None = None):
    """``<controller>-tuned``: the controller with the gains of its tuned file (default TUNED_DIR/<c>.yaml)."""
    path = Path(path) if path is not None else tuned_file(controller)
    name, gains = load_gains(path)
    if name != controller:
        raise ValueError(f"{path}: holds gains for {name!r}, not {controller!r}")
    return build(controller, gains, vehicle, eps_lo, eps_hi, rate_hz, n=n)
