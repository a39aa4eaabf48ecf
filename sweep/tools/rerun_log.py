"""A replayed episode's `Trace` as a rerun recording on the "sim_time" timeline: the scene,
the bodies' motion, the target curve, the connecting part, per-tick scalars and texts."""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import jax
import mujoco
import numpy as np
import rerun as rr
from scipy.spatial.transform import Rotation

from sweep.sim.backends.recording import Trace

CURVE_EVERY = 5  # log the target curve on every 5th tick (it changes by ~mm per tick)


def find_field(tree: Any, name: str) -> Any:
    """The first field called `name` in a (nested) controller-state dataclass, else None."""
    if not dataclasses.is_dataclass(tree):
        return None
    if any(f.name == name for f in dataclasses.fields(tree)):
        return getattr(tree, name)
    for f in dataclasses.fields(tree):
        found = find_field(getattr(tree, f.name), name)
        if found is not None:
            return found
    return None


def curve_points(curve: Any, Psi: np.ndarray, head_pos: np.ndarray,
                 head_quat: np.ndarray) -> np.ndarray:
    """The 3D target curve (T, M + 1, 3) from the head backwards: eq. (1), the frame
    [e_r, e_p, e_y] turning at (0, kappa_p, kappa_y) rad/m in its own axes, with the
    eq. (3)-rolled curvatures, integrated cell by cell (midpoint rule) from the head pose."""
    c, s = np.cos(Psi)[:, None], np.sin(Psi)[:, None]
    ky = c * curve.kappa_yaw - s * curve.kappa_pitch
    kp = s * curve.kappa_yaw + c * curve.kappa_pitch
    h = np.asarray(curve.link_length, float) / curve.cells_per_link
    lengths = h[:, None] * np.concatenate([np.asarray(curve.head_frac, float)[:, None],
                                           np.ones((len(h), ky.shape[1] - 1))], axis=1)
    R, p = Rotation.from_quat(np.asarray(head_quat, float)[:, [1, 2, 3, 0]]), head_pos
    pts = [np.asarray(p, float)]
    for j in range(ky.shape[1]):
        w = np.stack([np.zeros_like(ky[:, j]), kp[:, j], ky[:, j]], -1)
        half = Rotation.from_rotvec(-0.5 * lengths[:, j, None] * w)  # half a cell, backwards
        R = R * half
        pts.append(pts[-1] - R.apply([1.0, 0.0, 0.0]) * lengths[:, j, None])
        R = R * half
    return np.stack(pts, axis=1)


def _xyzw(q_wxyz: np.ndarray) -> rr.Quaternion:
    return rr.Quaternion(xyzw=[q_wxyz[1], q_wxyz[2], q_wxyz[3], q_wxyz[0]])


def _log_scene(rec: rr.RecordingStream, scene: Any, trace: Trace) -> None:
    """Terrain boxes, and every robot geom once in its body's frame (static)."""
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    boxes = scene.terrain.boxes
    rec.log("world/terrain", rr.Boxes3D(
        centers=[b.center for b in boxes], half_sizes=[b.half_size for b in boxes],
        quaternions=[_xyzw(np.asarray(b.quat)) for b in boxes], fill_mode="solid",
        colors=[[153, 153, 140, 255] if b.kind == 1 else [128, 140, 166, 90] for b in boxes]),
        static=True)
    m, G = scene.model, mujoco.mjtGeom
    for g in scene.layout.geom_robot:
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g]))
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, int(g)) or f"geom{g}"
        size, pos, quat = m.geom_size[g], m.geom_pos[g], m.geom_quat[g]
        color, kind = [np.asarray(m.geom_rgba[g], np.float32)], m.geom_type[g]  # 0..1
        if kind == G.mjGEOM_BOX:
            shape = rr.Boxes3D(centers=[pos], half_sizes=[size], quaternions=[_xyzw(quat)],
                               colors=color, fill_mode="solid")
        elif kind == G.mjGEOM_CAPSULE:  # rerun's capsule starts at its origin, along +z
            axis = Rotation.from_quat(quat[[1, 2, 3, 0]]).apply([0.0, 0.0, 1.0])
            shape = rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                                  translations=[pos - axis * size[1]], quaternions=[_xyzw(quat)],
                                  colors=color)
        elif kind == G.mjGEOM_CYLINDER:  # both: centred, along the geom's +z
            shape = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos],
                                   quaternions=[_xyzw(quat)], colors=color, fill_mode="solid")
        elif kind == G.mjGEOM_SPHERE:
            shape = rr.Ellipsoids3D(centers=[pos], half_sizes=[[size[0]] * 3], colors=color,
                                    fill_mode="solid")
        else:
            continue  # the robot builder makes no other shapes
        rec.log(f"world/robot/{body}/{name}", shape, static=True)


