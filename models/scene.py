"""A robot design on a terrain, compiled into one MuJoCo model."""
from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from models.errors import require
from models.layout import RobotLayout
from models.physics import PhysicsOptions
from models.robot.builder import add_robot
from models.robot.design import RobotDesign
from models.terrain.base import Terrain

START_CLEARANCE = 0.002  # the robot is placed this far above the ground, then settles
TERRAIN_FRICTION = 0.1  # pairs take the larger friction, so the robot's geoms set it


@dataclasses.dataclass(frozen=True)
class Scene:
    model: mujoco.MjModel
    layout: RobotLayout
    design: RobotDesign
    terrain: Terrain
    physics: PhysicsOptions


def check_placement(design: RobotDesign, terrain: Terrain) -> None:
    """Reject a terrain the robot cannot even be placed on, or whose goal it cannot fit."""
    for j, d in enumerate(terrain.treads):
        require(d >= 2 * design.wheel_radius, f"treads[{j}]" if terrain.family == "stairs"
                else "top_length", f"{d:.3f} m is shorter than a wheel diameter "
                f"({2 * design.wheel_radius:.3f} m): no wheel can stand on it")
    need = design.length + 0.05
    for family, key in (("stairs", "landing"), ("step", "top_length"), ("trench", "landing"),
                        ("pipe", "length")):
        if terrain.family == family:
            value = terrain.params[key]
            require(value >= need, key, f"{value:.2f} m must hold the whole robot ({need:.2f} m): "
                    f"success needs every axle on it")
    if terrain.family == "l_corridor":  # the goal is leg 2 beyond the corner, every axle in it
        span = design.n_modules * design.module_length
        room = terrain.goal_hi[1] - terrain.goal_lo[1]
        require(room >= span, "leg2", f"the goal past the corner ({room:.2f} m) is shorter than "
                f"the robot's axle span ({span:.2f} m): success is out of reach")
    if terrain.clear_length:
        need = design.n_modules * design.module_length + design.wheel_radius
        field = "leg1" if terrain.family == "l_corridor" else "landing"
        require(terrain.clear_length >= need, field,
                f"the robot ({need:.2f} m behind its head) does not fit behind the start "
                f"({terrain.clear_length:.2f} m)")


def build_spec(design: RobotDesign, terrain: Terrain,
               physics: PhysicsOptions = PhysicsOptions()) -> mujoco.MjSpec:
    check_placement(design, terrain)
    spec = mujoco.MjSpec()
    spec.modelname = f"t2snake_{terrain.family}"
    spec.compiler.degree = False  # SI inside: joint ranges are in radians
    physics.apply(spec)
    # Rangefinders (and mjx.ray) need a material in the model.
    spec.add_material(name="robot", rgba=[0.85, 0.45, 0.1, 1])
    spec.add_material(name="terrain", rgba=[0.6, 0.6, 0.55, 1])
    for k, box in enumerate(terrain.boxes):
        geom = spec.worldbody.add_geom(
            name=f"terrain{k}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(box.center),
            size=list(box.half_size), quat=list(box.quat), contype=0, conaffinity=box.kind,
            condim=3, material="terrain")
        geom.friction = [TERRAIN_FRICTION, 0.005, 0.0001]
        geom.rgba = (0.6, 0.6, 0.55, 1.0) if box.kind == 1 else (0.5, 0.55, 0.65, 0.4)
    head = np.array([*terrain.start_xy,
                     terrain.start_ground_z + design.wheel_radius + START_CLEARANCE])
    add_robot(spec, design, head, terrain.start_heading, wheel_contact=physics.wheel_contact)
    spec.worldbody.add_light(pos=[0, 0, 4], dir=[0, 0, -1])
    return spec


def compile_scene(design: RobotDesign, terrain: Terrain,
                  physics: PhysicsOptions = PhysicsOptions()) -> Scene:
    model = build_spec(design, terrain, physics).compile()
    return Scene(model, RobotLayout.from_model(model, design.n_modules), design, terrain, physics)
