"""Scripted operators: (program, t, obs) -> Command, as data so that they vmap.

A ``Program`` is a pytree of parameters plus an integer ``kind`` chosen with lax.switch.
Head distances are commanded ones, ``d = v (t - t_start)``: an adaptation that stops the
wheels (FTLParams.adapt_speed_scale = 0) delays the robot but not the script.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from controller_jax.ftl import Command, FTLParams, FTLState, ftl_step
from controller_jax.pytree import pytree_dataclass
from controller_jax.types import Observation

STRAIGHT, TURN, L_CORRIDOR, BOX = 0, 1, 2, 3


@pytree_dataclass
class Program:
    kind: jax.Array  # int: STRAIGHT, TURN, L_CORRIDOR or BOX
    v: jax.Array  # propulsion speed once started [m/s]
    t_start: jax.Array  # time the robot starts driving [s]
    Psi: jax.Array  # constant rolling angle [rad]
    turn_curvature: jax.Array  # 1/R (> 0: left) [1/m]
    turn_start: jax.Array  # head distance where the turn starts [m]
    turn_length: jax.Array  # arc length of the turn [m] (L_CORRIDOR uses R pi/2)
    pitch_curvature: jax.Array  # head-up curvature before the box (> 0: up) [1/m]
    pitch_start: jax.Array  # head distance where the head starts pitching up [m]
    pitch_length: jax.Array  # arc length of the pitch-up [m]
    level_start: jax.Array  # head distance where it pitches back down by as much [m]
    relax_t0: jax.Array  # time all pitch joints are relaxed (Fig. 8(b): 17 s) [s]
    relax_duration: jax.Array  # how long they stay relaxed (Fig. 8(b): 5 s) [s]


def make_program(kind: int = STRAIGHT, v=0.1, **overrides) -> Program:
    """A program with harmless defaults (no turn, no pitch, no relaxation)."""
    f = lambda x: jnp.asarray(x, dtype=jnp.result_type(float))  # noqa: E731
    kw = dict(kind=jnp.asarray(kind, jnp.int32), v=f(v), t_start=f(0.0), Psi=f(0.0),
              turn_curvature=f(0.0), turn_start=f(0.0), turn_length=f(0.0),
              pitch_curvature=f(0.0), pitch_start=f(0.0), pitch_length=f(0.0),
              level_start=f(jnp.inf), relax_t0=f(jnp.inf), relax_duration=f(0.0))
    kw.update({k: (jnp.asarray(x) if k == "kind" else f(x)) for k, x in overrides.items()})
    return Program(**kw)


def _window(d, start, length):
    return (d >= start) & (d < start + length)


def _straight(p: Program, d, t):
    return jnp.zeros_like(d), jnp.zeros_like(d), jnp.asarray(False)


def _turn(p: Program, d, t):
    ky = jnp.where(_window(d, p.turn_start, p.turn_length), p.turn_curvature, 0.0)
    return ky, jnp.zeros_like(d), jnp.asarray(False)


def _l_corridor(p: Program, d, t):
    """Straight, a 90 deg left turn of radius R = 1/|turn_curvature|, straight."""
    kappa = jnp.abs(p.turn_curvature)
    arc = 0.5 * jnp.pi / jnp.maximum(kappa, 1e-9)
    return jnp.where(_window(d, p.turn_start, arc), kappa, 0.0), jnp.zeros_like(d), \
        jnp.asarray(False)


def _box(p: Program, d, t):
    """Pitch the head up before the box, level it on top; relax pitch joints once."""
    up = _window(d, p.pitch_start, p.pitch_length)
    down = _window(d, p.level_start, p.pitch_length)
    kp = jnp.where(up, -p.pitch_curvature, 0.0) + jnp.where(down, p.pitch_curvature, 0.0)
    return jnp.zeros_like(d), kp, _window(t, p.relax_t0, p.relax_duration)


def program_command(prog: Program, t, obs: Observation) -> Command:
    """The operator's command at time t; n comes from the observation's shapes."""
    n = obs.phi.shape[-1]
    t = jnp.asarray(t, obs.phi.dtype)
    driving = t >= prog.t_start
    d = prog.v * jnp.maximum(t - prog.t_start, 0.0)
    ky, kp, relax = jax.lax.switch(jnp.clip(prog.kind, 0, 3),
                                   [_straight, _turn, _l_corridor, _box], prog, d, t)
    return Command(kappa_yaw=ky, kappa_pitch=kp, v=jnp.where(driving, prog.v, 0.0),
                   Psi=prog.Psi, relax_yaw=jnp.zeros(n, bool),
                   relax_pitch=jnp.broadcast_to(relax, (n - 1,)), wave=jnp.asarray(False))


@pytree_dataclass
class ControllerParams:
    ftl: FTLParams
    program: Program


def controller_step(params: ControllerParams, state: FTLState, obs: Observation):
    """The whole controller, step(params, state, obs) -> (state, Control)."""
    cmd = program_command(params.program, obs.t, obs)
    return ftl_step(params.ftl, state, obs, cmd)
