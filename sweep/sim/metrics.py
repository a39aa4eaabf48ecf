"""Per-episode outcome and metrics, accumulated tick by tick on device.

The outcome is decided once and then frozen: later ticks of an ended episode are masked.
Order of precedence at a tick: diverged (a NaN or an exploding state is never a success;
nor is a clock that did not advance: native MuJoCo resets a simulation whose
accelerations blew up, which would otherwise read as a robot standing still),
fell, success, then the no-progress verdicts (torque_saturated, joint_limit, stuck), and
at the end of the episode timeout.
"""
from __future__ import annotations

import enum

import jax
import jax.numpy as jnp
import numpy as np

from controller_jax.pytree import pytree_dataclass
from models.terrain.base import Terrain

MAX_PATH_POINTS = 4
# A body speed above this [m/s, rad/s] means the simulation has blown up. Wheels are left
# out: a passive wheel's tiny inertia lets an edge spin it fast with no harm done.
MAX_SPEED = 50.0


class Outcome(enum.IntEnum):
    RUNNING = 0
    SUCCESS = 1
    STUCK = 2
    FELL = 3
    JOINT_LIMIT = 4
    TORQUE_SATURATED = 5
    DIVERGED = 6
    TIMEOUT = 7


@pytree_dataclass
class TerrainData:
    goal_lo: jax.Array  # (3,)
    goal_hi: jax.Array  # (3,)
    fall_z: jax.Array
    path: jax.Array  # (MAX_PATH_POINTS, 2), the last point repeated as padding

    @staticmethod
    def from_terrain(terrain: Terrain) -> "TerrainData":
        pts = np.asarray(terrain.path, dtype=float)
        pad = np.repeat(pts[-1:], MAX_PATH_POINTS - len(pts), axis=0)
        return TerrainData(np.asarray(terrain.goal_lo, float), np.asarray(terrain.goal_hi, float),
                           np.asarray(terrain.fall_z, float), np.concatenate([pts, pad]))


@pytree_dataclass
class Limits:
    """Per-instance thresholds (batched): servo limits and the no-progress rule."""

    joint_stall_torque: jax.Array
    wheel_stall_torque: jax.Array
    yaw_limit: jax.Array
    pitch_limit: jax.Array
    stuck_time: jax.Array  # no progress for this long ends the episode [s]
    stuck_distance: jax.Array  # progress smaller than this does not count [m]


@pytree_dataclass
class Metrics:
    outcome: jax.Array  # int32 Outcome
    t_end: jax.Array  # when the outcome was decided [s]
    t_success: jax.Array  # nan unless it succeeded
    progress: jax.Array  # best tail progress along the path [m]
    t_progress: jax.Array  # when `progress` last grew by stuck_distance
    progress_mark: jax.Array  # the progress at t_progress
    peak_joint_torque: jax.Array  # max |tau| / tau_stall over the joints
    peak_wheel_torque: jax.Array  # max |tau| / tau_stall over the driven wheels
    saturated_time: jax.Array  # time since t_progress with a joint saturated [s]
    limit_time: jax.Array  # time since t_progress with a joint at its limit [s]
    joint_saturated_time: jax.Array  # (2n-1,) saturated_time per joint (yaw then pitch)
    joint_limit_time: jax.Array  # (2n-1,) limit_time per joint
    fell_axle: jax.Array  # int32: the lowest axle when the robot fell (0 = head), else -1
    energy: jax.Array  # mechanical work of all motors, sum |tau omega| dt [J]
    slip_sum: jax.Array  # sum over ticks of the mean slip of driven wheels on the ground
    slip_ticks: jax.Array
    start_progress: jax.Array  # the tail's path distance at the start
    prev_axle_pos: jax.Array  # (n+1, 3)
    t_last: jax.Array  # the sim time at the previous tick (-inf before the first)


def path_distance(path: jax.Array, xy: jax.Array) -> jax.Array:
    a, b = path[:-1], path[1:]
    seg = b - a
    seg_len2 = jnp.maximum(jnp.sum(seg * seg, axis=-1), 1e-12)
    seg_len = jnp.sqrt(jnp.sum(seg * seg, axis=-1))
    start = jnp.concatenate([jnp.zeros(1), jnp.cumsum(seg_len)[:-1]])
    t = jnp.clip(jnp.sum((xy - a) * seg, axis=-1) / seg_len2, 0.0, 1.0)
    dist = jnp.linalg.norm(xy - (a + t[:, None] * seg), axis=-1)
    dist = jnp.where(seg_len > 0, dist, jnp.inf)  # padding segments never win
    best = jnp.argmin(dist)
    return (start + t * seg_len)[best]


