"""What a plug-in controller returns to the in-process loop when it is not SP-PGC.

The harness (spgc_drone.harness) reads ``step.command`` (normalised torque and thrust, as
SET_ACTUATOR_CONTROL_TARGET carries them), ``step.position.e1``, ``step.position.violation`` and
``step.saturated``; SP-PGC's QuadStep has them, and so do these two small records.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from spgc_drone.control.quad import ActuatorCommand


@dataclass(slots=True)
class TrackOutput:
    """The measured tracking error e1 = p - p_d and whether it is outside (-eps_lo, eps_hi) on some axis."""

    e1: list[float]
    violation: bool


@dataclass(slots=True)
class TrackStep:
    """One step of a baseline controller: its command and its view of the tracking error."""

    command: ActuatorCommand
    position: TrackOutput
    saturated: bool


def track_output(p: Sequence[float] | np.ndarray, p_d: Sequence[float] | np.ndarray,
                 eps_lo: Sequence[float] | np.ndarray, eps_hi: Sequence[float] | np.ndarray) -> TrackOutput:
    """e1 and the bound check the way SP-PGC reports them (strict: touching the bound is a violation)."""
    e1 = [float(p[i]) - float(p_d[i]) for i in range(3)]
    violation = any(not (-eps_lo[i] < e1[i] < eps_hi[i]) for i in range(3))
    return TrackOutput(e1, violation)


@dataclass(slots=True)
class BatchCommand:
    """One step of N vehicles from a batched controller: what the batched runner (evaluation.batch) reads."""

    torque: np.ndarray  # (N, 3) normalised roll, pitch, yaw torque in [-1, 1]
    thrust_norm: np.ndarray  # (N,) normalised thrust in [0, 1]
    violation: np.ndarray  # (N,) bool: the measured e1 outside (-eps_lo, eps_hi) on some axis
    saturated: np.ndarray  # (N,) bool


def batch_violation(p: np.ndarray, p_d: np.ndarray, eps_lo: np.ndarray, eps_hi: np.ndarray) -> np.ndarray:
    """track_output's bound check for N vehicles ((N, 3) arrays): touching the bound is a violation."""
    e1 = np.asarray(p, float) - np.asarray(p_d, float)
    return ~np.all((-eps_lo < e1) & (e1 < eps_hi), axis=1)
