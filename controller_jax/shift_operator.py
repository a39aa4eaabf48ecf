"""The operator's commands of Fig. 4 for the stair controller: next stage, next riser height.

``given``: the riser heights come from the params, one per stage (the paper's experiments,
where the operator set the height by eye). ``sensed``: automated from the head's bottom
distance sensor and the body's proprioception (head IMU pitch + measured pitch angles):

* the ground under the head is measured relative to the tread j-1 the head's part starts
  from, under axle k (reference_axle: wheel b of the head part, axle 3, or wheel a of the
  part before it while that part holds axle 3), ``g = z_0 - (rho_0 + e) cos(theta_1) - (z_k - r)``;
* up: the head is raised to a probe height (the tallest riser the design can climb); once
  ``g`` settles (fast and slow averages agree) on a value in the two-module range, that is
  the riser height and the head is lowered onto the tread. No riser seen for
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
    g_fast: jax.Array  # fast average of the head's ground height over tread j-1 [m]
    g_slow: jax.Array  # slow average [m]
    stable: jax.Array  # int: ticks with fast and slow averages within tolerance
    locked: jax.Array  # bool: the head slot's height has been set from the sensor
    probe_s: jax.Array  # travel with the probe up and no riser seen [m]
    no_stage: jax.Array  # bool: the operator says there is no next stage (latched)
    d_fast: jax.Array  # down: fast average of the drop under the head below axle 1 [m]
    d_slow: jax.Array  # down: slow average [m]
    d_stable: jax.Array  # int: consecutive ticks of agreement with axle 1 on its tread
    drop: jax.Array  # down: latched next riser height, 0 while none is seen [m]


def init_operator(dtype=jnp.float32) -> OperatorState:
    z = jnp.zeros((), dtype)
    return OperatorState(z, z, jnp.int32(0), jnp.asarray(False), z, jnp.asarray(False),
                         z, z, jnp.int32(0), z)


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


def update_estimate(st: OperatorState, g, alpha_fast, alpha_slow, tol):
    """Averages of the head's ground height; a miss (NaN) keeps the old averages."""
    ok = jnp.isfinite(g)
    gf = jnp.where(ok, st.g_fast + alpha_fast * (g - st.g_fast), st.g_fast)
    gs = jnp.where(ok, st.g_slow + alpha_slow * (g - st.g_slow), st.g_slow)
    stable = jnp.where(ok & (jnp.abs(gf - gs) < tol), st.stable + 1, 0)
    return st.replace(g_fast=gf, g_slow=gs, stable=jnp.minimum(stable, 1000))


def riser_in_range(h, L):
    """A height the two-module connecting part could span, with a little slack."""
    return (h > 0.8 * L) & (h < 2.0 * L + 0.02)


def update_drop(st: OperatorState, g1, axle1_on, alpha_fast, alpha_slow, tol, ticks, L):
    """Descent: latch the first settled drop ``-g1`` (head ground below axle 1) in the
    two-module range, counted only while axle 1 stands on its tread; a latch holds."""
    ok = jnp.isfinite(g1) & axle1_on
    d = -jnp.where(ok, g1, 0.0)
    df = jnp.where(ok, st.d_fast + alpha_fast * (d - st.d_fast), st.d_fast)
    ds = jnp.where(ok, st.d_slow + alpha_slow * (d - st.d_slow), st.d_slow)
    stable = jnp.where(ok & (jnp.abs(df - ds) < tol), jnp.minimum(st.d_stable + 1, 1000), 0)
    latch = (st.drop <= 0.0) & (stable >= ticks) & riser_in_range(df, L)
    return st.replace(d_fast=df, d_slow=ds, d_stable=stable, drop=jnp.where(latch, df, st.drop))
