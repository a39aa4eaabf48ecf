"""One control tick of one episode: readout -> metrics -> observation -> controller -> ctrl.

Backend-independent: the MJX rollout calls `tick` inside its `lax.scan`, the native MuJoCo
backend calls a jitted `vmap(tick)` once per tick for its whole batch. Physics happens
between ticks, in whichever simulator the backend drives.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from controller_jax.pytree import pytree_dataclass
from controller_jax.types import Control, Observation
from models.layout import RobotLayout
from sweep.sim.actuation import ctrl_vector
from sweep.sim.metrics import Limits, Metrics, TerrainData, TickPhysics, init_metrics, update_metrics
from sweep.sim.observe import InstanceData, Readout, joint_efforts, observe, wheel_efforts


@dataclasses.dataclass(frozen=True)
class ControllerDef:
    """A controller as two pure functions (its params and state are pytrees)."""

    name: str
    init: Callable[[Any, Observation], Any]  # (params, first observation) -> state
    step: Callable[[Any, Any, Observation], tuple[Any, Control]]  # (params, state, obs)


@dataclasses.dataclass(frozen=True, eq=False)
class Program:
    """Everything static about a group of episodes (one compiled program)."""

    layout: RobotLayout
    controller: ControllerDef
    nu: int
    control_dt: float
    n_ticks: int

    def key(self) -> tuple:
        """Equal for programs whose `begin` and `tick` trace to the same computation (a jit
        cache key; n_ticks only bounds the loop around them)."""
        arrays = tuple((f.name, getattr(self.layout, f.name).tobytes())
                       for f in dataclasses.fields(self.layout)
                       if isinstance(getattr(self.layout, f.name), np.ndarray))
        return (self.controller.name, self.layout.n_modules, arrays, self.nu, self.control_dt)


@pytree_dataclass
class EpisodeParams:
    """Everything that varies between episodes of one program (batched over episodes)."""

    inst: InstanceData
    terrain: TerrainData
    limits: Limits
    wheel_radius: jax.Array
    ground_threshold: jax.Array  # a bottom reading below this means the axle is on a tread
    controller: Any
    key: jax.Array


@pytree_dataclass
class EpisodeCarry:
    controller: Any
    metrics: Metrics
    key: jax.Array


def _axles(program: Program, r: Readout) -> tuple[jax.Array, jax.Array]:
    sites = program.layout.site_axle
    pos = r.site_xpos[sites]
    fwd = r.site_xmat[sites][:, jnp.array([0, 3])]  # the sites' x axes in the xy plane
    fwd = fwd / jnp.maximum(jnp.linalg.norm(fwd, axis=-1, keepdims=True), 1e-9)
    return pos, fwd


def begin(program: Program, p: EpisodeParams, r: Readout) -> EpisodeCarry:
    key, sub = jax.random.split(p.key)
    obs = observe(program.layout, p.inst, r, sub)
    pos, _ = _axles(program, r)
    return EpisodeCarry(program.controller.init(p.controller, obs), init_metrics(p.terrain, pos), key)


def tick(program: Program, p: EpisodeParams, carry: EpisodeCarry, r: Readout,
         is_last: jax.Array) -> tuple[EpisodeCarry, jax.Array]:
    """Judge the state `r`, then compute the ctrl for the next control interval."""
    lay = program.layout
    key, sub = jax.random.split(carry.key)
    obs = observe(lay, p.inst, r, sub)
    pos, fwd = _axles(program, r)
    yaw_tau, pitch_tau = joint_efforts(lay, p.inst, r)
    joint_dof = np.concatenate([lay.dof_yaw, lay.dof_pitch])
    state, control = program.controller.step(p.controller, carry.controller, obs)
    ctrl = ctrl_vector(lay, p.wheel_radius, control, program.nu, xp=jnp)
    tp = TickPhysics(
        t=r.time, dt=jnp.asarray(program.control_dt, jnp.float32), axle_pos=pos,
        qpos=r.qpos, qvel=r.qvel, body_qvel=r.qvel[np.concatenate([np.arange(6), joint_dof])],
        phi=obs.phi, psi=obs.psi,
        joint_torque=jnp.concatenate([yaw_tau, pitch_tau]), joint_speed=r.qvel[joint_dof],
        wheel_torque=wheel_efforts(lay, p.inst, r), wheel_speed=r.qvel[lay.dof_wheel],
        wheel_axle=jnp.asarray(lay.wheel_axle), wheel_radius=p.wheel_radius,
        on_ground=(obs.bottom_range >= 0) & (obs.bottom_range < p.ground_threshold),
        heading=fwd,
        # A controller that outputs NaN has failed (diverged), whatever the state looks like.
        ctrl_finite=jnp.all(jnp.isfinite(ctrl)))
    metrics = update_metrics(carry.metrics, p.terrain, p.limits, tp, is_last)
    # NaNs must not reach the simulator (native MuJoCo would zero them with a warning).
    ctrl = jnp.where(jnp.isfinite(ctrl), ctrl, 0.0)
    return EpisodeCarry(state, metrics, key), ctrl


_BATCHED: dict[tuple, tuple] = {}


def batched(program: Program) -> tuple[Callable, Callable]:
    """jit(vmap(begin)) and jit(vmap(tick)) for a program, cached by `Program.key` so that
    chunks, replays and benchmarks of one program share their compiles."""
    key = program.key()
    if key not in _BATCHED:
        _BATCHED[key] = (jax.jit(jax.vmap(functools.partial(begin, program))),
                         jax.jit(jax.vmap(functools.partial(tick, program),
                                          in_axes=(0, 0, 0, None))))
    return _BATCHED[key]
