"""Descending shift on the stair (paper III-E, Fig. 5(c), (d)) and its forward distance Delta_L.

Stair frame: riser at x = 0, upper tread j at z = h behind it (x <= 0), lower tread at
z = 0 ahead; the robot drives towards +x. Before the shift (shift_down_angles at t~ = 0)
module i stands vertical, module i+1 runs up over the nose and module i+2 lies on the upper
tread; the shift starts when wheel c, axle i+1 (where modules i+1 and i+2 meet), leaves
the tread, i.e. passes the nose by ``trigger_offset``.

Why Delta_L > 0 (Fig. 5(d)): the end shape is the climb's start shape, which is clear of
the step only with its vertical module (now i+1) Delta_a or more ahead of the riser. Wheel
b' = axle i+2 stays put relative to the robot, L behind axle i+1, and the inclined module
i+2 runs w = d_c - L ahead of it, so the vertical module ends at w - L + Delta_L past the
nose: Delta_L >= Delta_a + L - w - trigger_offset (descent_forward_end). With axle i+2 as
the trigger instead (the paper's c + 1, offset L), the bound is Delta_a - w <= 0.

That bound is only the end of the story: with eq. (12) the robot advances Delta_L t~ at
constant speed while the cam runs the shape ahead of it mid-shift, so descent_forward
takes Delta_L = max over t~ of f(t~) / t~, where f(t~) is the forward shift that clears the
shape at t~ of the upper step (closed form per wheel and bottom face, on a grid of t~).
"""
from __future__ import annotations

import jax.numpy as jnp

from controller_jax.shift_geometry import clamp_riser, rise_run, shift_chain, shift_down_angles
from controller_jax.shift_stairs import delta_a


def descent_axles(L, r, h, t_tilde, Delta_L=0.0, trigger_offset=0.0):
    """Axles i-3 .. i+3 (..., 7, 2) of the descending shift in the stair frame (row k = i-3+k).

    The robot advances Delta_L t~ (eq. 12); h outside [L, 2L] is clamped.
    """
    hc, _ = clamp_riser(L, h)
    t = jnp.clip(jnp.asarray(t_tilde), 0.0, 1.0)
    x_b = trigger_offset - L + Delta_L * t  # b' = axle i+2, L behind wheel c at the start
    b = jnp.stack(jnp.broadcast_arrays(x_b, hc + r), axis=-1)
    return shift_chain(L, shift_down_angles(L, h, t), b)


def forward_needed(axles, r, body_below, h):
    """Smallest forward shift [m] clearing a shape (..., k, 2) of the step {x <= 0, z <= h}."""
    x, z = axles[..., 0], axles[..., 1]
    tol = 1e-6 * r  # wheels and faces resting on the upper tread, up to rounding
    # A wheel below z = h + r must keep r from the riser, or from the nose if above z = h.
    lift = jnp.clip(z - h, 0.0, r)
    disc = jnp.where(z < h + r - tol, jnp.sqrt(r**2 - lift**2) - x, -jnp.inf)
    # A bottom face must have no point below the upper tread behind the riser.
    head, tail = axles[..., :-1, :], axles[..., 1:, :]
    u = head - tail
    u = u / jnp.linalg.norm(u, axis=-1, keepdims=True)
    n = jnp.stack([u[..., 1], -u[..., 0]], axis=-1)
    p0, p1 = tail + body_below * n, head + body_below * n
    (x0, z0), (x1, z1) = (p0[..., 0], p0[..., 1]), (p1[..., 0], p1[..., 1])
    dz = z1 - z0
    crosses = (z0 - h) * (z1 - h) < 0.0
    x_cross = x0 + (h - z0) / jnp.where(crosses, dz, 1.0) * (x1 - x0)
    low_x = jnp.minimum(jnp.where(z0 < h - tol, x0, jnp.inf), jnp.where(z1 < h - tol, x1, jnp.inf))
    low_x = jnp.minimum(low_x, jnp.where(crosses, x_cross, jnp.inf))
    return jnp.maximum(disc.max(axis=-1), (-low_x).max(axis=-1))


def descent_forward_end(L, r, body_below, h, trigger_offset=0.0):
    """Closed-form lower bound Delta_a + L - w - offset on Delta_L (end shape only) [m]."""
    _, w, _ = rise_run(L, h)
    return jnp.maximum(delta_a(L, r, body_below, h) + L - w - trigger_offset, 0.0)


def descent_forward(L, r, body_below, h, trigger_offset=0.0, n_samples=256):
    """III-E: Delta_L keeping the whole descending shift off the upper step at eq. (12) speed.

    Scalar geometry (vmap for batches); t~ = 0 is excluded, its shape is clear whenever
    L <= h <= h_max.
    """
    hc, _ = clamp_riser(L, h)
    t = jnp.linspace(0.0, 1.0, n_samples + 1)[1:]
    ax = descent_axles(L, r, hc, t, 0.0, trigger_offset)
    need = forward_needed(ax, r, jnp.clip(body_below, 0.0, r), hc)
    return jnp.maximum(jnp.max(need / t), 0.0)


def descent_tread_needed(L, r, body_below, h, trigger_offset=0.0):
    """Depth of the lower tread that holds wheel a' to the end of the descent [m].

    a' rides d_c ahead of b', so it ends w + Delta_L + offset past the riser: at least the
    climb's L + Delta_a (eq. 11), more when the mid-shift sets Delta_L.
    """
    _, w, _ = rise_run(L, h)
    return w + descent_forward(L, r, body_below, h, trigger_offset) + trigger_offset