def init_metrics(terrain: TerrainData, axle_pos: jax.Array) -> Metrics:
    f = jnp.float32
    start = path_distance(terrain.path, axle_pos[-1, :2])
    zero = jnp.zeros((), f)
    joints = jnp.zeros(2 * axle_pos.shape[0] - 3, f)  # n yaw + n - 1 pitch joints
    return Metrics(
        outcome=jnp.int32(Outcome.RUNNING), t_end=zero, t_success=jnp.full((), jnp.nan, f),
        progress=zero, t_progress=zero, progress_mark=zero, peak_joint_torque=zero,
        peak_wheel_torque=zero, saturated_time=zero, limit_time=zero,
        joint_saturated_time=joints, joint_limit_time=joints, fell_axle=jnp.int32(-1), energy=zero,
        slip_sum=zero, slip_ticks=zero, start_progress=start.astype(f),
        prev_axle_pos=axle_pos.astype(f), t_last=jnp.full((), -jnp.inf, f))


@pytree_dataclass
class TickPhysics:
    """What the metrics need from one tick."""

    t: jax.Array
    dt: jax.Array
    axle_pos: jax.Array  # (n+1, 3)
    qpos: jax.Array
    qvel: jax.Array
    body_qvel: jax.Array  # qvel of the root and the yaw and pitch joints (no wheels)
    phi: jax.Array
    psi: jax.Array
    joint_torque: jax.Array  # (2n-1,) yaw then pitch
    joint_speed: jax.Array  # (2n-1,)
    wheel_torque: jax.Array  # (n_active,)
    wheel_speed: jax.Array  # (n_active,) [rad/s]
    wheel_axle: jax.Array  # (n_active,) int, static in practice
    wheel_radius: jax.Array
    on_ground: jax.Array  # (n+1,) bool, from the bottom sensors
    heading: jax.Array  # (n+1, 2) unit forward direction of each axle in the xy plane
    ctrl_finite: jax.Array  # bool: the controller's output at this tick is finite


