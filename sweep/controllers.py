"""The controllers a study can name, as ControllerDefs, and their parameters from a design."""
from __future__ import annotations

import jax.numpy as jnp

from controller_jax import ftl, operators
from controller_jax.types import Geometry, Observation
from models.robot.design import RobotDesign
from sweep.episode import ControllerDef


def geometry(design: RobotDesign) -> Geometry:
    f = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    return Geometry(link_length=f(design.link_length), wheel_radius=f(design.wheel_radius),
                    wheel_offset=f(design.track_width / 2), yaw_limit=f(design.yaw_limit),
                    pitch_limit=f(design.pitch_limit), n_modules=design.n_modules)


def _ftl_init(params: operators.ControllerParams, obs: Observation) -> ftl.FTLState:
    return ftl.init_state(params.ftl, obs.head_pos)


FTL = ControllerDef("ftl", _ftl_init, operators.controller_step)
