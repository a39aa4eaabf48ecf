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

from sweep.sim.build import Group
from sweep.sim.episode import batched
from sweep.sim.metrics import Metrics, Outcome
from sweep.sim.observe import Readout

_FIELDS = ("time", "qpos", "qvel", "qfrc_actuator", "actuator_force", "site_xpos", "site_xmat",
           "sensordata")


class TickHook:
    """Watches `run_group`'s loop (a replay records through it) and changes nothing: the
    batch before the first tick, each tick's input (the state it judges) and output (its
    carry), and the batch after each tick's physics."""

    def start(self, batch: Batch) -> None:
        pass

    def before_tick(self, params, carry, readout: Readout) -> None:
        pass

    def after_tick(self, carry) -> None:
        pass

    def after_step(self, batch: Batch) -> None:
        pass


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


def run_group(group: Group, nthread: int = 0, min_tick_batch: int = 8,
              hook: TickHook | None = None) -> Metrics:
    """Step every episode to its end; return the final metrics, one row per episode.

    The controller tick runs for the whole batch at once, serially, while the physics
    threads wait, and ended episodes still cost their share of it. So once a quarter or
    fewer of the ticked episodes still run, the tick moves to a gathered sub-batch of
    them (a power of two, at least `min_tick_batch`, padded with ended episodes, which are
    never stepped). An ended episode's metrics are frozen (sweep.sim.metrics keeps them), so
    the rows are those of ticking everything to the end. `hook` sees every tick; the
    closing tick of an episode that ended early re-reads the state it ended on, so the
    hook sees it only when the episode ran its whole duration."""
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
    hook = hook or TickHook()
    batch.forward()  # derived fields at the start state
    hook.start(batch)
    ticked = np.arange(len(models))  # the episodes the tick runs on, in its row order
    params = group.params
    carry = begin_fn(params, read(ticked))
    final = jax.tree.map(np.array, carry.metrics)  # rows written back as episodes drop out
    ran_out = True  # whether some episode lasted every tick
    for _ in range(program.n_ticks):
        readout = read(ticked)
        hook.before_tick(params, carry, readout)
        carry, u = tick_fn(params, carry, readout, False)
        hook.after_tick(carry)
        live = np.flatnonzero(np.asarray(carry.metrics.outcome) == Outcome.RUNNING)
        if live.size == 0:
            ran_out = False
            break
        ctrl[ticked[live]] = np.asarray(u, np.float64)[live]
        batch.step(ids=ticked[live], nstep=group.substeps)
        hook.after_step(batch)
        size = _bucket(live.size, min_tick_batch)
        if 4 * live.size <= len(ticked) and size < len(ticked):
            ended = np.setdiff1d(np.arange(len(ticked)), live)
            keep = np.concatenate([live, ended[:size - live.size]])
            _write_back(final, ticked, carry.metrics)
            ticked, params, carry = ticked[keep], take(params, keep), take(carry, keep)
    readout = read(ticked)
    if ran_out:
        hook.before_tick(params, carry, readout)
    carry, _ = tick_fn(params, carry, readout, True)
    if ran_out:
        hook.after_tick(carry)
    _write_back(final, ticked, carry.metrics)
    return final


def _write_back(final: Metrics, rows: np.ndarray, metrics: Metrics) -> None:
    for whole, part in zip(jax.tree.leaves(final), jax.tree.leaves(metrics)):
        whole[rows] = np.asarray(part)
