"""The operator's commands of Fig. 4 for the stair controller: next stage, next riser height.

``given``: the riser heights come from the params, one per stage (the paper's experiments,
where the operator set the height by eye). ``sensed``: automated from the head's bottom
distance sensor and the body's proprioception (head IMU pitch + measured pitch angles):

* the ground under the head is measured relative to the tread j-1 the head's part starts
  from, under axle k (reference_axle: wheel b of the head part, axle 3, or wheel a of the
  part before it while that part holds axle 3), ``g = z_0 - (rho_0 + e) cos(theta_1) - (z_k - r)``;
* up: the head is raised to a probe height (the tallest riser the design can climb); once
  ``g`` settles (update_estimate: it holds while the robot drives on) on a value in the
  two-module range, that is the riser height and the head is lowered onto the tread. A
  probe that cannot rise (its pitch joints held at stall: a ceiling, as inside a pipe) finds
  no next stage either. Later
  head parts start at the riser last measured and take a new height only from a ray that
  looks down at a tread
  (the probe's steep head module reads risers and treads beyond). No riser seen for
  ``no_stage_distance`` of travel: no next stage, the probe is folded away;
* down: the drop under the head is read relative to axle 1 while that axle is on its
  tread (``ref=1``): the head's ray looks past the nose for the L of travel before axle 1
  reaches it. The first settled drop in the two-module range is latched and spans the next
  head part when wheel c leaves the tread; later readings cannot replace it (on treads
  shorter than 2L the head is over the step after next by then). A new head part clears it.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from controller_jax.pytree import pytree_dataclass
from controller_jax.shift_machine import IDLE, axle_heights, clearance, sensor_tilt


@pytree_dataclass
class OperatorState:
    g_fast: jax.Array  # average of the head's ground height over tread j-1 [m]
    g_anchor: jax.Array  # the average where its current run within the band began [m]
    stable: jax.Array  # how far a riser face's reading would have moved in that run [m]
    locked: jax.Array  # bool: the head slot's height has been set from the sensor
    probe_s: jax.Array  # travel with the probe up and no riser seen [m]
    no_stage: jax.Array  # bool: the operator says there is no next stage (latched)
    d_fast: jax.Array  # down: fast average of the drop under the head below axle 1 [m]
    d_slow: jax.Array  # down: slow average [m]
    d_stable: jax.Array  # int: consecutive ticks of agreement with axle 1 on its tread
    drop: jax.Array  # down: latched next riser height, 0 while none is seen [m]
    h_last: jax.Array  # up: the riser height last measured, 0 before the first [m]
    block_t: jax.Array  # up: time the probe's joints have been held at stall [s]


def init_operator(dtype=jnp.float32) -> OperatorState:
    z = jnp.zeros((), dtype)
    return OperatorState(z, z, z, jnp.asarray(False), z, jnp.asarray(False),
                         z, z, jnp.int32(0), z, z, z)


def reference_axle(slot_i, phase):
    """Axle whose tread the head's part climbs from (up) or leaves (down): tread j-1 [int].

    Wheel b of the head part, axle 3, unless the part before it is at i = 3, where axle 3
    is the top of that part's vertical module, L above any tread; then that part's wheel
    a (a'), axle i - 1 = 2, which keeps its place on tread j-1 through the shift (III-A, B).
    """
    behind = (phase != IDLE) & (slot_i >= 2)
    i_prev = jnp.min(jnp.where(behind, slot_i, 4))
    return jnp.clip(i_prev - 1, 1, 3)


def head_ground(obs, theta, L, r, sensor_depth, ref=3):
    """Ground height under the head's sensor ray relative to the tread under axle ``ref``
    (reference_axle) [m]."""
    z = axle_heights(theta, L)
    clr = clearance(obs.bottom_range, sensor_tilt(theta), sensor_depth)
    return z[0] - clr[0] - (z[ref] - r)


ALPHA_FAST, ALPHA_SLOW = 0.3, 0.05  # per-tick gains of the fast and slow averages


def _average(prev, x, ok, alpha):
    """One tick of an exponential average of ``x`` where ``ok`` (else kept)."""
    return jnp.where(ok, prev + alpha * (x - prev), prev)


def settle(fast, slow, stable, x, ok, tol):  # the descent's drop (update_drop)
    """Fast and slow averages of ``x`` where ``ok`` (else kept), and the count of
    consecutive ticks they agree within ``tol`` (reset on a miss or a disagreement)."""
    f, s = _average(fast, x, ok, ALPHA_FAST), _average(slow, x, ok, ALPHA_SLOW)
    n = jnp.where(ok & (jnp.abs(f - s) < tol), jnp.minimum(stable + 1, 1000), 0)
    return f, s, n


def update_estimate(st: OperatorState, g, tol, ds, tilt):
    """Average of the head's ground height ``g`` (a miss, NaN, keeps it) and how settled it
    is. A point ray cannot tell a tread from a riser face by one reading, but driving on
    can: over travel ``ds`` a reading on a face moves by ds / tan(tilt) (the ray's angle from
    the vertical), one on a tread holds. ``stable`` sums that would-be motion over the
    ticks the average has stayed within ``tol`` of where the run began (a miss or a step
    out of the band starts a new run); at a standstill it does not grow, at a turn of a
    sweep the band breaks. Below 45 deg the sum is taken at 45 deg (a steep ray meets a
    face only near its foot)."""
    ok = jnp.isfinite(g)
    a = _average(st.g_fast, g, ok, ALPHA_FAST)
    inside = ok & (jnp.abs(a - st.g_anchor) < tol)
    cot = jnp.abs(jnp.cos(tilt)) / jnp.maximum(jnp.abs(jnp.sin(tilt)), 1e-6)
    run = jnp.where(inside, jnp.minimum(st.stable + ds * jnp.minimum(cot, 1.0), 1.0), 0.0)
    return st.replace(g_fast=a, g_anchor=jnp.where(inside, st.g_anchor, a), stable=run)


def riser_in_range(h, L):
    """A height the two-module connecting part could span, with a little slack."""
    return (h > 0.8 * L) & (h < 2.0 * L + 0.02)


def update_drop(st: OperatorState, g1, axle1_on, tol, ticks, L):
    """Descent: latch the first settled drop ``-g1`` (head ground below axle 1) in the
    two-module range, counted only while axle 1 stands on its tread; a latch holds."""
    ok = jnp.isfinite(g1) & axle1_on
    df, ds, stable = settle(st.d_fast, st.d_slow, st.d_stable, -jnp.where(ok, g1, 0.0), ok, tol)
    latch = (st.drop <= 0.0) & (stable >= ticks) & riser_in_range(df, L)
    return st.replace(d_fast=df, d_slow=ds, d_stable=stable, drop=jnp.where(latch, df, st.drop))