def update_metrics(m: Metrics, terrain: TerrainData, lim: Limits, tp: TickPhysics,
                   is_last: jax.Array) -> Metrics:
    """Advance the metrics by one tick; an episode that has ended keeps its metrics."""
    running = m.outcome == Outcome.RUNNING
    finite = jnp.all(jnp.isfinite(tp.qpos)) & jnp.all(jnp.isfinite(tp.qvel))
    reset = (tp.t - m.t_last) < 0.5 * tp.dt  # time went back or stood still: a reset
    diverged = (~finite | reset | ~tp.ctrl_finite
                | (jnp.max(jnp.abs(jnp.where(finite, tp.body_qvel, 0.0))) > MAX_SPEED))
    fell = jnp.any(tp.axle_pos[:, 2] < terrain.fall_z)
    inside = (tp.axle_pos >= terrain.goal_lo) & (tp.axle_pos <= terrain.goal_hi)
    success = jnp.all(inside)

    progress_now = path_distance(terrain.path, tp.axle_pos[-1, :2]) - m.start_progress
    progress = jnp.maximum(m.progress, progress_now)
    advanced = progress >= m.progress_mark + lim.stuck_distance
    t_progress = jnp.where(advanced, tp.t, m.t_progress)
    mark = jnp.where(advanced, progress, m.progress_mark)

    joint_ratio = jnp.abs(tp.joint_torque) / lim.joint_stall_torque
    wheel_ratio = jnp.abs(tp.wheel_torque) / lim.wheel_stall_torque
    limits = jnp.concatenate([jnp.full(tp.phi.shape, lim.yaw_limit),
                              jnp.full(tp.psi.shape, lim.pitch_limit)])
    joint_at_limit = jnp.abs(jnp.concatenate([tp.phi, tp.psi])) > limits - jnp.radians(1.0)
    joint_saturated = joint_ratio > 0.95
    at_limit, saturated = jnp.any(joint_at_limit), jnp.any(joint_saturated)
    sat_time = jnp.where(advanced, 0.0, m.saturated_time + tp.dt * saturated)
    lim_time = jnp.where(advanced, 0.0, m.limit_time + tp.dt * at_limit)
    joint_sat = jnp.where(advanced, 0.0, m.joint_saturated_time + tp.dt * joint_saturated)
    joint_lim = jnp.where(advanced, 0.0, m.joint_limit_time + tp.dt * joint_at_limit)

    # Slip of driven wheels whose axle is on the ground: 1 - ground speed / rim speed.
    axle_v = jnp.sum((tp.axle_pos[:, :2] - m.prev_axle_pos[:, :2]) * tp.heading, -1) / tp.dt
    rim = tp.wheel_speed * tp.wheel_radius
    v = axle_v[tp.wheel_axle]
    counted = tp.on_ground[tp.wheel_axle] & (jnp.abs(rim) > 0.02)
    slip = jnp.where(counted, jnp.clip(1.0 - v / jnp.where(counted, rim, 1.0), -1.0, 1.0), 0.0)
    n_counted = jnp.sum(counted)
    slip_mean = jnp.where(n_counted > 0, jnp.sum(jnp.abs(slip)) / jnp.maximum(n_counted, 1), 0.0)

    power = (jnp.sum(jnp.abs(tp.joint_torque * tp.joint_speed))
             + jnp.sum(jnp.abs(tp.wheel_torque * tp.wheel_speed)))
    no_progress = (tp.t - t_progress) > lim.stuck_time
    verdict = jnp.select(
        [diverged, fell, success,
         no_progress & (sat_time > 0.5 * lim.stuck_time),
         no_progress & (lim_time > 0.5 * lim.stuck_time), no_progress, is_last],
        [Outcome.DIVERGED, Outcome.FELL, Outcome.SUCCESS, Outcome.TORQUE_SATURATED,
         Outcome.JOINT_LIMIT, Outcome.STUCK, Outcome.TIMEOUT], Outcome.RUNNING).astype(jnp.int32)

    def keep(old, new):
        return jnp.where(running, new, old)

    clean = finite  # never let a NaN state pollute the accumulators
    return Metrics(
        outcome=keep(m.outcome, verdict),
        t_end=keep(m.t_end, jnp.where(verdict != Outcome.RUNNING, tp.t, m.t_end)),
        t_success=keep(m.t_success, jnp.where(verdict == Outcome.SUCCESS, tp.t, m.t_success)),
        progress=keep(m.progress, jnp.where(clean, progress, m.progress)),
        t_progress=keep(m.t_progress, t_progress), progress_mark=keep(m.progress_mark, mark),
        peak_joint_torque=keep(m.peak_joint_torque,
                               jnp.where(clean, jnp.maximum(m.peak_joint_torque, joint_ratio.max()),
                                         m.peak_joint_torque)),
        peak_wheel_torque=keep(m.peak_wheel_torque,
                               jnp.where(clean, jnp.maximum(m.peak_wheel_torque, wheel_ratio.max()),
                                         m.peak_wheel_torque)),
        saturated_time=keep(m.saturated_time, sat_time), limit_time=keep(m.limit_time, lim_time),
        joint_saturated_time=keep(m.joint_saturated_time, joint_sat),
        joint_limit_time=keep(m.joint_limit_time, joint_lim),
        fell_axle=keep(m.fell_axle, jnp.where(verdict == Outcome.FELL,
                                              jnp.argmin(tp.axle_pos[:, 2]).astype(jnp.int32),
                                              m.fell_axle)),
        energy=keep(m.energy, m.energy + jnp.where(clean, power * tp.dt, 0.0)),
        slip_sum=keep(m.slip_sum, m.slip_sum + jnp.where(clean, slip_mean, 0.0)),
        slip_ticks=keep(m.slip_ticks, m.slip_ticks + (clean & (n_counted > 0))),
        start_progress=m.start_progress,
        prev_axle_pos=keep(m.prev_axle_pos, jnp.where(clean, tp.axle_pos, m.prev_axle_pos)),
        t_last=keep(m.t_last, tp.t),
    )


def summary(m: Metrics) -> dict[str, np.ndarray]:
    """The per-episode columns of the results table (host side, batched arrays)."""
    slip = np.asarray(m.slip_sum) / np.maximum(np.asarray(m.slip_ticks), 1)
    return {
        "outcome": np.array([Outcome(int(o)).name.lower() for o in np.ravel(m.outcome)]),
        "t_end": np.ravel(m.t_end), "time_to_success": np.ravel(m.t_success),
        "progress": np.ravel(m.progress), "peak_joint_torque_ratio": np.ravel(m.peak_joint_torque),
        "peak_wheel_torque_ratio": np.ravel(m.peak_wheel_torque), "mean_wheel_slip": np.ravel(slip),
        "energy": np.ravel(m.energy),
    }
