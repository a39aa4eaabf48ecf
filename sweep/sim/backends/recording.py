"""Re-simulate one episode tick by tick on native MuJoCo, keep everything, log it to rerun.

`record_episode` runs a group of one through the sweep's own loop
(`sweep.sim.backends.native.run_group`) with a tick hook, so the replay takes the sweep's
path; per tick it keeps the body poses, what the tick observed, the Control it produced
and the controller state after it.
sweep.tools.rerun_log turns such a `Trace` into a rerun recording.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco.batch import Batch

from sweep.sim.backends.native import TickHook, run_group
from sweep.sim.build import Group
from sweep.sim.episode import Program
from sweep.sim.observe import Readout, joint_efforts, observe, wheel_efforts

@dataclasses.dataclass(frozen=True)
class Trace:
    """One episode, one row per control tick (the state the tick judged, then its output)."""

    t: np.ndarray  # (T,) [s]
    qpos: np.ndarray  # (T, nq)
    bodies: np.ndarray  # (B,) robot body ids
    xpos: np.ndarray  # (T, B, 3)
    xquat: np.ndarray  # (T, B, 4) wxyz
    probe: dict  # what the tick saw and asked for (see _probe), arrays (T, ...)
    state: Any  # controller state after each tick, leaves (T, ...)
    metrics: Any  # final sweep.metrics.Metrics (host scalars)
    joint_stall: float  # [N m]
    wheel_stall: float
    wheel_radius: float


def _probe(program: Program, p, carry, r: Readout) -> dict:
    """What `tick` sees and asks for, recomputed from its inputs (same noise key); only
    recorded: the simulation always takes tick's own ctrl."""
    lay = program.layout
    _, sub = jax.random.split(carry.key)
    obs = observe(lay, p.inst, r, sub)
    _, control = program.controller.step(p.controller, carry.controller, obs)
    yaw, pitch = joint_efforts(lay, p.inst, r)
    return dict(obs=obs, control=control, joint_torque=jnp.concatenate([yaw, pitch]),
                wheel_torque=wheel_efforts(lay, p.inst, r), wheel_omega=r.qvel[lay.dof_wheel],
                on_ground=(obs.bottom_range >= 0) & (obs.bottom_range < p.ground_threshold),
                axle_pos=r.site_xpos[lay.site_axle])


def _first(tree: Any) -> Any:
    return jax.tree.map(lambda x: np.asarray(x)[0], tree)


class _Recorder(TickHook):
    """Keeps what a Trace holds, tick by tick, from run_group's loop."""

    def __init__(self, group: Group, on_tick: Callable | None) -> None:
        self.model = group.scenes[0].model
        self.probe_fn = jax.jit(jax.vmap(functools.partial(_probe, group.program)))
        self.on_tick, self.rows, self.row = on_tick, [], {}
        self.probe_data = mujoco.MjData(self.model) if on_tick is not None else None

    def start(self, batch: Batch) -> None:
        self.pose = {name: batch.bind(name) for name in ("time", "qpos", "xpos", "xquat")}

    def before_tick(self, params, carry, readout) -> None:
        self.row = {"probe": _first(self.probe_fn(params, carry, readout)),
                    **{k: np.array(v[0], np.float64) for k, v in self.pose.items()}}

    def after_tick(self, carry) -> None:
        self.rows.append({**self.row, "state": _first(carry.controller)})

    def after_step(self, batch: Batch) -> None:
        if self.on_tick is not None:
            data = batch.get_data(0, self.probe_data)
            mujoco.mj_forward(self.model, data)
            self.on_tick(self.model, data)


def record_episode(group: Group,
                   on_tick: Callable[[mujoco.MjModel, mujoco.MjData], None] | None = None) -> Trace:
    """Run a group of one episode through `run_group`, recording every tick.
    `on_tick(model, data)`, if given, sees a copy of the simulation after each tick's
    physics (mj_forward run on it: contacts and their forces current), for probes that
    need more than the Trace keeps; it cannot change the run."""
    if len(group.scenes) != 1:
        raise ValueError(f"record_episode runs a group of one episode, not {len(group.scenes)}")
    recorder = _Recorder(group, on_tick)
    metrics = run_group(group, hook=recorder)
    rows = recorder.rows
    col = {k: jax.tree.map(lambda *xs: np.stack(xs), *[r[k] for r in rows]) for k in rows[0]}
    bodies = np.arange(group.program.layout.body_head, group.scenes[0].model.nbody)
    lim = group.params.limits
    return Trace(
        t=col["time"].reshape(-1), qpos=col["qpos"], bodies=bodies, xpos=col["xpos"][:, bodies],
        xquat=col["xquat"][:, bodies], probe=col["probe"], state=col["state"],
        metrics=_first(metrics),
        joint_stall=float(lim.joint_stall_torque[0]), wheel_stall=float(lim.wheel_stall_torque[0]),
        wheel_radius=float(group.params.wheel_radius[0]))
