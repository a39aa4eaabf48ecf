"""The bottom distance sensors: rays from under each axle against the terrain's boxes.

The sensors at the bottom of the body (section IV-A, Fig. 7(c)) read the distance to the
tread; thresholded, it says whether that axle's wheels touch it ("the contact between
each pair of wheels and the stair tread surface is detected by comparing the distance
information ... with the threshold value", III-D). A reading is the mean of two parallel
rays at the outer faces of the axle's two wheels: on ground that is plane across the
section (treads, risers, tilted or not) it is the reading of one ray between them; on a
wall that curves up to the wheels (a pipe, Fig. 9(e)) it is the ground where the wheels
meet it, not the lowest line between them. The rays are cast against the terrain alone,
analytically (slab test on oriented boxes), so the same function serves NumPy and JAX and
every backend reads identical values.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from controller_jax.pytree import pytree_dataclass
from models.terrain.base import Terrain

NO_HIT = -1.0
_FAR = 1.0e6


@pytree_dataclass
class BoxArrays:
    center: np.ndarray  # (B, 3)
    half: np.ndarray  # (B, 3)
    rot: np.ndarray  # (B, 3, 3): box frame to world

    @staticmethod
    def from_terrain(terrain: Terrain) -> "BoxArrays":
        rot = np.stack([_quat_to_mat(np.asarray(b.quat, dtype=float)) for b in terrain.boxes])
        return BoxArrays(np.array([b.center for b in terrain.boxes], dtype=float),
                         np.array([b.half_size for b in terrain.boxes], dtype=float), rot)


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def ray_boxes(origin: Any, direction: Any, boxes: BoxArrays, xp: Any = np) -> Any:
    """Distance along unit `direction` (..., 3) from `origin` (..., 3) to the nearest box,
    or NO_HIT. An origin inside a box reads 0."""
    rel = origin[..., None, :] - xp.asarray(boxes.center)  # (..., B, 3)
    rot = xp.asarray(boxes.rot)
    o = xp.einsum("bji,...bj->...bi", rot, rel)  # into each box's frame
    v = xp.einsum("bji,...j->...bi", rot, direction)
    half = xp.asarray(boxes.half)
    small = xp.abs(v) < 1e-12
    inv = 1.0 / xp.where(small, 1.0, v)
    t1 = xp.where(small, -_FAR, (-half - o) * inv)
    t2 = xp.where(small, _FAR, (half - o) * inv)
    inside_slab = xp.abs(o) <= half
    lo = xp.where(small & ~inside_slab, _FAR, xp.minimum(t1, t2))
    hi = xp.where(small & ~inside_slab, -_FAR, xp.maximum(t1, t2))
    t_near, t_far = xp.max(lo, axis=-1), xp.min(hi, axis=-1)
    hit = (t_far >= xp.maximum(t_near, 0.0))
    dist = xp.where(hit, xp.maximum(t_near, 0.0), _FAR)
    best = xp.min(dist, axis=-1)
    return xp.where(best < _FAR, best, NO_HIT)


def bottom_range(site_pos: Any, site_mat: Any, boxes: BoxArrays, lateral: Any, xp: Any = np) -> Any:
    """Readings of the sensors at `site_pos` (..., k, 3) looking along their site z axis
    (`site_mat` (..., k, 3, 3) or flattened (..., k, 9)): the mean of the rays from
    `lateral` either side along the site's y axis (the wheels' outer faces), the one that
    hit where the other saw nothing."""
    mat = xp.reshape(site_mat, site_mat.shape[:-1] + (3, 3)) if site_mat.shape[-1] == 9 else site_mat
    side = xp.asarray(lateral)[..., None, None] * mat[..., :, 1]
    a = ray_boxes(site_pos + side, mat[..., :, 2], boxes, xp)
    b = ray_boxes(site_pos - side, mat[..., :, 2], boxes, xp)
    both = 0.5 * (a + b)
    return xp.where(a < 0.0, b, xp.where(b < 0.0, a, both))