def _log_motion(rec: rr.RecordingStream, scene: Any, trace: Trace, every: int) -> None:
    """Body poses, axles, target curve and connecting part over sim time (columnar)."""
    T, m = len(trace.t), scene.model
    times = [rr.TimeColumn("sim_time", duration=trace.t)]
    for i, b in enumerate(trace.bodies):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(b))
        rec.send_columns(f"world/robot/{name}", indexes=times, columns=rr.Transform3D.columns(
            translation=trace.xpos[:, i], quaternion=trace.xquat[:, i][:, [1, 2, 3, 0]]))
    axles = trace.probe["axle_pos"]
    rec.send_columns("world/axles", indexes=times, columns=rr.Points3D.columns(
        positions=axles.reshape(-1, 3)).partition([axles.shape[1]] * T))
    curve, obs = find_field(trace.state, "curve"), trace.probe["obs"]
    if curve is not None:
        k = np.arange(0, T, every)
        psi = find_field(trace.state, "Psi")
        sub = jax.tree.map(lambda x: np.asarray(x)[k], curve)
        pts = curve_points(sub, np.zeros(len(k)) if psi is None else np.asarray(psi)[k],
                           obs.head_pos[k], obs.head_quat[k])
        at = [rr.TimeColumn("sim_time", duration=trace.t[k])]
        rec.send_columns("world/target_curve", indexes=at, columns=rr.LineStrips3D.columns(
            strips=list(pts), colors=[[40, 160, 255, 255]] * len(k), radii=[0.004] * len(k)))
        s_head = find_field(trace.state, "s_head")
        labels = [f"s_head {float(s):.3f} m" for s in np.asarray(s_head)[k]] \
            if s_head is not None else None
        rec.send_columns("world/target_curve/head", indexes=at, columns=rr.Points3D.columns(
            positions=pts[:, 0], radii=[0.012] * len(k), labels=labels))
    part = connecting_strips(trace.state, axles)
    if part is not None and part[0]:
        strips, counts = part
        rec.send_columns("world/connecting_part", indexes=times, columns=rr.LineStrips3D.columns(
            strips=strips, colors=[[255, 120, 0, 255]] * len(strips),
            radii=[0.03] * len(strips)).partition(counts))


def connecting_strips(state: Any, axles: np.ndarray) -> tuple[list, list[int]] | None:
    """The shift controller's connecting parts per tick (slots with a front module i,
    1-based, and a phase, 0 = idle): axles i-1 .. i+1 of modules i, i+1, and how many
    strips each tick has. None for a controller without slots."""
    slot_i, phase = find_field(state, "slot_i"), find_field(state, "slot_phase")
    if slot_i is None or phase is None:
        return None
    strips, counts = [], []
    for t in range(len(axles)):
        active = [int(i) for i, ph in zip(np.asarray(slot_i)[t], np.asarray(phase)[t]) if ph != 0]
        strips += [axles[t, max(i - 1, 0):i + 2] for i in active]
        counts.append(len(active))
    return strips, counts


def _log_scalars(rec: rr.RecordingStream, scene: Any, trace: Trace) -> None:
    times = [rr.TimeColumn("sim_time", duration=trace.t)]

    def scalar(path: str, values: np.ndarray) -> None:
        rec.send_columns(path, indexes=times,
                         columns=rr.Scalars.columns(scalars=np.asarray(values, np.float64)))

    lay, pr = scene.layout, trace.probe
    obs, ctl = pr["obs"], pr["control"]
    n = lay.n_modules
    joints = [(f"yaw{i + 1}", obs.phi[:, i], ctl.phi[:, i]) for i in range(n)] + \
             [(f"pitch{i + 1}", obs.psi[:, i], ctl.psi[:, i]) for i in range(n - 1)]
    for j, (name, measured, target) in enumerate(joints):
        scalar(f"joints/{name}/measured", measured)
        scalar(f"joints/{name}/target", target)
        scalar(f"joints/{name}/torque_over_stall", pr["joint_torque"][:, j] / trace.joint_stall)
    for w, (axle, side) in enumerate(zip(lay.wheel_axle, lay.wheel_side)):
        path = f"wheels/axle{axle}_{'LR'[side]}"
        scalar(f"{path}/speed", pr["wheel_omega"][:, w])  # [rad/s]
        scalar(f"{path}/command", ctl.wheel_speed[:, axle, side] / trace.wheel_radius)
        scalar(f"{path}/torque_over_stall", pr["wheel_torque"][:, w] / trace.wheel_stall)
    for k in range(n + 1):
        scalar(f"sensors/range{k}/distance", obs.bottom_range[:, k])
        scalar(f"sensors/range{k}/on_tread", pr["on_ground"][:, k])
    for name, value in _phase_fields(trace.state):
        scalar(f"controller/{name}", value)


def _phase_fields(state: Any, prefix: str = "") -> list[tuple[str, np.ndarray]]:
    """Per-tick scalars of a controller state (FTL: adapting, wave_active, s_head, ...),
    and per-slot ones (shift: slot_phase/0, ...); the curve and joint masks are left out."""
    out = []
    for f in dataclasses.fields(state) if dataclasses.is_dataclass(state) else ():
        value = getattr(state, f.name)
        if dataclasses.is_dataclass(value) and f.name != "curve":
            out += _phase_fields(value, f"{prefix}{f.name}/")
        elif np.ndim(value) == 1:
            out.append((prefix + f.name, np.asarray(value)))
        elif np.ndim(value) == 2 and f.name.startswith("slot_"):
            out += [(f"{prefix}{f.name}/{k}", np.asarray(value)[:, k])
                    for k in range(np.shape(value)[1])]
    return out


def write_rrd(trace: Trace, scene: Any, path: str | Path, texts: list[tuple[float, str, str]],
              recording_id: str | None = None, curve_every: int = CURVE_EVERY) -> Path:
    """Save the trace as an .rrd; `texts`: (sim time, entity, message) TextLogs."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("snakesweep", recording_id=recording_id)
    rec.save(path)
    _log_scene(rec, scene, trace)
    _log_motion(rec, scene, trace, curve_every)
    _log_scalars(rec, scene, trace)
    for t, entity, text in texts:
        rec.set_time("sim_time", duration=float(t))
        rec.log(entity, rr.TextLog(text, level="ERROR" if "MISMATCH" in text else "INFO"))
    rec.flush()
    rec.disconnect()
    return path
