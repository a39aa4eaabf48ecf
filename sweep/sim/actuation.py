"""Between controller and physics: Control -> ctrl vector, and simulator state -> torques.

Written against an array namespace `xp` (NumPy or jax.numpy) so both backends share it.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from controller_jax.types import Control
from models.layout import RobotLayout


def ctrl_vector(layout: RobotLayout, wheel_radius: Any, control: Control, nu: int,
                xp: Any = np) -> Any:
    """The model's ctrl for `control`: servo targets, hold switches, wheel speeds.

    A relaxed joint gets target 0 and hold 0, so its servo gives no torque at all.
    Wheel ground speeds [m/s] become wheel angular speeds [rad/s]; only driven wheels
    have actuators, the passive ones roll freely.
    """
    hold_yaw = 1.0 - xp.asarray(control.relax_yaw, dtype=float)
    hold_pitch = 1.0 - xp.asarray(control.relax_pitch, dtype=float)
    omega = control.wheel_speed[layout.wheel_axle, layout.wheel_side] / wheel_radius
    ctrl = xp.zeros(nu)
    if xp is np:
        ctrl[layout.act_yaw_target] = control.phi * hold_yaw
        ctrl[layout.act_yaw_hold] = hold_yaw
        ctrl[layout.act_pitch_target] = control.psi * hold_pitch
        ctrl[layout.act_pitch_hold] = hold_pitch
        ctrl[layout.act_wheel] = omega
        return ctrl
    return (ctrl.at[layout.act_yaw_target].set(control.phi * hold_yaw)
            .at[layout.act_yaw_hold].set(hold_yaw)
            .at[layout.act_pitch_target].set(control.psi * hold_pitch)
            .at[layout.act_pitch_hold].set(hold_pitch)
            .at[layout.act_wheel].set(omega))


def joint_torque(layout: RobotLayout, dof_damping: Any, qfrc_actuator: Any, qvel: Any) -> tuple[Any, Any]:
    """Net servo torque on the yaw and pitch joints: the clamped servo output minus the
    motor's back-EMF drag (the joint damping), i.e. what the motor current measures."""
    yaw = qfrc_actuator[..., layout.dof_yaw] - dof_damping[..., layout.dof_yaw] * qvel[..., layout.dof_yaw]
    pitch = (qfrc_actuator[..., layout.dof_pitch]
             - dof_damping[..., layout.dof_pitch] * qvel[..., layout.dof_pitch])
    return yaw, pitch


def wheel_torque(layout: RobotLayout, dof_damping: Any, actuator_force: Any, qvel: Any) -> Any:
    """Net torque of each driven wheel's motor (clamped servo output minus back-EMF drag)."""
    dof = layout.dof_wheel
    return actuator_force[..., layout.act_wheel] - dof_damping[..., dof] * qvel[..., dof]
