"""The native MuJoCo backend: a group of episodes on `mujoco.batch.Batch` (all CPU cores).

The physics runs in C on a thread pool, each simulation on its own compiled model; the
controller and the metrics are the same JAX tick as the MJX backend's, called once per
control tick for the whole batch. Ended episodes are no longer stepped, and once few
episodes still run, no longer ticked either.
"""
from __future__ import annotations

import jax
import numpy as np
from mujoco.batch import Batch

from sweep.build import Group
from sweep.episode import batched
from sweep.metrics import Metrics, Outcome
from sweep.observe import Readout

_FIELDS = ("time", "qpos", "qvel", "qfrc_actuator", "actuator_force", "site_xpos", "site_xmat",
           "sensordata")


def make_batch(models: list, nthread: int = 0) -> Batch:
    """A Batch with simulation i on models[i], each at its own model's initial state."""
    batch = Batch(models[0], nsim=len(models), nthread=nthread)
    batch.set_models(models)
    # set_models leaves every simulation at models[0]'s state (its qpos0: start pose,
    # start yaw, wheel height): reset puts each at its own model's defaults.
    batch.reset()
    return batch


def _bucket(n: int, floor: int) -> int:
    """The batch a tick runs at for n live episodes: a power of two (at least `floor`), so
    a chunk's shrinking tick compiles a few shapes, shared by every chunk of its size."""
    return max(floor, 1 << max(0, n - 1).bit_length())


def run_group(group: Group, nthread: int = 0, min_tick_batch: int = 8) -> Metrics:
    """Step every episode to its end; return the final metrics, one row per episode.

    The controller tick runs for the whole batch at once, serially, while the physics
    threads wait, and ended episodes still cost their share of it. So once a quarter or
    fewer of the ticked episodes still run, the tick moves to a gathered sub-batch of
    them (a power of two, at least `min_tick_batch`, padded with ended episodes, which are
    never stepped). An ended episode's metrics are frozen (sweep.metrics keeps them), so
    the rows are those of ticking everything to the end."""
    models = [scene.model for scene in group.scenes]
    batch = make_batch(models, nthread)
    views = {name: batch.bind(name) for name in _FIELDS}
    ctrl = batch.bind("ctrl")
    program = group.program

    def read(rows: np.ndarray) -> Readout:
        v = {k: np.asarray(x[rows], np.float32) for k, x in views.items()}
        v["time"] = v["time"].reshape(-1)
        v["site_xmat"] = v["site_xmat"].reshape(len(rows), -1, 9)
        v["site_xpos"] = v["site_xpos"].reshape(len(rows), -1, 3)
        return Readout(**v)

    def take(tree, index: np.ndarray):
        return jax.tree.map(lambda x: np.asarray(x)[index], tree)

    begin_fn, tick_fn = batched(program)
    batch.forward()  # derived fields at the start state
    ticked = np.arange(len(models))  # the episodes the tick runs on, in its row order
    params = group.params
    carry = begin_fn(params, read(ticked))
    final = jax.tree.map(np.array, carry.metrics)  # rows written back as episodes drop out
    for _ in range(program.n_ticks):
        carry, u = tick_fn(params, carry, read(ticked), False)
        live = np.flatnonzero(np.asarray(carry.metrics.outcome) == Outcome.RUNNING)
        if live.size == 0:
            break
        ctrl[ticked[live]] = np.asarray(u, np.float64)[live]
        batch.step(ids=ticked[live], nstep=group.substeps)
        size = _bucket(live.size, min_tick_batch)
        if 4 * live.size <= len(ticked) and size < len(ticked):
            ended = np.setdiff1d(np.arange(len(ticked)), live)
            keep = np.concatenate([live, ended[:size - live.size]])
            _write_back(final, ticked, carry.metrics)
            ticked, params, carry = ticked[keep], take(params, keep), take(carry, keep)
    carry, _ = tick_fn(params, carry, read(ticked), True)
    _write_back(final, ticked, carry.metrics)
    return final


def _write_back(final: Metrics, rows: np.ndarray, metrics: Metrics) -> None:
    for whole, part in zip(jax.tree.leaves(final), jax.tree.leaves(metrics)):
        whole[rows] = np.asarray(part)
