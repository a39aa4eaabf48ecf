"""What every terrain is: static boxes, a start pose, a goal region and a fall height.

A terrain family is a function of a few continuous parameters and a fixed shape (the
number of steps, ramps, facets), so instances of one family share one model topology and
can be batched by changing geom sizes and positions.

The robot drives along +x. Success: every axle centre lies inside the goal box (for
stairs, the tail has passed the top edge and all wheels are on the top tread). Fell: an
axle centre dropped below `fall_z`. Progress: the tail axle's distance along `path`
from its start, over the distance it needs to reach the goal.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

GROUND = 1  # conaffinity bit: treads, risers, floors, ramps (meets wheels and link capsules)
WALL = 2  # conaffinity bit: side walls (meet the links' full-width envelopes only)
BIG = 1.0e3


@dataclasses.dataclass(frozen=True)
class Box:
    """A static box: centre, half sizes, orientation (wxyz) and collision class."""

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    kind: int = GROUND

    @staticmethod
    def span(x: tuple[float, float], y: tuple[float, float], z: tuple[float, float],
             kind: int = GROUND) -> "Box":
        """An axis-aligned box from its [min, max] extents on each axis."""
        lo = np.array([x[0], y[0], z[0]])
        hi = np.array([x[1], y[1], z[1]])
        return Box(tuple((lo + hi) / 2), tuple((hi - lo) / 2), kind=kind)


@dataclasses.dataclass(frozen=True)
class Terrain:
    family: str
    params: dict[str, Any]
    boxes: tuple[Box, ...]
    start_xy: tuple[float, float]  # head axle, before the robot is lowered onto the ground
    start_ground_z: float  # ground height under the robot at the start
    start_heading: float  # [rad] about z; the body trails behind the head along -heading
    goal_lo: tuple[float, float, float]
    goal_hi: tuple[float, float, float]
    fall_z: float
    path: tuple[tuple[float, float], ...]  # polyline the robot follows, from behind its tail
    treads: tuple[float, ...] = ()  # tread depths the robot must stand on (placement checks)
    clear_length: float = 0.0  # flat run behind the start the robot's body needs

    @property
    def ground_boxes(self) -> tuple[Box, ...]:
        return tuple(b for b in self.boxes if b.kind == GROUND)


def success(terrain: Terrain, axle_pos: np.ndarray, xp: Any = np) -> Any:
    """All axle centres inside the goal box. axle_pos: (..., n_axles, 3)."""
    lo, hi = xp.asarray(terrain.goal_lo), xp.asarray(terrain.goal_hi)
    inside = (axle_pos >= lo) & (axle_pos <= hi)
    return xp.all(inside, axis=(-2, -1))


def fell(terrain: Terrain, axle_pos: np.ndarray, xp: Any = np) -> Any:
    return xp.any(axle_pos[..., 2] < terrain.fall_z, axis=-1)


def path_distance(path: tuple[tuple[float, float], ...], xy: np.ndarray, xp: Any = np) -> Any:
    """Arc length along the polyline of the closest point to xy (..., 2)."""
    pts = np.asarray(path, dtype=float)
    a, b = pts[:-1], pts[1:]
    seg = b - a
    seg_len = np.linalg.norm(seg, axis=1)
    start = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
    rel = xy[..., None, :] - xp.asarray(a)
    t = xp.clip(xp.sum(rel * xp.asarray(seg), axis=-1) / xp.asarray(seg_len ** 2), 0.0, 1.0)
    closest = xp.asarray(a) + t[..., None] * xp.asarray(seg)
    dist = xp.linalg.norm(xy[..., None, :] - closest, axis=-1)
    best = xp.argmin(dist, axis=-1)
    along = xp.asarray(start) + t * xp.asarray(seg_len)
    return xp.take_along_axis(along, best[..., None], axis=-1)[..., 0]
