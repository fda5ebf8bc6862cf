"""The comparison case: a conventional Cartesian controller that needs the kinematics and the tool.

tau = J_nom(q)^T (Kp (p_d - h_nom(q)) + Kd (v_d - J_nom(q) qd)) + G(q): Jacobian-transpose PD with gravity
compensation, computed with the NOMINAL tool (its length and grasp angle at t = 0). When the real tool
drifts, h_nom(q) is no longer where the tool tip is, and the controller cannot know it; SP-PGC, which reads
the tip itself, does not care. This is the arm-specific controller the paper's Remark 5 contrasts with.
"""

from __future__ import annotations

import numpy as np

from sim.arm.dynamics import ArmModel, bias_torque, tip_jacobian, tool_tip
from sim.arm.params import ToolParams


class JacobianTransposePD:
    """Task-space PD through J^T with the nominal kinematics and tool (the comparison controller)."""

    def __init__(self, model: ArmModel, nominal_tool: ToolParams, kp: np.ndarray, kd: np.ndarray) -> None:
        self.model = model
        self.tool = ToolParams(nominal_tool.length0, nominal_tool.angle0, 0.0, 0.0)
        self.kp = np.asarray(kp, float)
        self.kd = np.asarray(kd, float)

    def update(self, q: np.ndarray, qd: np.ndarray, p_d: np.ndarray, v_d: np.ndarray) -> np.ndarray:
        kin = tool_tip(self.model, self.tool, 0.0, q, qd)
        J = tip_jacobian(self.model, self.tool, 0.0, q)
        gravity = bias_torque(self.model, q, np.zeros_like(qd))  # G(q) alone at zero joint rate
        return J.T @ (self.kp * (p_d - kin.p) + self.kd * (v_d - kin.v)) + gravity
