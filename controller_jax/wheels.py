"""Eq. (4): active wheel speeds that follow the (rolled, eq. 3) backbone curve."""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from controller_jax.curve import Curve, roll


def axle_yaw_curvature(curve: Curve, Psi=0.0):
    """Rolled kappa_y(s_k) at each axle k = 0..n (axle k at s_head - k L), shape (n+1,) [1/m].

    The point value, as eq. (4) has it: eq. (2)'s yaw spans end at the axles, so the rigid
    part that carries axle k points along the curve's tangent at s_k and turns at
    v kappa_y(s_k) as the robot moves on. Axle k sits in cell 2 k N (N cells per link).
    """
    axles = 2 * curve.cells_per_link * np.arange(curve.n_modules + 1)
    ky, _ = roll(curve.kappa_yaw[axles], curve.kappa_pitch[axles], Psi)
    return ky


def wheel_factors(curve: Curve, wheel_offset, Psi=0.0):
    """Eq. (4) per unit v, (R_i - l_wj) / R_i = 1 - kappa_y(s_i) l_wj, shape (n+1, 2).

    Columns are [left, right]: the left wheel is at l_wj = +l_w (towards +e_p, the inside
    of a kappa_y > 0 turn), the right one at -l_w. No division, so R -> inf is fine.
    """
    kappa = axle_yaw_curvature(curve, Psi)[:, None]
    offset = jnp.stack([wheel_offset, -wheel_offset])[None, :]
    return 1.0 - kappa * offset


def wheel_speeds(curve: Curve, v, wheel_offset, Psi=0.0):
    """Eq. (4), v_j = (1 - kappa_y(s_i) l_wj) v [m/s], shape (n+1, 2), [left, right]."""
    return wheel_factors(curve, wheel_offset, Psi) * v


def outer_wheel_factor(kappa_yaw, wheel_offset):
    """Eq. (4)'s largest factor on a turn of curvature kappa_yaw: the outer wheel runs at
    (1 + |kappa_y| l_w) v. Plain arithmetic, so floats (the operator) and arrays alike."""
    return 1.0 + abs(kappa_yaw) * abs(wheel_offset)


def speed_limit(curve: Curve, v, wheel_offset, wheel_speed_max, kappa_yaw, kappa_pitch,
                Psi=0.0):
    """v scaled down, if need be, so that no wheel of eq. (4) is asked for more than
    `wheel_speed_max` [m/s]: the outer wheels of a tight turn, or every wheel of a design
    whose servos cannot reach v. All wheels slow together, so eq. (4)'s ratios, and with
    them the curve the body follows, are kept.

    Taken before the curve advances: over the body (cells 0 .. 2 n N, whatever this tick's
    step brings to an axle) and the head command (kappa_yaw, kappa_pitch) about to enter it.
    So it holds with no transient, and v stays steady through a turn.
    """
    body = slice(0, 2 * curve.cells_per_link * curve.n_modules + 1)
    ky, _ = roll(curve.kappa_yaw[body], curve.kappa_pitch[body], Psi)
    head, _ = roll(kappa_yaw, kappa_pitch, Psi)
    demand = outer_wheel_factor(jnp.maximum(jnp.max(jnp.abs(ky)), jnp.abs(head)), wheel_offset)
    return jnp.sign(v) * jnp.minimum(jnp.abs(v), wheel_speed_max / demand)
