"""Add a T2 Snake-3 design to an MjSpec: links, joints, wheels, servos, sensors.

The head link is the root (free joint), each following link its child, so the kinematic
tree runs head to tail like the follow-the-leader curve. See `design.py` for the body plan.

Collision classes (contype/conaffinity) keep the candidate pairs few: robot geoms never
collide with each other; wheels and link capsules meet the terrain's ground geoms; each
link's full-width envelope box meets only side walls (the wheels' outer faces are as wide,
and as spheres, `PhysicsOptions.wheel_contact`, they would stick out track/2 + r).
"""
from __future__ import annotations

import mujoco
import numpy as np

from models.robot.design import RobotDesign
from models.robot.inertia import box_inertia, combine_full, principal_frame

ROBOT_GROUND = 1  # contype bit: wheels and link capsules against treads, risers, floors
ROBOT_WALL = 2  # contype bit: link envelopes against side walls
SERVO_SIZE = np.array([0.040, 0.040, 0.065])  # MX-106R-sized block for its own inertia

_ROBOT_RGBA = (0.85, 0.45, 0.1, 1.0)
_WHEEL_RGBA = (0.15, 0.15, 0.15, 1.0)
_ACTIVE_RGBA = (0.1, 0.35, 0.8, 1.0)


def active_sides(n_modules: int, axle: int) -> tuple[bool, bool]:
    """(left active, right active) for axle k: none at the head, both at the tail,
    otherwise one, alternating sides so that the body is driven symmetrically."""
    if axle == 0:
        return (False, False)
    if axle == n_modules:
        return (True, True)
    return (axle % 2 == 1, axle % 2 == 0)


