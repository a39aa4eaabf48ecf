"""From episode descriptions to what a backend runs: compiled models, stacked params, Program.

One group = one model topology = one Program; within it every episode has its own
compiled MjModel (designs and terrains differ) and its own EpisodeParams leaf values.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Sequence

import jax
import numpy as np

from models.physics import PhysicsOptions
from models.robot.builder import range_at_rest, sensor_lateral
from models.robot.design import RobotDesign
from models.scene import Scene, compile_scene
from models.terrain.base import Terrain
from sweep.sim.episode import ControllerDef, EpisodeParams, Program
from sweep.sim.metrics import Limits, TerrainData
from sweep.sim.observe import InstanceData
from sweep.sim.sensing import BoxArrays

GROUND_MARGIN = 0.02  # a bottom reading this far above the resting one still means "on a tread"


@dataclasses.dataclass(frozen=True)
class EpisodeSpec:
    """One episode: a design on a terrain, a controller and its parameters, a seed."""

    design: RobotDesign
    terrain: Terrain
    controller_params: Any  # the controller's params pytree (unbatched)
    seed: int = 0
    sensor_noise: float = 0.0
    physics: PhysicsOptions = PhysicsOptions()
    stuck_time: float = 15.0
    stuck_distance: float = 0.02


@dataclasses.dataclass(frozen=True)
class Group:
    scenes: list[Scene]
    params: EpisodeParams  # stacked over episodes
    program: Program
    substeps: int


def episode_params(spec: EpisodeSpec, scene: Scene) -> EpisodeParams:
    d = spec.design
    f = lambda x: np.asarray(x, np.float32)  # noqa: E731
    return EpisodeParams(
        inst=InstanceData(dof_damping=f(scene.model.dof_damping),
                          boxes=jax.tree.map(f, BoxArrays.from_terrain(spec.terrain)),
                          sensor_noise=f(spec.sensor_noise),
                          sensor_lateral=f(sensor_lateral(d))),
        terrain=jax.tree.map(f, TerrainData.from_terrain(spec.terrain)),
        limits=Limits(joint_stall_torque=f(d.joint_stall),
                      wheel_stall_torque=f(d.wheel_stall), yaw_limit=f(d.yaw_limit),
                      pitch_limit=f(d.pitch_limit), stuck_time=f(spec.stuck_time),
                      stuck_distance=f(spec.stuck_distance)),
        wheel_radius=f(d.wheel_radius),
        ground_threshold=f(range_at_rest(d) + GROUND_MARGIN),
        controller=jax.tree.map(lambda x: np.asarray(x), spec.controller_params),
        key=np.asarray(jax.random.PRNGKey(spec.seed)),  # raw uint32[2]: stacks like any leaf
    )


def stack(trees: Sequence[Any]) -> Any:
    return jax.tree.map(lambda *xs: np.stack(xs), *trees)


def build_group(specs: Sequence[EpisodeSpec], controller: ControllerDef, duration: float,
                control_dt: float) -> Group:
    """Compile every episode's scene and stack their parameters; they must share a topology.

    Episodes with the same design, terrain and physics (trials that differ only in seed or
    sensor noise, a padded chunk's repeats, a replicated benchmark) share one compiled
    scene: the compile is the host-side cost that grows with the batch."""
    compiled: dict[str, Scene] = {}
    scenes = []
    for s in specs:
        key = repr((s.design, s.terrain, s.physics))  # exact: floats repr round-trip
        if key not in compiled:
            compiled[key] = compile_scene(s.design, s.terrain, s.physics)
        scenes.append(compiled[key])
    timestep = specs[0].physics.timestep
    substeps = max(1, round(control_dt / timestep))
    params = stack([episode_params(s, sc) for s, sc in zip(specs, scenes)])
    program = Program(layout=scenes[0].layout, controller=controller, nu=scenes[0].model.nu,
                      control_dt=substeps * timestep,
                      n_ticks=int(round(duration / (substeps * timestep))))
    return Group(scenes, params, program, substeps)
