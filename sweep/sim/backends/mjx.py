"""The MJX backend: one episode as a `lax.while_loop` over control ticks, vmapped over a
chunk of episodes, sharded over the local devices.

Layers, as in gymnax: `episode` (one instance), `batch_rollout` (vmap over instances with a
batched model), `sharded_rollout` (the batch split over devices). A finished episode's
outcome and metrics are frozen (masked) by `update_metrics`; the vmapped while_loop ends
as soon as every episode of the chunk has ended.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from mujoco import mjx

from sweep.sim.episode import EpisodeParams, Program, begin, tick
from sweep.sim.metrics import Metrics, Outcome
from sweep.sim.observe import Readout


def readout(d: mjx.Data) -> Readout:
    return Readout(time=d.time, qpos=d.qpos, qvel=d.qvel, qfrc_actuator=d.qfrc_actuator,
                   actuator_force=d.actuator_force, site_xpos=d.site_xpos,
                   site_xmat=jnp.reshape(d.site_xmat, d.site_xmat.shape[:-2] + (9,)),
                   sensordata=d.sensordata)


def episode(program: Program, substeps: int, m: mjx.Model, p: EpisodeParams) -> Metrics:
    """One episode from the model's initial state; returns its final metrics."""
    d0 = mjx.forward(m, mjx.make_data(m))
    carry = begin(program, p, readout(d0))

    def running(state):
        i, c, _ = state
        return (i < program.n_ticks) & (c.metrics.outcome == Outcome.RUNNING)

    def control_tick(state):
        i, c, d = state
        c, ctrl = tick(program, p, c, readout(d), jnp.asarray(False))
        # A diverged episode's outcome is frozen; its NaN state would keep the solver at its
        # iteration cap, and under vmap every batch mate waits for it: restart it from d0.
        diverged = c.metrics.outcome == Outcome.DIVERGED
        d = jax.tree.map(lambda a, b: jnp.where(diverged, a, b), d0, d)
        d = d.replace(ctrl=jnp.where(diverged, d0.ctrl, ctrl))
        d = jax.lax.fori_loop(0, substeps, lambda _, x: mjx.step(m, x), d)
        return i + 1, c, d

    _, carry, d = jax.lax.while_loop(running, control_tick, (jnp.int32(0), carry, d0))
    carry, _ = tick(program, p, carry, readout(d), jnp.asarray(True))
    return carry.metrics


def batch_rollout(program: Program, substeps: int, model_axes: mjx.Model):
    """jit(vmap(episode)) over a batched model (axes `model_axes`) and batched params."""
    fn = functools.partial(episode, program, substeps)
    return jax.jit(jax.vmap(fn, in_axes=(model_axes, 0)))


def shard(model: mjx.Model, model_axes: mjx.Model, params: EpisodeParams,
          devices: list | None = None) -> tuple[mjx.Model, EpisodeParams]:
    """Place the batched leaves split over `devices` (all local ones by default) along the
    episode axis and the shared leaves replicated; jit then partitions the rollout to match.

    The batch size must be a multiple of the device count (the chunker pads to it).
    """
    mesh = Mesh(np.asarray(devices or jax.local_devices()), ("episodes",))
    batched = NamedSharding(mesh, PartitionSpec("episodes"))
    shared = NamedSharding(mesh, PartitionSpec())
    model = jax.tree.map(lambda x, a: jax.device_put(x, shared if a is None else batched),
                         model, model_axes, is_leaf=lambda x: x is None)
    params = jax.tree.map(lambda x: jax.device_put(x, batched), params)
    return model, params


def sharded_rollout(program: Program, substeps: int, model_axes: mjx.Model,
                    devices: list | None = None):
    """`batch_rollout` with the episode axis split over `devices` (see `shard`)."""
    run = batch_rollout(program, substeps, model_axes)

    def place(model: mjx.Model, params: EpisodeParams):
        return run(*shard(model, model_axes, params, devices))

    return place
