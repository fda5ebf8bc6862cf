"""Write an arm run to MCAP like a flight: the flight's topics, per-link /tf frames and the working region.

Frames: the arm plane is embedded in the world frame "world" (NED). A vertical arm (gravity along -y of its
plane) has plane x -> north and plane y -> up (-z), joints turning about +y (east); a horizontal arm has
plane (x, y) -> (north, east), joints turning about +z (down). Signals stay in the plane's task axes
(m = 2): /control/position, /reference (p_d, v_d, a_d, j_d), /tube (k_lo, k_hi = eps), /truth (p = true tool
tip, v, min_distance to the working region's walls, collision), /arm/joints (q, qd, tau, tau_d) and
/arm/lemma1. /tf carries world -> arm_link1 -> ... -> arm_linkN -> arm_tool -> arm_tip at 100 Hz, and
/vehicle/pose the tool tip.

The run is simulated first and written afterwards (the in-process arm has no wire to record live); the file
is still the recorder's, crash-safe chunk by chunk.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sim.arm.params import preset
from sim.arm.plant import external_torque
from spgc_drone.arm.case import ArmMissionFile
from spgc_drone.arm.region import tip_clearance
from spgc_drone.arm.runner import ArmRun, plant_config
from spgc_drone.planning.world import Box, Sphere, World

PLANE_TEXT = {True: "vertical: x north, y up", False: "horizontal: x north, y east"}
TF_EVERY = 10
"""Per-link transforms every 10 samples (100 Hz at 1 kHz): the 3D panel needs no more."""


def is_vertical(run: ArmRun) -> bool:
    return preset(run.case.preset).gravity > 0.0


def plane_to_ned(points: np.ndarray, vertical: bool) -> np.ndarray:
    """(N, 2) arm-plane points to (N, 3) NED."""
    pts = np.atleast_2d(np.asarray(points, float))
    zero = np.zeros(len(pts))
    if vertical:
        return np.column_stack([pts[:, 0], zero, -pts[:, 1]])
    return np.column_stack([pts[:, 0], pts[:, 1], zero])


def joint_quaternion(angle: float, vertical: bool) -> tuple[float, float, float, float]:
    """(w, x, y, z) of a turn by ``angle`` in the arm plane (about +y east if vertical, else +z down)."""
    c, s = float(np.cos(angle / 2)), float(np.sin(angle / 2))
    return (c, 0.0, s, 0.0) if vertical else (c, 0.0, 0.0, s)


def _link_transforms(run: ArmRun, k: int, vertical: bool, ns: int) -> list:
    """world -> arm_link1 -> ... -> arm_linkN -> arm_tool -> arm_tip at sample k (foxglove.FrameTransform)."""
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
    from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
    from google.protobuf.timestamp_pb2 import Timestamp

    lengths = preset(run.case.preset).lengths
    tool = run.case.tool
    t = float(run.t[k])
    stamp = Timestamp(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)
    chain = [("world", "arm_link1", 0.0, float(run.q[k, 0]))]
    for i in range(1, len(lengths)):
        chain.append((f"arm_link{i}", f"arm_link{i + 1}", lengths[i - 1], float(run.q[k, i])))
    chain.append((f"arm_link{len(lengths)}", "arm_tool", lengths[-1], tool.angle(t)))
    chain.append(("arm_tool", "arm_tip", tool.length(t), 0.0))
    out = []
    for parent, child, offset, angle in chain:
        w, x, y, z = joint_quaternion(angle, vertical)
        out.append(FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=child,
                                  translation=Vector3(x=offset, y=0.0, z=0.0),
                                  rotation=Quaternion(x=x, y=y, z=z, w=w)))
    return out


def region_world(world: World | None, vertical: bool, thickness: float = 0.05) -> dict:
    """The 2-D working region as a 3-D NED world dict (a thin slab around the arm plane), for /scene.

    Boxes stay boxes; discs become cylinders about the joint axis when the arm is horizontal, spheres when it
    is vertical (the 3D panel has no disc primitive in the x-z plane).
    """
    if world is None:
        return {"obstacles": []}
    axis = 1 if vertical else 2

    def slab(lo2, hi2) -> tuple[list, list]:
        c = plane_to_ned(np.array([lo2, hi2]), vertical)
        lo, hi = c.min(axis=0), c.max(axis=0)
        lo[axis], hi[axis] = -thickness, thickness
        return lo.tolist(), hi.tolist()

    lo, hi = slab(world.bounds_lo, world.bounds_hi)
    obstacles: list[dict[str, Any]] = []
    for ob in world.obstacles:
        if isinstance(ob, Box):
            blo, bhi = slab(ob.lo, ob.hi)
            obstacles.append({"type": "box", "lo": blo, "hi": bhi})
        elif isinstance(ob, Sphere):
            c = plane_to_ned(np.asarray(ob.center)[None], vertical)[0]
            if vertical:
                obstacles.append({"type": "sphere", "center": c.tolist(), "radius": float(ob.radius)})
            else:
                obstacles.append({"type": "cylinder", "center_xy": c[:2].tolist(), "radius": float(ob.radius),
                                  "z_lo": -thickness, "z_hi": thickness})
    return {"bounds_lo": lo, "bounds_hi": hi, "obstacles": obstacles}


def write_run_log(run: ArmRun, mission: ArmMissionFile, log_dir: str | Path = "logs",
                  metrics=None) -> Path:
    """Write the whole run to a new MCAP file under log_dir and return its path."""
    from spgc_drone.log import events as ev
    from spgc_drone.log.metadata import collect_metadata, to_jsonable
    from spgc_drone.log.recorder import Recorder

    case = run.case
    vertical = is_vertical(run)
    eps_lo = np.asarray(case.gains.eps_lo, float)
    eps_hi = np.asarray(case.gains.eps_hi, float)
    world = region_world(mission.world, vertical)
    extra = {"metrics": to_jsonable(metrics)} if metrics is not None else {}
    params = {"arm_case": case, "plant": plant_config(case)}
    meta = collect_metadata(None, seed=mission.seed, parameters=params,
                            world=world, name=mission.name, kind="arm", eps_lo=eps_lo, eps_hi=eps_hi,
                            mission_path=mission.path, mission_text=mission.text, frame="arm plane",
                            arm_plane=PLANE_TEXT[vertical],
                            controller_kind=case.controller.value, stop_reason=run.stop_reason, **extra)
    cfg = plant_config(case)
    dist = tip_clearance(mission.world, run.p)
    _, _, _, j_d = _reference_jerk(run)
    with Recorder.create(log_dir, mission.name, meta) as rec:
        ref_ned = plane_to_ned(run.p_d, vertical)
        sub = ref_ned[:: max(1, len(ref_ned) // 500)]
        tube_lo, tube_hi = (np.tile(_axes_abs(e, vertical), (len(sub), 1)) for e in (eps_lo, eps_hi))
        rec.scene(0.0, world, sub, (tube_lo, tube_hi))
        rec.event(0.0, "info", f"{ev.TRACKING_START}: arm case {mission.name} ({case.controller.value})")
        tip_ned = plane_to_ned(run.p, vertical)
        was_violating = False
        for k in range(len(run.t)):
            t = float(run.t[k])
            margin = np.minimum(eps_hi - run.e1[k], run.e1[k] + eps_lo)
            rec.signal("/control/position", t, e1=run.e1[k], e2=run.e2[k], P=run.P[k], z=run.z[k],
                       z_dot=run.z_dot[k], u=run.u[k], du=run.du[k], x2dot_0=run.x2dot_0[k],
                       u_0=run.u[k] - run.du[k], eps_lo=eps_lo, eps_hi=eps_hi,
                       violation=bool(run.violation[k]), margin=margin)
            rec.signal("/reference", t, p_d=run.p_d[k], v_d=run.v_d[k], a_d=run.a_d[k], j_d=j_d[k])
            rec.signal("/tube", t, k_lo=eps_lo, k_hi=eps_hi)
            rec.signal("/truth", t, p=run.p[k], v=run.v[k],
                       min_distance=float(dist[k]), collision=bool(dist[k] < 0.0))
            rec.signal("/arm/joints", t, q=run.q[k], qd=run.qd[k], tau=run.u[k],
                       tau_d=external_torque(cfg, t))
            if run.violation[k] and not was_violating:
                rec.event(t, "warning", f"{ev.SAFETY}: tool-tip error left bound: e1 = {run.e1[k].tolist()}")
            was_violating = bool(run.violation[k])
            if dist[k] < 0.0 and (k == 0 or dist[k - 1] >= 0.0):
                rec.event(t, "error", f"{ev.COLLISION}: tool tip out of the region by {-dist[k]:.4f} m")
            if k % TF_EVERY == 0:
                tip_angle = float(np.sum(run.q[k])) + case.tool.angle(t)
                rec.pose(t, tip_ned[k], joint_quaternion(tip_angle, vertical))
                rec.transforms(t, _link_transforms(run, k, vertical, round(t * 1e9)))
        for tl, l2, fro, task in zip(run.lemma_t, run.lemma_l2, run.lemma_fro, run.lemma_task, strict=True):
            rec.signal("/arm/lemma1", float(tl), l_input_2norm=float(l2), l_input_fro=float(fro),
                       rho_task=float(task))
        t_end = float(run.t[-1])
        if run.stopped_at is not None:
            rec.event(t_end, "error", f"{ev.FAILSAFE}: stopped at {run.stopped_at:.3f} s, {run.stop_reason}")
        rec.event(t_end, "info", f"{ev.TRACKING_END}: {run.stop_reason}")
        outcome = "complete" if run.stopped_at is None else "aborted"
        rec.event(t_end, "info", f"{ev.FLIGHT_END}: {outcome}: {run.stop_reason}")
        return rec.path


def _axes_abs(v: np.ndarray, vertical: bool) -> np.ndarray:
    """A positive per-plane-axis quantity (like eps) on the NED axes (absolute values, 0 out of plane)."""
    return np.abs(plane_to_ned(np.asarray(v, float)[None], vertical)[0])


def _reference_jerk(run: ArmRun):
    from spgc_drone.arm.runner import build_reference

    return build_reference(run.case).evaluate(run.t)
