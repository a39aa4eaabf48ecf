"""Eq. (4): active wheel speeds that follow the (rolled, eq. 3) backbone curve."""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from controller_jax.curve import Curve, roll, span_integrals


def axle_yaw_curvature(curve: Curve, Psi=0.0):
    """Rolled kappa_y at each axle k = 0..n (axle k at s_head - k L), shape (n+1,) [1/m].

    The curvature is piecewise constant and axles sit on span boundaries, so it is taken
    as the mean over the module around the axle, [s_k - l, s_k + l] (the rigid part that
    carries the wheels), cut to the body's half-link at the head and the tail axles. On a
    constant arc this is 1/R.
    """
    ky, _ = roll(curve.kappa_yaw, curve.kappa_pitch, Psi)
    n, c = curve.n_modules, curve.cells_per_link
    f, h = curve.head_frac, curve.cell_size
    ends = span_integrals(ky, f, h, np.array([0, (2 * n - 1) * c]), c) / curve.link_length
    starts = c * (2 * np.arange(1, n) - 1)
    body = span_integrals(ky, f, h, starts, 2 * c) / (2.0 * curve.link_length)
    return jnp.concatenate([ends[:1], body, ends[1:]])


def wheel_speeds(curve: Curve, v, wheel_offset, Psi=0.0):
    """Eq. (4), v_j = (R_i - l_wj) / R_i v = (1 - kappa_y(s_i) l_wj) v, shape (n+1, 2).

    Columns are [left, right]: the left wheel is at l_wj = +l_w (towards +e_p, the inside
    of a kappa_y > 0 turn), the right one at -l_w. No division, so R -> inf is fine.
    """
    kappa = axle_yaw_curvature(curve, Psi)[:, None]
    offset = jnp.stack([wheel_offset, -wheel_offset])[None, :]
    return (1.0 - kappa * offset) * v
