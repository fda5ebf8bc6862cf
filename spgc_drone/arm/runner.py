"""Run one arm case: plant, tip sensing and differentiation, the SHARED SP-PGC core (or the comparison).

Timing of the law (as the prototype and the paper's one-step-backward data): at sample k the tip position,
velocity and acceleration are taken at t_k while tau_{k-1} still acts; x2dot_0 is that acceleration and
u_0 = tau_{k-1}; tau_k = tau_{k-1} + du is applied over the next sample (zero-order hold).

The controller sees only the (measured) tip position, its derivatives and the torques it applied: no
kinematics, no dynamics, no tool. The plant's Jacobian and input matrix are used here only for the Lemma 1
analysis (logged beside the run) and by the comparison controller, which needs them by construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.arm.dynamics import input_matrix
from sim.arm.params import ArmPlantConfig, preset
from sim.arm.plant import ArmPlant
from spgc_drone.arm.case import ArmCase, ArmControllerKind, Differentiation
from spgc_drone.arm.comparison import JacobianTransposePD
from spgc_drone.arm.reference import CircleReference
from spgc_drone.control.differentiators import BackwardDifference, LevantDifferentiator, StateVariableFilter
from spgc_drone.control.loop import first_order_loop, loop_cap
from spgc_drone.control.position import SPGCController, SPGCGainsND, lemma1_report

LOST_FACTOR = 20.0
"""A run stops once the true tip error exceeds this many times eps (the loop has clearly diverged)."""
MAX_JOINT_RATE = 1000.0
"""... or once a joint turns faster than this (rad/s): the arm is spinning, the closed loop has diverged."""


@dataclass
class ArmRun:
    """Every sample of a run (true-tip errors, controller signals, joints) and the Lemma 1 trace."""

    case: ArmCase
    t: np.ndarray
    p: np.ndarray  # true tool tip (K, 2)
    v: np.ndarray  # true tool-tip velocity (K, 2)
    p_meas: np.ndarray
    p_d: np.ndarray
    v_d: np.ndarray
    a_d: np.ndarray
    e1: np.ndarray  # true tip minus reference (K, 2)
    e2: np.ndarray
    z: np.ndarray
    z_dot: np.ndarray
    P: np.ndarray
    x2: np.ndarray
    x2dot_0: np.ndarray
    u: np.ndarray  # applied torque tau_k (K, n)
    du: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    violation: np.ndarray
    lemma_t: np.ndarray
    lemma_l2: np.ndarray  # |I_n - gbar^+ g|_2, the paper's quantity
    lemma_fro: np.ndarray  # |I_n - gbar^+ g|_F
    lemma_task: np.ndarray  # rho(I_m - g gbar^+), the quantity that predicts tracking
    stopped_at: float | None  # sim time the run stopped early (non-finite or lost), None if it completed
    stop_reason: str


@dataclass(frozen=True)
class ArmLoop:
    """The arm's one-step-backward acceleration loop at the start pose, and the barrier cap it allows."""

    rho: float  # spectral radius of I - g gbar^+ (the per-sample contraction in task space)
    tau: float  # its time constant t_s / (1 - rho), s
    P_max: float  # loop_cap at the case's phase margin


def arm_loop(case: ArmCase) -> ArmLoop:
    """The inner loop the barrier sits in on the arm: a first-order lag tau = t_s / (1 - rho) at q0.

    rho comes from the nominal model's g = J M^-1 at the start pose (a design-time figure, like the drone's
    nominal vehicle: the controller itself still sees tip data only); the cap is loop_cap on it with the
    slowest axis's L1, L2 (the arms have K1 = 0).
    """
    cfg = plant_config(case)
    plant = ArmPlant(cfg)
    gbar = np.asarray(case.gains.gbar, float)
    g = input_matrix(plant.model, case.tool, 0.0, plant.state.q)
    m = gbar.shape[0]
    rho = float(np.max(np.abs(np.linalg.eigvals(np.eye(m) - g @ np.linalg.pinv(gbar)))))
    ts = 1.0 / case.rate_hz
    tau = ts / max(1.0 - rho, 1e-9)
    G = first_order_loop(tau, case.rate_hz)
    margin = case.gains.cap_margin_deg if case.gains.cap_margin_deg is not None else 30.0
    caps = [loop_cap(float(case.gains.L1[i]), float(case.gains.L2[i]), 0.0, G, margin) for i in range(m)]
    return ArmLoop(rho=rho, tau=tau, P_max=min(caps))


def build_controller(case: ArmCase) -> SPGCController:
    """The shared SP-PGC core with the case's gains (the same class the drone flies).

    With ``gains.cap_margin_deg`` set, the barrier is capped where the loop keeps that margin (arm_loop).
    """
    g = case.gains
    P_max = arm_loop(case).P_max if (g.barrier and g.cap_margin_deg is not None) else None
    return SPGCController(SPGCGainsND(
        gbar=np.asarray(g.gbar, float), L1=np.asarray(g.L1, float), L2=np.asarray(g.L2, float),
        eps_lo=np.asarray(g.eps_lo, float), eps_hi=np.asarray(g.eps_hi, float), barrier=g.barrier,
        P_max=P_max))


def build_reference(case: ArmCase) -> CircleReference:
    r = case.reference
    center = (float(r.center[0]), float(r.center[1]))
    return CircleReference(center, r.radius, r.omega, r.phase, case.duration)


