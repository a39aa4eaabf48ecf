"""Where each robot quantity lives in a compiled model's arrays, looked up by name once."""
from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from models.robot.builder import active_sides


def _ids(model: mujoco.MjModel, obj: mujoco.mjtObj, names: list[str]) -> np.ndarray:
    ids = [mujoco.mj_name2id(model, obj, name) for name in names]
    missing = [n for n, i in zip(names, ids) if i < 0]
    if missing:
        raise KeyError(f"model has no {obj.name} named {missing}")
    return np.asarray(ids, dtype=np.int32)


@dataclasses.dataclass(frozen=True)
class RobotLayout:
    """Index arrays into qpos, qvel, ctrl, sensordata, site_xpos for one robot."""

    n_modules: int
    qpos_yaw: np.ndarray  # (n,)
    qpos_pitch: np.ndarray  # (n-1,)
    dof_yaw: np.ndarray
    dof_pitch: np.ndarray
    act_yaw_target: np.ndarray
    act_yaw_hold: np.ndarray
    act_pitch_target: np.ndarray
    act_pitch_hold: np.ndarray
    act_wheel: np.ndarray  # (n_active,) actuator ids of the driven wheels
    wheel_axle: np.ndarray  # (n_active,) which axle each driven wheel is on
    wheel_side: np.ndarray  # (n_active,) 0 left, 1 right
    dof_wheel: np.ndarray  # (n_active,) dof of each driven wheel
    dof_all_wheels: np.ndarray  # (2 (n+1),) dof of every wheel, axle-major, left first
    site_axle: np.ndarray  # (n+1,)
    site_range: np.ndarray  # (n+1,) origin of each bottom distance sensor, looking along +z
    sensor_head_quat: np.ndarray  # (4,) sensordata addresses
    body_head: int
    body_links: np.ndarray  # (2n,)
    geom_robot: np.ndarray  # every robot geom id (wheels, capsules, envelopes)

    @staticmethod
    def from_model(model: mujoco.MjModel, n: int) -> "RobotLayout":
        j, a, s = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_SENSOR
        yaw = _ids(model, j, [f"yaw{i}" for i in range(1, n + 1)])
        pitch = _ids(model, j, [f"pitch{i}" for i in range(1, n)])
        axles, sides, names = [], [], []
        for k in range(n + 1):
            for side, active in enumerate(active_sides(n, k)):
                if active:
                    axles.append(k)
                    sides.append(side)
                    names.append(f"wheel{k}_{'LR'[side]}")
        all_wheels = _ids(model, j, [f"wheel{k}_{s_}" for k in range(n + 1) for s_ in "LR"])
        quat = _ids(model, s, ["head_quat"])[0]
        links = _ids(model, mujoco.mjtObj.mjOBJ_BODY, [f"link{k}" for k in range(2 * n)])
        robot_bodies = set(range(int(links[0]), model.nbody))
        geoms = np.asarray([g for g in range(model.ngeom) if model.geom_bodyid[g] in robot_bodies],
                           dtype=np.int32)
        wheel_joints = _ids(model, j, names)
        return RobotLayout(
            n_modules=n,
            qpos_yaw=model.jnt_qposadr[yaw], qpos_pitch=model.jnt_qposadr[pitch],
            dof_yaw=model.jnt_dofadr[yaw], dof_pitch=model.jnt_dofadr[pitch],
            act_yaw_target=_ids(model, a, [f"yaw{i}_target" for i in range(1, n + 1)]),
            act_yaw_hold=_ids(model, a, [f"yaw{i}_hold" for i in range(1, n + 1)]),
            act_pitch_target=_ids(model, a, [f"pitch{i}_target" for i in range(1, n)]),
            act_pitch_hold=_ids(model, a, [f"pitch{i}_hold" for i in range(1, n)]),
            act_wheel=_ids(model, a, names),
            wheel_axle=np.asarray(axles, dtype=np.int32),
            wheel_side=np.asarray(sides, dtype=np.int32),
            dof_wheel=model.jnt_dofadr[wheel_joints],
            dof_all_wheels=model.jnt_dofadr[all_wheels],
            site_axle=_ids(model, mujoco.mjtObj.mjOBJ_SITE, [f"axle{k}" for k in range(n + 1)]),
            site_range=_ids(model, mujoco.mjtObj.mjOBJ_SITE, [f"range{k}" for k in range(n + 1)]),
            sensor_head_quat=model.sensor_adr[quat] + np.arange(4),
            body_head=int(links[0]),
            body_links=links,
            geom_robot=geoms,
        )

