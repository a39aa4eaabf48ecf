"""A reference simulation for tests: one design on one terrain with native MuJoCo (C), closed
loop, apart from the sweep's own loop (sweep.sim.backends.native.run_group).

The controller is any callable `Observation -> Control` (typically a jitted JAX
controller with its state held in a closure) and is called once per control tick; the
servos' own loops run inside the physics (see models/robot/builder.py), as a Dynamixel's
do inside the servo.
"""
from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Callable

import mujoco
import numpy as np

from controller_jax.types import Control, Observation
from models.robot.builder import sensor_lateral
from models.scene import Scene
from sweep.sim.actuation import ctrl_vector, joint_torque, wheel_torque
from sweep.sim.sensing import BoxArrays, bottom_range

if TYPE_CHECKING:
    from sweep.sim.episode import ControllerDef

Controller = Callable[[Observation], Control]


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """Samples at every control tick (after the tick's physics steps)."""

    t: np.ndarray  # (T,)
    axle_pos: np.ndarray  # (T, n+1, 3)
    qpos: np.ndarray  # (T, nq)
    qvel: np.ndarray  # (T, nv)
    torque_yaw: np.ndarray  # (T, n) net servo torque [N m]
    torque_pitch: np.ndarray  # (T, n-1)
    torque_wheel: np.ndarray  # (T, n_active)
    wheel_omega: np.ndarray  # (T, n_active) [rad/s]
    bottom_range: np.ndarray  # (T, n+1) [m]
    min_contact_dist: np.ndarray  # (T,) most negative contact distance (penetration) [m]
    warnings: dict[str, int]  # MuJoCo warnings raised during the run, by name

    @property
    def head_pos(self) -> np.ndarray:
        return self.axle_pos[:, 0]


class NativeSim:
    """One MjData on one scene, advanced tick by tick."""

    def __init__(self, scene: Scene, control_dt: float = 0.02):
        self.scene = scene
        self.model = scene.model
        self.data = mujoco.MjData(self.model)
        self.substeps = max(1, round(control_dt / self.model.opt.timestep))
        self.control_dt = self.substeps * self.model.opt.timestep
        self.boxes = BoxArrays.from_terrain(scene.terrain)
        mujoco.mj_forward(self.model, self.data)

    def ranges(self) -> np.ndarray:
        lay = self.scene.layout
        return bottom_range(self.data.site_xpos[lay.site_range], self.data.site_xmat[lay.site_range],
                            self.boxes, sensor_lateral(self.scene.design))

    def observe(self) -> Observation:
        lay, d, m = self.scene.layout, self.data, self.model
        yaw, pitch = joint_torque(lay, m.dof_damping, d.qfrc_actuator, d.qvel)
        return Observation(
            t=np.asarray(d.time), phi=d.qpos[lay.qpos_yaw].copy(), psi=d.qpos[lay.qpos_pitch].copy(),
            effort_yaw=yaw, effort_pitch=pitch, bottom_range=self.ranges(),
            head_quat=d.sensordata[lay.sensor_head_quat].copy(),
            head_pos=d.site_xpos[lay.site_axle[0]].copy())

    def apply(self, control: Control) -> None:
        control = Control(*(np.asarray(x) for x in dataclasses.astuple(control)))
        self.data.ctrl[:] = ctrl_vector(self.scene.layout, self.scene.design.wheel_radius,
                                        control, self.model.nu)

    def step(self) -> None:
        mujoco.mj_step(self.model, self.data, nstep=self.substeps)


def simulate(scene: Scene, controller: Controller, duration: float,
             control_dt: float = 0.02) -> Trajectory:
    """Run `controller` in closed loop for `duration` seconds of simulated time."""
    sim = NativeSim(scene, control_dt)
    lay, m, d = scene.layout, sim.model, sim.data
    n_ticks = int(round(duration / sim.control_dt))
    rec: dict[str, list[np.ndarray]] = {k: [] for k in (
        "t", "axle_pos", "qpos", "qvel", "torque_yaw", "torque_pitch", "torque_wheel",
        "wheel_omega", "bottom_range", "min_contact_dist")}
    for _ in range(n_ticks):
        sim.apply(controller(sim.observe()))
        sim.step()
        yaw, pitch = joint_torque(lay, m.dof_damping, d.qfrc_actuator, d.qvel)
        rec["t"].append(np.asarray(d.time))
        rec["axle_pos"].append(d.site_xpos[lay.site_axle].copy())
        rec["qpos"].append(d.qpos.copy())
        rec["qvel"].append(d.qvel.copy())
        rec["torque_yaw"].append(yaw)
        rec["torque_pitch"].append(pitch)
        rec["torque_wheel"].append(wheel_torque(lay, m.dof_damping, d.actuator_force, d.qvel))
        rec["wheel_omega"].append(d.qvel[lay.dof_wheel].copy())
        rec["bottom_range"].append(sim.ranges())
        dist = d.contact.dist[: d.ncon]
        rec["min_contact_dist"].append(np.asarray(dist.min() if d.ncon else 0.0))
    warnings = {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(d.warning)
                if w.number > 0}
    return Trajectory(**{k: np.stack(v) for k, v in rec.items()}, warnings=warnings)


def hold_still(n_modules: int) -> Controller:
    """A controller that holds a straight body and brakes the wheels."""
    def control(obs: Observation) -> Control:
        return constant_control(n_modules, speed=0.0)
    return control


def constant_control(n_modules: int, speed: float = 0.0, phi: np.ndarray | None = None,
                     psi: np.ndarray | None = None) -> Control:
    """Fixed joint targets and the same ground speed on every wheel."""
    n = n_modules
    return Control(
        phi=np.zeros(n) if phi is None else np.asarray(phi, dtype=float),
        psi=np.zeros(n - 1) if psi is None else np.asarray(psi, dtype=float),
        relax_yaw=np.zeros(n, dtype=bool), relax_pitch=np.zeros(n - 1, dtype=bool),
        wheel_speed=np.full((n + 1, 2), float(speed)))


def jax_controller(controller: "ControllerDef", params: object) -> Controller:
    """A closed-loop callable from a pure JAX controller: its state lives in the closure."""
    import jax

    step = jax.jit(controller.step)
    state: list[object] = []

    def control(obs: Observation) -> Control:
        obs = jax.tree.map(lambda x: np.asarray(x, np.float32), obs)
        if not state:
            state.append(controller.init(params, obs))
        new_state, out = step(params, state[0], obs)
        state[0] = new_state
        return Control(*(np.asarray(x) for x in dataclasses.astuple(out)))

    return control