def _link_inertial(design: RobotDesign, link: int) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre, full inertia) of link `link`: its structure (a box filling the
    section), the servos at its joints, and the head's or tail's payload."""
    l = design.link_length
    section = np.array([-l / 2, 0.0, design.body_offset])
    shell = (design.link_mass, section,
             box_inertia(design.link_mass, np.array([l, design.body_width, design.body_height])))
    servo_i = box_inertia(design.joint_servo_mass, SERVO_SIZE)
    wheel_servo_i = box_inertia(design.wheel_servo_mass, SERVO_SIZE * 0.7)
    parts = [shell]
    axle, at = divmod(link, 2)
    if at == 1 or axle >= 1:  # the joint at this link's origin: yaw (odd) or pitch (even, k>0)
        parts.append((design.joint_servo_mass, np.zeros(3), servo_i))
    if at == 0:
        n_active = sum(active_sides(design.n_modules, axle))
        for _ in range(n_active):
            parts.append((design.wheel_servo_mass, np.zeros(3), wheel_servo_i))
    if link == design.n_links - 1:  # the tail axle's two wheel servos
        parts += [(design.wheel_servo_mass, np.array([-l, 0.0, 0.0]), wheel_servo_i)] * 2
    for payload, on in ((design.head_payload_mass, link == 0),
                        (design.tail_payload_mass, link == design.n_links - 1)):
        if on and payload > 0.0:
            parts.append((payload, section, box_inertia(payload, SERVO_SIZE)))
    return combine_full(parts)


def _add_wheels(spec: mujoco.MjSpec, body: mujoco.MjsBody, design: RobotDesign, axle: int,
                x: float, material: str, wheel_contact: str) -> None:
    r = design.wheel_radius
    if wheel_contact == "cylinder":  # a disc about the axle (the body's y axis)
        shape = dict(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, design.wheel_width / 2, 0],
                     quat=[np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])
    else:
        shape = dict(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0, 0])
    sides = active_sides(design.n_modules, axle)
    for side, y_sign, active in (("L", 1.0, sides[0]), ("R", -1.0, sides[1])):
        name = f"wheel{axle}_{side}"
        wheel = body.add_body(name=name, pos=[x, y_sign * design.track_width / 2, 0.0])
        # a passive drive wheel holds a battery in its hub (IV-A): on the axle, turning
        # with the outer ring or not, it adds mass but (as a point) no rolling inertia
        battery = design.wheel_battery_mass if (0 < axle < design.n_modules and not active) else 0.0
        m = design.wheel_mass
        wheel.mass = m + battery
        wheel.inertia = [m * r * r / 4, m * r * r / 2, m * r * r / 4]
        wheel.explicitinertial = True
        joint = wheel.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
        dummy = axle == 0
        geom = wheel.add_geom(name=name, **shape, contype=ROBOT_GROUND, conaffinity=0, condim=3,
                              material=material)
        geom.rgba = _ACTIVE_RGBA if active else _WHEEL_RGBA
        if dummy:
            # priority: the pair takes this geom's friction, not the larger of the two.
            geom.friction = [design.dummy_friction, 0.0, 0.0]
            geom.priority = 1
        else:
            geom.friction = [design.friction, 0.005, 0.0001]
        if active:
            joint.damping = [design.wheel_back_emf_damping, 0, 0]
            joint.armature = design.wheel_armature
            k, d = design.wheel_kv, design.wheel_back_emf_damping
            spec.add_actuator(
                name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[k] + [0] * 9,
                biastype=mujoco.mjtBias.mjBIAS_AFFINE, biasprm=[0, 0, -(k - d)] + [0] * 7,
                ctrllimited=True,
                ctrlrange=[-design.wheel_omega0, design.wheel_omega0],
                forcelimited=True,
                forcerange=[-design.wheel_stall, design.wheel_stall])
        else:
            joint.damping = [1e-3, 0, 0]  # bearing drag of a passive wheel


def _add_joint_servo(spec: mujoco.MjSpec, body: mujoco.MjsBody, design: RobotDesign,
                     name: str, axis: list[float], limit: float) -> None:
    """A position servo whose torque follows the DC-motor line (see servo notes below).

    Two actuators share the joint: `<name>_target` gives kp * target and `<name>_hold`
    gives hold * (-kp q - kv' qdot), with hold = 1 when driven and 0 when relaxed (eq. 5
    adaptation: zero servo torque). The joint clamps their sum to +-tau_stall
    (actuatorfrcrange), and the joint damping tau_stall / omega_0 acts outside that clamp,
    so the total torque stays inside tau_stall * (-1 - w/w0) .. tau_stall * (1 - w/w0):
    the torque-speed line of a voltage-limited DC motor, with no per-step control code.
    Inside the line, the servo is the PD kp (target - q) - (kv' + D) qdot.
    """
    kp = design.joint_kp
    damping = design.joint_back_emf_damping
    kv_extra = kp * design.joint_derivative_time
    body.add_joint(
        name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, limited=True,
        range=[-limit, limit], damping=[damping, 0, 0], armature=design.joint_armature,
        actfrclimited=True, actfrcrange=[-design.joint_stall, design.joint_stall])
    spec.add_actuator(
        name=f"{name}_target", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
        gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[kp] + [0] * 9,
        biastype=mujoco.mjtBias.mjBIAS_NONE, ctrllimited=True, ctrlrange=[-limit, limit])
    spec.add_actuator(
        name=f"{name}_hold", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
        gaintype=mujoco.mjtGain.mjGAIN_AFFINE, gainprm=[0, -kp, -kv_extra] + [0] * 7,
        biastype=mujoco.mjtBias.mjBIAS_NONE, ctrllimited=True, ctrlrange=[0, 1])


def add_robot(spec: mujoco.MjSpec, design: RobotDesign, head_pos: np.ndarray,
              heading: float = 0.0, material: str = "robot",
              wheel_contact: str = "cylinder") -> None:
    """Add `design` with its head axle at `head_pos`, body straight behind it along
    -x rotated by `heading` about z, plus its sensors and actuators; `wheel_contact`:
    PhysicsOptions.wheel_contact."""
    l, n = design.link_length, design.n_modules
    quat = np.array([np.cos(heading / 2), 0.0, 0.0, np.sin(heading / 2)])
    parent = spec.worldbody
    for link in range(design.n_links):
        axle, at = divmod(link, 2)
        pos = head_pos if link == 0 else np.array([0.0 if at else -l, 0.0, 0.0])
        if link == 0:
            body = parent.add_body(name="link0", pos=list(pos), quat=list(quat))
            body.add_freejoint(name="root")
        else:
            body = parent.add_body(name=f"link{link}", pos=[-l, 0.0, 0.0])
        mass, com, inertia = _link_inertial(design, link)
        body.mass, body.ipos = mass, list(com)
        body.inertia, body.iquat = principal_frame(inertia)
        body.explicitinertial = True
        if at == 1:
            _add_joint_servo(spec, body, design, f"yaw{axle + 1}", [0, 0, 1], design.yaw_limit)
        elif axle >= 1:
            _add_joint_servo(spec, body, design, f"pitch{axle}", [0, 1, 0], design.pitch_limit)
        capsule = body.add_geom(
            name=f"link{link}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, design.body_offset, -l, 0, design.body_offset],
            size=[design.body_height / 2, 0, 0],
            contype=ROBOT_GROUND, conaffinity=0, condim=3, material=material)
        capsule.friction = [design.body_friction, 0.005, 0.0001]
        capsule.rgba = _ROBOT_RGBA
        envelope = body.add_geom(
            name=f"envelope{link}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[-l / 2, 0, 0],
            size=[l / 2, design.width / 2, design.wheel_radius],
            contype=ROBOT_WALL, conaffinity=0, condim=3, group=3, material=material)
        envelope.friction = [design.body_friction, 0.005, 0.0001]
        envelope.rgba = (0.5, 0.5, 0.5, 0.1)
        if at == 0:
            _add_axle(spec, body, design, axle, 0.0, material, wheel_contact)
        if link == design.n_links - 1:
            _add_axle(spec, body, design, n, -l, material, wheel_contact)
        parent = body
    spec.add_sensor(name="head_quat", type=mujoco.mjtSensor.mjSENS_FRAMEQUAT,
                    objtype=mujoco.mjtObj.mjOBJ_XBODY, objname="link0")  # the body frame, not the inertial one


def _add_axle(spec: mujoco.MjSpec, body: mujoco.MjsBody, design: RobotDesign, axle: int,
              x: float, material: str, wheel_contact: str) -> None:
    """Wheels of axle k, a site at its centre, and the bottom distance sensor's site.

    The sensor looks down the site's +z axis from just below the link capsule, its rays
    at the wheels' outer faces (`sensor_lateral`). They are cast against the terrain alone
    (sweep/sim/sensing.py): MuJoCo's rangefinder would also see the robot's own geoms.
    """
    _add_wheels(spec, body, design, axle, x, material, wheel_contact)
    body.add_site(name=f"axle{axle}", pos=[x, 0, 0], size=[0.01, 0, 0])
    body.add_site(name=f"range{axle}", pos=[x, 0, -(design.body_below + 0.003)],
                  quat=[0, 1, 0, 0], size=[0.005, 0, 0])


def sensor_lateral(design: RobotDesign) -> float:
    """How far either side of the body's axis the bottom sensor's rays look: at the wheels'
    outer faces, where a disc meets a wall that curves up to it (sweep.sim.sensing)."""
    return design.width / 2.0


def range_at_rest(design: RobotDesign) -> float:
    """What a bottom sensor reads when its axle's wheels stand on a flat tread."""
    return design.wheel_radius - design.body_below - 0.003
