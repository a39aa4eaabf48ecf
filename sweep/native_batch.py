"""The native MuJoCo backend: a group of episodes on `mujoco.batch.Batch` (all CPU cores).

The physics runs in C on a thread pool, each simulation on its own compiled model; the
controller and the metrics are the same JAX tick as the MJX backend's, called once per
control tick for the whole batch. Ended episodes are no longer stepped.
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


def run_group(group: Group, nthread: int = 0) -> Metrics:
    models = [scene.model for scene in group.scenes]
    batch = make_batch(models, nthread)
    views = {name: batch.bind(name) for name in _FIELDS}
    ctrl = batch.bind("ctrl")
    program = group.program

    def read() -> Readout:
        v = {k: np.asarray(x, np.float32) for k, x in views.items()}
        v["time"] = v["time"].reshape(-1)
        v["site_xmat"] = v["site_xmat"].reshape(len(models), -1, 9)
        v["site_xpos"] = v["site_xpos"].reshape(len(models), -1, 3)
        return Readout(**v)

    begin_fn, tick_fn = batched(program)
    batch.forward()  # derived fields at the start state
    carry = begin_fn(group.params, read())
    for _ in range(program.n_ticks):
        carry, u = tick_fn(group.params, carry, read(), False)
        running = np.flatnonzero(np.asarray(carry.metrics.outcome) == Outcome.RUNNING)
        if running.size == 0:
            break
        ctrl[:] = np.asarray(u, np.float64)
        batch.step(ids=running, nstep=group.substeps)
    carry, _ = tick_fn(group.params, carry, read(), True)
    return jax.tree.map(np.asarray, carry.metrics)
