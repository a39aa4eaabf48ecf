"""The robot at rest, driving, and its servos' limits, on native MuJoCo."""
from __future__ import annotations

import numpy as np

from models.robot.design import RobotDesign
from models.scene import compile_scene
from models.terrain.families import build_terrain
from reference_sim import constant_control, hold_still, simulate

SETTLE = 0.5  # s: the robot is placed 2 mm above the ground and settles first


def test_rest_on_flat_ground(flat_scene):
    traj = simulate(flat_scene, hold_still(9), 5.0 + SETTLE)
    settled = traj.t >= SETTLE
    start = np.argmax(settled)
    drift = np.linalg.norm(traj.axle_pos[-1] - traj.axle_pos[start], axis=-1).max()
    assert drift < 0.002
    assert traj.min_contact_dist[settled].min() > -0.003
    assert traj.warnings == {}


def _steady_speed(scene, speed):
    traj = simulate(scene, lambda obs: constant_control(9, speed=speed), 8.0)
    steady = traj.t > 4.0
    x = traj.head_pos[steady, 0]
    return (x[-1] - x[0]) / (traj.t[steady][-1] - traj.t[steady][0]), traj


def test_speed_follows_the_command_and_saturates_at_the_wheel_no_load_speed(flat_scene):
    # Flat ground barely loads the wheel servos: a command inside their range is met, one
    # beyond it runs at the no-load speed omega_0 r (0.288 m/s; the paper measured 0.25).
    d = flat_scene.design
    slow, _ = _steady_speed(flat_scene, 0.15)
    assert abs(slow - 0.15) / 0.15 < 0.02
    fast, traj = _steady_speed(flat_scene, 0.5)
    assert 0.97 * d.max_ground_speed < fast <= d.max_ground_speed
    assert np.abs(traj.torque_wheel).max() <= d.wheel_stall_torque + 1e-9
    assert abs(traj.head_pos[-1, 1]) < 0.05  # it drives straight


def test_joint_commanded_past_its_limit_stops_at_it(flat_scene):
    """Pitch joint 1 lifts the head module towards 130 deg; the joint stops at 113 deg."""
    d, lay = flat_scene.design, flat_scene.layout
    psi = np.zeros(8)
    psi[0] = np.radians(130.0)
    traj = simulate(flat_scene, lambda obs: constant_control(9, psi=psi), 3.0)
    reached = traj.qpos[-1, lay.qpos_pitch[0]]
    assert reached <= d.pitch_limit + np.radians(1.0)
    assert reached > d.pitch_limit - np.radians(3.0)


def _lift_head(design: RobotDesign) -> tuple[float, float]:
    """Pitch joint 2 lifts the head module (and a half) off the ground by 40 deg."""
    scene = compile_scene(design, build_terrain("flat"))
    psi = np.zeros(8)
    psi[1] = np.radians(40.0)
    traj = simulate(scene, lambda obs: constant_control(9, psi=psi), 3.0)
    return float(traj.qpos[-1, scene.layout.qpos_pitch[1]]), float(np.abs(traj.torque_pitch[-1, 1]))


def test_joint_holds_a_load_within_stall_and_sags_beyond_it():
    strong, strong_torque = _lift_head(RobotDesign())
    assert abs(strong - np.radians(40.0)) < np.radians(6.0)
    weak_design = RobotDesign(joint_stall_torque=0.8)
    weak, weak_torque = _lift_head(weak_design)
    # the load (about 1.5 N m) exceeds the weak servo's stall torque: it sags, saturated
    assert strong_torque > 1.0
    assert weak < np.radians(15.0)
    assert weak_torque > 0.9 * weak_design.joint_stall_torque


def cantilever_torques(design: RobotDesign, k_max: int = 4) -> list[float]:
    """Gravity torque [N m] at the pitch joint on axle k when modules 1..k hang straight
    and level beyond it (the trench crossing), from the compiled model's body masses."""
    import mujoco

    scene = compile_scene(design, build_terrain("flat", distance=5.0))
    m, lay = scene.model, scene.layout
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    bodies = np.arange(lay.body_head, m.nbody)
    x, mass = d.xipos[bodies, 0], m.body_mass[bodies]
    out = []
    for k in range(1, k_max + 1):
        arm = x - d.site_xpos[lay.site_axle[k], 0]
        out.append(float((mass * 9.81 * np.clip(arm, 0.0, None)).sum()))
    return out


def test_trench_cantilever_torques_step_by_module_around_the_stall_torque():
    """Why the trench limit comes in steps of L (README, Table II): with Table I's 8.4 N m
    two free modules are easy, three need 97 % of the stall torque (90 % without the head's
    payload), four exceed 14 N m."""
    design = RobotDesign()
    t1, t2, t3, t4 = cantilever_torques(design)
    assert t1 < t2 < t3 < t4
    assert t2 < 0.5 * design.joint_stall_torque
    assert 0.85 * design.joint_stall_torque < t3 < design.joint_stall_torque
    assert t4 > 14.0
    bare = cantilever_torques(RobotDesign(head_payload_mass=0.0), k_max=3)[2]
    # the payload hangs 3 L out at the head; without it the same 9.2 kg is structure, spread
    # over every link, so the difference is less than the payload's own moment
    assert 0.0 < t3 - bare < design.head_payload_mass * 9.81 * 3 * design.module_length
