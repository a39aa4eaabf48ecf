"""Clearance between a sagittal robot shape and one stair step, by sampling (checks Fig. 5, 6).

The step is solid below z = 0 (lower tread) and, on the riser's upper side, below z = h:
``up_dir = +1`` puts the upper tread at x >= x_riser (climbing towards +x), ``-1`` at
x <= x_riser (descending towards +x). The robot is the body model of shift_stairs.py:
wheel discs of radius r on the axles plus each module's bottom face, ``body_below`` under
the axle-to-axle line. This is a brute-force check, independent of the closed forms.
"""
from __future__ import annotations

import jax.numpy as jnp


def step_sdf(p, x_riser, h, up_dir=1.0):
    """Signed distance (negative inside) from points (..., 2) to the step."""
    x, z = p[..., 0], p[..., 1]
    # Box SDF of the quadrant {up_dir (x - x_riser) >= 0, z <= h}.
    dx = -up_dir * (x - x_riser)
    dz = z - h
    outside = jnp.hypot(jnp.maximum(dx, 0.0), jnp.maximum(dz, 0.0))
    block = outside + jnp.minimum(jnp.maximum(dx, dz), 0.0)
    return jnp.minimum(z, block)


def step_clearance(axles, r, body_below, x_riser, h, up_dir=1.0, n_samples=65):
    """Smallest clearance [m] of wheels and bottom faces to the step; < 0 means overlap.

    ``axles`` (..., k, 2) head to tail in the stair frame (x forward, z up, lower tread at 0).
    """
    wheels = step_sdf(axles, x_riser, h, up_dir) - r
    head, tail = axles[..., :-1, :], axles[..., 1:, :]
    u = head - tail
    u = u / jnp.linalg.norm(u, axis=-1, keepdims=True)
    n = jnp.stack([u[..., 1], -u[..., 0]], axis=-1)  # the bottom side of a head-ward module
    # Samples along each face, plus the face point nearest the nose (the step's only corner).
    nose = jnp.stack(jnp.broadcast_arrays(jnp.asarray(x_riser, axles.dtype), h), axis=-1)
    foot = jnp.sum((nose[..., None, :] - tail - body_below * n) * u, axis=-1)
    foot = jnp.clip(foot / jnp.linalg.norm(head - tail, axis=-1), 0.0, 1.0)
    s = jnp.broadcast_to(jnp.linspace(0.0, 1.0, n_samples), foot.shape + (n_samples,))
    s = jnp.concatenate([s, foot[..., None]], axis=-1)[..., None]
    faces = tail[..., None, :] + s * (head - tail)[..., None, :] + body_below * n[..., None, :]
    face_gap = step_sdf(faces, x_riser, h, up_dir)
    return jnp.minimum(wheels.min(axis=-1), face_gap.min(axis=(-1, -2)))
