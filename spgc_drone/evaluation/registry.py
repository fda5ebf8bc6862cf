"""The controllers a campaign compares, by name: one argument away from each other, one loop for all.

Every entry builds an object with ``update(VehicleMeasurement, Reference) -> step`` whose ``step.command`` is
the normalised torque and thrust of SET_ACTUATOR_CONTROL_TARGET (what the companion sends in torque mode),
flown by spgc_drone.harness.run_closed_loop. Each sees only the nominal vehicle of its ControllerConfig.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from spgc_drone.control.config import ControllerConfig, controller_preset


@dataclass(frozen=True)
class ControllerEntry:
    """A named controller: what it is, and how to build it for given bounds and control rate."""

    name: str
    description: str
    build: Callable[[np.ndarray, np.ndarray, float, ControllerConfig | None], object]
    build_batch: Callable[[np.ndarray, np.ndarray, float, int, ControllerConfig | None], object] | None = None
    """N vehicles at once for the batched runner (evaluation.batch): (N, 3) bounds, rate, N, config; its
    ``update(BatchMeasurement, BatchReference)`` gives (N, k) torque, thrust_norm, violation, saturated.
    None: the controller is flown case by case."""


def _spgc(preset: str):
    def build(eps_lo, eps_hi, rate_hz, config):
        from spgc_drone.control.quad import SPGCQuadController

        return SPGCQuadController(config or controller_preset(preset), eps_lo, eps_hi, rate_hz)

    return build


def _spgc_batch(preset: str):
    def build(eps_lo, eps_hi, rate_hz, n, config):
        from spgc_drone.control.batch import BatchSPGCQuadController

        return BatchSPGCQuadController(config or controller_preset(preset), eps_lo, eps_hi, rate_hz, n=n)

    return build


class _BatchView:
    """A baseline flying N vehicles, seen through ``update`` (its ``update_batch``)."""

    def __init__(self, controller) -> None:
        self.controller = controller
        self.update = controller.update_batch


def _px4(eps_lo, eps_hi, rate_hz, config):
    from spgc_drone.evaluation.baseline import PX4Baseline

    return PX4Baseline((config or ControllerConfig()).vehicle, eps_lo, eps_hi, rate_hz)


def _px4_batch(eps_lo, eps_hi, rate_hz, n, config):
    from spgc_drone.evaluation.baseline import PX4Baseline

    return _BatchView(PX4Baseline((config or ControllerConfig()).vehicle, eps_lo, eps_hi, rate_hz, n=n))


def _se3_batch(eps_lo, eps_hi, rate_hz, n, config):
    from spgc_drone.evaluation.se3 import SE3Controller

    return _BatchView(SE3Controller((config or ControllerConfig()).vehicle, eps_lo, eps_hi))


def _se3(eps_lo, eps_hi, rate_hz, config):
    from spgc_drone.evaluation.se3 import SE3Controller

    return SE3Controller((config or ControllerConfig()).vehicle, eps_lo, eps_hi)


def _indi(eps_lo, eps_hi, rate_hz, config):
    from spgc_drone.evaluation.indi_peer import INDIPositionPeer

    return INDIPositionPeer((config or ControllerConfig()).vehicle, eps_lo, eps_hi, rate_hz)


def _indi_batch(eps_lo, eps_hi, rate_hz, n, config):
    from spgc_drone.evaluation.indi_peer import INDIPositionPeer

    return _BatchView(INDIPositionPeer((config or ControllerConfig()).vehicle, eps_lo, eps_hi, rate_hz, n=n))


def _tuned(controller: str):
    def build(eps_lo, eps_hi, rate_hz, config):
        from spgc_drone.evaluation.gains import make_tuned

        return make_tuned(controller, (config or ControllerConfig()).vehicle, eps_lo, eps_hi, rate_hz)

    return build


def _tuned_batch(controller: str):
    def build(eps_lo, eps_hi, rate_hz, n, config):
        from spgc_drone.evaluation.gains import make_tuned

        vehicle = (config or ControllerConfig()).vehicle
        return _BatchView(make_tuned(controller, vehicle, eps_lo, eps_hi, rate_hz, n=n))

    return build


CONTROLLERS: dict[str, ControllerEntry] = {
    e.name: e
    for e in (
        ControllerEntry("spgc", "SP-PGC, the product's tuned gains (torque mode, INDI attitude)", _spgc("default"),
                        _spgc_batch("default")),
        ControllerEntry("spgc-no-barrier", "SP-PGC with P = I (the barrier switched off): the ablation",
                        _spgc("no-barrier"), _spgc_batch("no-barrier")),
        ControllerEntry("spgc-paper", "SP-PGC with the paper's printed gains (L1 0.25, L2 8, no feed-forward)",
                        _spgc("paper"),
                        _spgc_batch("paper")),
        ControllerEntry("px4", "the simulator's PX4 cascade fed position + velocity + acceleration setpoints",
                        _px4, _px4_batch),
        ControllerEntry("se3", "geometric SE(3) control (Lee, Leok, McClamroch 2010) with jerk feed-forward",
                        _se3, _se3_batch),
        ControllerEntry("indi", "INDI position control with flatness feed-forward (Tal and Karaman 2021), "
                                "gains of SP-PGC's linearisation", _indi, _indi_batch),
        ControllerEntry("px4-tuned", "px4 with the PX4 parameters `spgc tune px4` found "
                                     "(spgc_drone/evaluation/tuned/px4.yaml)", _tuned("px4"),
                        _tuned_batch("px4")),
        ControllerEntry("se3-tuned", "se3 with the kx, kv, kR, kW `spgc tune se3` found "
                                     "(spgc_drone/evaluation/tuned/se3.yaml)", _tuned("se3"),
                        _tuned_batch("se3")),
        ControllerEntry("indi-tuned", "indi with the gains `spgc tune indi` found "
                                      "(spgc_drone/evaluation/tuned/indi.yaml)", _tuned("indi"),
                        _tuned_batch("indi")),
    )
}


def make_controller(name: str, eps_lo, eps_hi, rate_hz: float, config: ControllerConfig | None = None):
    """A fresh controller ``name`` (see CONTROLLERS) for bounds eps_lo/eps_hi (m, (3,)) at ``rate_hz``.

    ``config`` overrides the nominal vehicle (all) and the gains (SP-PGC entries); None: the entry's default.
    """
    try:
        entry = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; expected one of {sorted(CONTROLLERS)}") from None
    lo = np.broadcast_to(np.asarray(eps_lo, float), (3,)).copy()
    hi = np.broadcast_to(np.asarray(eps_hi, float), (3,)).copy()
    return entry.build(lo, hi, float(rate_hz), config)


def make_batch_controller(name: str, eps_lo, eps_hi, rate_hz: float, n: int, config: ControllerConfig | None = None):
    """Controller ``name`` for N vehicles (bounds (N, 3) or (3,)), or None if it has no batched form."""
    entry = CONTROLLERS.get(name)
    if entry is None:
        raise ValueError(f"unknown controller {name!r}; expected one of {sorted(CONTROLLERS)}")
    if entry.build_batch is None:
        return None
    lo = np.broadcast_to(np.asarray(eps_lo, float), (n, 3)).copy()
    hi = np.broadcast_to(np.asarray(eps_hi, float), (n, 3)).copy()
    return entry.build_batch(lo, hi, float(rate_hz), n, config)


def batchable(name: str) -> bool:
    """Whether the batched runner can fly controller ``name``."""
    entry = CONTROLLERS.get(name)
    return entry is not None and entry.build_batch is not None
