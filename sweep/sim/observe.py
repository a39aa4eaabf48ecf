"""What the robot measures, from the simulator's state arrays; one function for both backends.

Both backends hand over a `Readout` (plain arrays copied out of MjData or mjx.Data), and
`observe` turns it into the controller's `Observation`, in JAX, so the native MuJoCo and
the MJX runs feed the controller identically.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from controller_jax.pytree import pytree_dataclass
from controller_jax.types import Observation
from models.layout import RobotLayout
from sweep.sim.sensing import BoxArrays, bottom_range


@pytree_dataclass
class Readout:
    """The simulator state a tick needs, after the tick's physics substeps."""

    time: jax.Array
    qpos: jax.Array  # (nq,)
    qvel: jax.Array  # (nv,)
    qfrc_actuator: jax.Array  # (nv,)
    actuator_force: jax.Array  # (nu,)
    site_xpos: jax.Array  # (nsite, 3)
    site_xmat: jax.Array  # (nsite, 9)
    sensordata: jax.Array  # (nsensordata,)


@pytree_dataclass
class InstanceData:
    """Per-instance constants the tick logic reads (batched over instances)."""

    dof_damping: jax.Array  # (nv,): the back-EMF slopes, to report net motor torque
    boxes: BoxArrays  # the terrain, for the bottom distance sensors
    sensor_noise: jax.Array  # std of the bottom sensors' noise [m]
    sensor_lateral: jax.Array  # the bottom sensors' rays this far either side of the axis [m]


def joint_efforts(layout: RobotLayout, inst: InstanceData, r: Readout) -> tuple[jax.Array, jax.Array]:
    """Net motor torque of the yaw and pitch servos (clamped output minus back-EMF drag)."""
    def net(dof):
        return r.qfrc_actuator[dof] - inst.dof_damping[dof] * r.qvel[dof]
    return net(layout.dof_yaw), net(layout.dof_pitch)


def wheel_efforts(layout: RobotLayout, inst: InstanceData, r: Readout) -> jax.Array:
    dof = layout.dof_wheel
    return r.actuator_force[layout.act_wheel] - inst.dof_damping[dof] * r.qvel[dof]


def observe(layout: RobotLayout, inst: InstanceData, r: Readout, key: jax.Array) -> Observation:
    sites = layout.site_range
    ranges = bottom_range(r.site_xpos[sites], r.site_xmat[sites], inst.boxes,
                          inst.sensor_lateral, xp=jnp)
    noise = inst.sensor_noise * jax.random.normal(key, ranges.shape)
    ranges = jnp.where(ranges >= 0.0, jnp.maximum(ranges + noise, 0.0), ranges)
    yaw, pitch = joint_efforts(layout, inst, r)
    return Observation(
        t=r.time, phi=r.qpos[layout.qpos_yaw], psi=r.qpos[layout.qpos_pitch],
        effort_yaw=yaw, effort_pitch=pitch, bottom_range=ranges,
        head_quat=r.sensordata[layout.sensor_head_quat],
        head_pos=r.site_xpos[layout.site_axle[0]])
