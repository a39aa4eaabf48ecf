"""Episodes of a study -> runnable EpisodeSpecs -> one compiled Group per chunk."""
from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import jax

from sweep.sim.build import EpisodeSpec, Group, build_group
from sweep.sim.controllers import controller_for
from sweep.study.instances import Episode
from sweep.study.load import Study

if TYPE_CHECKING:
    from sweep.run.storage import Chunk


def on_host():
    """Build episodes with JAX on the CPU: their params are ~40 small arrays an episode,
    and on a GPU host each would otherwise be its own transfer to the accelerator
    (results/bench/NOTES.md has what that cost)."""
    return jax.default_device(jax.devices("cpu")[0])


def episode_spec(study: Study, ep: Episode) -> tuple[EpisodeSpec, object]:
    """The runnable description of one episode (its trial's randomisation applied)."""
    design = ep.instance.design
    s = ep.friction_scale
    design = design.replace(friction=design.friction * s, body_friction=design.body_friction * s,
                            dummy_friction=design.dummy_friction * s)
    terrain = ep.instance.terrain
    if ep.start_yaw:
        terrain = dataclasses.replace(terrain, start_heading=terrain.start_heading + ep.start_yaw)
    kind = ep.instance.controller["kind"]
    controller, params = controller_for(kind, design, terrain, ep.instance.controller,
                                        study.control_dt)
    spec = EpisodeSpec(design, terrain, params, seed=ep.seed, sensor_noise=ep.sensor_noise,
                       physics=study.physics)
    return spec, controller


def build_chunk(study: Study, chunk: "Chunk", pad_to: int = 0) -> Group:
    """Compile a chunk; with `pad_to`, repeat its last episode so every chunk of a group
    has one shape (one compiled program). Padded rows are dropped by `rows`."""
    eps = list(chunk.episodes)
    eps += [eps[-1]] * max(0, pad_to - len(eps))
    with on_host():
        specs = [episode_spec(study, ep) for ep in eps]
        return build_group([s for s, _ in specs], specs[0][1], study.duration, study.control_dt)