def plant_config(case: ArmCase, seed: int = 0) -> ArmPlantConfig:
    return ArmPlantConfig(arm=preset(case.preset, case.payload_mass), tool=case.tool, q0=case.q0,
                          pushes=case.pushes, position_noise=case.sensing.position_noise,
                          rate_hz=case.rate_hz, substeps=case.substeps, seed=seed)


def _differentiator(case: ArmCase):
    s = case.sensing
    if s.differentiator is Differentiation.SVF:
        return StateVariableFilter(s.cutoff_hz)
    if s.differentiator is Differentiation.BACKWARD:
        return BackwardDifference()
    if s.differentiator is Differentiation.LEVANT:
        return LevantDifferentiator(s.levant_lipschitz)
    return None


def run_case(case: ArmCase, seed: int = 0, duration: float | None = None) -> ArmRun:
    """Simulate the case at case.rate_hz for ``duration`` (default: the case's) and return every sample."""
    duration = case.duration if duration is None else float(duration)
    plant = ArmPlant(plant_config(case, seed))
    dt = plant.dt
    K = int(round(duration * case.rate_hz)) + 1
    n, m = plant.model.n, 2
    ref = build_reference(case)
    t_all = np.arange(K) * dt
    P_D, V_D, A_D, _ = ref.evaluate(t_all)
    eps_lo = np.asarray(case.gains.eps_lo, float)
    eps_hi = np.asarray(case.gains.eps_hi, float)
    lost = LOST_FACTOR * np.maximum(eps_lo, eps_hi)

    spgc = case.controller is ArmControllerKind.SPGC
    ctrl = build_controller(case) if spgc else None
    gbar = np.asarray(case.gains.gbar, float)
    jt = None if spgc else JacobianTransposePD(plant.model, case.tool, np.asarray(case.comparison.kp),
                                               np.asarray(case.comparison.kd))
    diff = _differentiator(case)

    rec = {name: np.full((K, w), np.nan) for name, w in (
        ("p", m), ("v", m), ("p_meas", m), ("e1", m), ("e2", m), ("z", m), ("z_dot", m), ("P", m), ("x2", m),
        ("x2dot_0", m), ("u", n), ("du", n), ("q", n), ("qd", n))}
    violation = np.zeros(K, bool)
    lem_t, lem_l2, lem_fro, lem_task = [], [], [], []
    tau = np.zeros(n)  # tau(0) = 0
    stopped_at, reason = None, "completed"
    k_end = K
    for k in range(K):
        t = t_all[k]
        s = plant.state
        kin = plant.tip(tau)  # tau_{k-1} acts now
        p_meas = plant.measure_position(kin.p)
        if diff is None:
            x2, x2dot_0 = kin.v, kin.a
        else:
            _, x2, x2dot_0 = diff.update(p_meas, dt)
        if ctrl is not None:  # the SP-PGC case (else the comparison law)
            out = ctrl.update(p_meas, x2, x2dot_0, tau, P_D[k], V_D[k], A_D[k])
            new_tau, du = out.u, out.du
            rec["e2"][k], rec["z"][k], rec["z_dot"][k], rec["P"][k] = out.e2, out.z, out.z_dot, out.P
        else:
            assert jt is not None
            new_tau = jt.update(s.q, s.qd, P_D[k], V_D[k])
            du = new_tau - tau
        e1 = kin.p - P_D[k]
        rec["p"][k], rec["v"][k], rec["p_meas"][k], rec["e1"][k] = kin.p, kin.v, p_meas, e1
        rec["x2"][k], rec["x2dot_0"][k], rec["u"][k], rec["du"][k] = x2, x2dot_0, new_tau, du
        rec["q"][k], rec["qd"][k] = s.q, s.qd
        violation[k] = bool(np.any(e1 <= -eps_lo) or np.any(e1 >= eps_hi))
        if case.lemma_every > 0 and k % case.lemma_every == 0:
            g = input_matrix(plant.model, case.tool, t, s.q)
            rep = lemma1_report(gbar, g)
            lem_t.append(t)
            lem_l2.append(rep.l)
            lem_fro.append(float(np.linalg.norm(np.eye(n) - np.linalg.pinv(gbar) @ g, "fro")))
            lem_task.append(rep.l_task)
        if not (np.all(np.isfinite(new_tau)) and np.all(np.isfinite(kin.p)) and np.all(np.isfinite(x2dot_0))):
            stopped_at, reason, k_end = float(t), "non-finite value", k + 1
            break
        if np.any(np.abs(e1) > lost):
            stopped_at, reason, k_end = float(t), f"tip error beyond {LOST_FACTOR:g} eps (diverged)", k + 1
            break
        if np.any(np.abs(s.qd) > MAX_JOINT_RATE):
            reason = f"joint rate beyond {MAX_JOINT_RATE:g} rad/s (diverged)"
            stopped_at, k_end = float(t), k + 1
            break
        tau = new_tau
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging loop is caught on the next sample
            plant.step(tau)

    sl = slice(0, k_end)
    return ArmRun(
        case=case, t=t_all[sl], p_d=P_D[sl], v_d=V_D[sl], a_d=A_D[sl],
        **{name: arr[sl] for name, arr in rec.items()},
        violation=violation[sl],
        lemma_t=np.array(lem_t), lemma_l2=np.array(lem_l2), lemma_fro=np.array(lem_fro),
        lemma_task=np.array(lem_task), stopped_at=stopped_at, stop_reason=reason,
    )
