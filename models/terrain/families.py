"""Terrain families of the paper's experiments (Tables II-III, Figs. 8-9) and a few more.

Each family returns a `Terrain`; its continuous parameters are what a study sweeps, its
integer parameters (steps, cells, facets) fix the model topology.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from models.errors import require, require_positive
from models.terrain.base import BIG, WALL, Box, Terrain

FLOOR_BACK = -6.0  # floor extends this far behind x = 0, under any start pose
THICK = 0.1  # terrain boxes are thick so a fast wheel cannot tunnel through them
SLAB = 0.04  # open-riser treads and overhanging slabs


def _floor(x_end: float, x_start: float = FLOOR_BACK, z_top: float = 0.0) -> Box:
    return Box.span((x_start, x_end), (-3.0, 3.0), (z_top - THICK, z_top))


def _goal_x(x_min: float, x_max: float, z_min: float, z_max: float,
            y: float = BIG) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    return (x_min, -y, z_min), (x_max, y, z_max)


def flat(distance: float = 3.0) -> Terrain:
    require_positive(distance, "distance")
    lo, hi = _goal_x(distance, BIG, -0.02, 0.15)
    return Terrain("flat", {"distance": distance}, (_floor(distance + 6.0),), (0.0, 0.0), 0.0,
                   0.0, lo, hi, -0.5, ((FLOOR_BACK, 0.0), (distance, 0.0)))


def stairs(rises: tuple[float, ...] = (0.25, 0.25, 0.22), treads: tuple[float, ...] = (0.30, 0.27),
           direction: str = "up", open_risers: bool = False, width: float = 1.2,
           side_walls: bool = False, landing: float = 2.5, start_gap: float = 0.4) -> Terrain:
    """A staircase: rise h_j of riser j, tread d_j between riser j and j+1 (Fig. 1(b)).

    `direction="down"` is the same staircase entered from its top landing.
    """
    rises, treads = tuple(float(h) for h in rises), tuple(float(d) for d in treads)
    require(len(rises) >= 1, "rises", "needs at least one riser")
    require(len(treads) == len(rises) - 1, "treads",
            f"needs one tread between each pair of risers: {len(rises) - 1}, got {len(treads)}")
    for j, h in enumerate(rises):
        require_positive(h, f"rises[{j}]")
    for j, d in enumerate(treads):
        require_positive(d, f"treads[{j}]")
    require(direction in ("up", "down"), "direction", f"'up' or 'down', got {direction!r}")
    for name, value in (("width", width), ("landing", landing), ("start_gap", start_gap)):
        require_positive(value, name)
    edges = np.concatenate([[0.0], np.cumsum(treads)])  # x of riser j
    tops = np.cumsum(rises)  # height of tread j
    run = edges[-1] + landing
    boxes = [_floor(run + 6.0)]
    for j, (x0, z) in enumerate(zip(edges, tops)):
        x1 = edges[j + 1] if j + 1 < len(edges) else run
        z0 = z - SLAB if open_risers else -THICK
        boxes.append(Box.span((x0, x1), (-width / 2, width / 2), (z0, z)))
    if side_walls:
        for sign in (1.0, -1.0):
            y0 = sign * width / 2
            boxes.append(Box.span((FLOOR_BACK, run), tuple(sorted((y0, y0 + sign * 0.05))),
                                  (-THICK, tops[-1] + 0.6), kind=WALL))
    params = dict(rises=rises, treads=treads, direction=direction, open_risers=open_risers,
                  width=width, side_walls=side_walls, landing=landing, start_gap=start_gap)
    top, half_w = float(tops[-1]), width / 2
    if direction == "up":
        lo, hi = (edges[-1] + 0.02, -half_w, top), (run, half_w, top + 0.15)
        return Terrain("stairs", params, tuple(boxes), (-start_gap, 0.0), 0.0, 0.0, lo, hi,
                       -0.2, ((FLOOR_BACK, 0.0), (run, 0.0)), treads)
    # Down: mirror x about the middle so the landing is behind x = 0 and the floor ahead.
    mirrored = tuple(Box((-(b.center[0] - run),) + b.center[1:], b.half_size, b.quat, b.kind)
                     for b in boxes)
    bottom = edges[-1] + 0.02
    lo, hi = (landing + bottom, -BIG, -0.05), (BIG, BIG, 0.15)
    return Terrain("stairs", params, mirrored, (landing - start_gap, 0.0), top, 0.0, lo, hi,
                   -0.2, ((0.0, 0.0), (landing + edges[-1] + 2.5, 0.0)), treads,
                   clear_length=landing)


def step(height: float = 0.5, riser: bool = True, top_length: float = 2.5,
         setback: float = 0.6, start_gap: float = 0.4) -> Terrain:
    """One step. Without a riser the step is a thin slab overhanging its support by
    `setback`, so no vertical face is within the wheels' reach below the top."""
    for name, value in (("height", height), ("top_length", top_length), ("start_gap", start_gap)):
        require_positive(value, name)
    boxes = [_floor(top_length + 6.0)]
    if riser:
        boxes.append(Box.span((0.0, top_length), (-1.0, 1.0), (-THICK, height)))
    else:
        require_positive(setback, "setback")
        require(height > SLAB, "height", f"an overhanging slab needs height > {SLAB} m")
        require(setback < top_length, "setback", "must be shorter than top_length")
        boxes.append(Box.span((0.0, top_length), (-1.0, 1.0), (height - SLAB, height)))
        boxes.append(Box.span((setback, top_length), (-1.0, 1.0), (-THICK, height - SLAB)))
    lo, hi = (0.02, -BIG, height), (top_length, BIG, height + 0.15)
    return Terrain("step", dict(height=height, riser=riser, top_length=top_length,
                                setback=setback, start_gap=start_gap), tuple(boxes),
                   (-start_gap, 0.0), 0.0, 0.0, lo, hi, -0.2,
                   ((FLOOR_BACK, 0.0), (top_length, 0.0)), (top_length,))


def trench(width: float = 0.5, depth: float = 1.0, landing: float = 2.5,
           start_gap: float = 0.3) -> Terrain:
    for name, value in (("width", width), ("depth", depth), ("landing", landing)):
        require_positive(value, name)
    boxes = (_floor(0.0), _floor(width + landing, x_start=width),
             _floor(width + landing, x_start=0.0, z_top=-depth))
    lo, hi = _goal_x(width + 0.02, width + landing, -0.02, 0.15)
    return Terrain("trench", dict(width=width, depth=depth, landing=landing,
                                  start_gap=start_gap), boxes, (-start_gap, 0.0), 0.0, 0.0,
                   lo, hi, -min(0.15, depth / 2), ((FLOOR_BACK, 0.0), (width + landing, 0.0)))


def l_corridor(width: float = 0.25, leg1: float = 2.6, leg2: float = 2.2,
               wall_height: float = 0.3, start_gap: float = 0.5) -> Terrain:
    """An L-shaped corridor of inner width `width`: along +x, then a left turn along +y."""
    for name, value in (("width", width), ("leg1", leg1), ("leg2", leg2),
                        ("wall_height", wall_height)):
        require_positive(value, name)
    w, t, zr = width / 2, 0.05, (-THICK, wall_height)
    boxes = (
        Box.span((-leg1 - 4.0, 4.0), (-4.0, leg2 + 1.0), (-THICK, 0.0)),
        Box.span((-leg1, w + t), (-w - t, -w), zr, WALL),  # right wall of leg 1
        Box.span((-leg1, -w), (w, w + t), zr, WALL),  # left (inner) wall of leg 1
        Box.span((w, w + t), (-w, leg2), zr, WALL),  # outer wall of leg 2
        Box.span((-w - t, -w), (w, leg2), zr, WALL),  # inner wall of leg 2
    )
    lo, hi = (-w, w + 0.05, -BIG), (w, leg2, BIG)
    return Terrain("l_corridor", dict(width=width, leg1=leg1, leg2=leg2,
                                      wall_height=wall_height, start_gap=start_gap), boxes,
                   (-w - start_gap, 0.0), 0.0, 0.0, lo, hi, -0.5,
                   ((-leg1, 0.0), (0.0, 0.0), (0.0, leg2)), clear_length=leg1 - w - start_gap)


def box_obstacle(height: float = 0.24, length: float = 0.45, width: float = 0.35,
                 start_gap: float = 0.4) -> Terrain:
    """A box on the floor, as the 0.24 m toolbox of Fig. 8(b)."""
    for name, value in (("height", height), ("length", length), ("width", width)):
        require_positive(value, name)
    boxes = (_floor(length + 8.0),
             Box.span((0.0, length), (-width / 2, width / 2), (0.0, height)))
    lo, hi = _goal_x(length + 0.1, BIG, -0.02, 0.15)
    return Terrain("box", dict(height=height, length=length, width=width, start_gap=start_gap),
                   boxes, (-start_gap, 0.0), 0.0, 0.0, lo, hi, -0.2,
                   ((FLOOR_BACK, 0.0), (length + 2.0, 0.0)))


def pipe(inner_diameter: float = 0.194, floor_to_inner_wall: float = 0.180,
         length: float = 2.2, facets: int = 16, start_gap: float = 0.4) -> Terrain:
    """A horizontal pipe (Fig. 9(e)) along +x, its inner wall as `facets` flat boxes."""
    for name, value in (("inner_diameter", inner_diameter),
                        ("floor_to_inner_wall", floor_to_inner_wall), ("length", length)):
        require_positive(value, name)
    require(isinstance(facets, int) and facets >= 6, "facets", "needs an integer >= 6")
    radius = inner_diameter / 2
    axis_z = floor_to_inner_wall + radius
    apothem = radius  # facets are tangent to the inner circle
    half_chord = radius * math.tan(math.pi / facets) * 1.05  # a little overlap at the seams
    boxes = [_floor(length + 6.0)]
    for k in range(facets):
        a = 2 * math.pi * k / facets  # a = 0: the bottom facet
        normal = np.array([0.0, math.sin(a), -math.cos(a)])  # outwards from the axis
        center = np.array([length / 2, 0.0, axis_z]) + normal * (apothem + 0.005)
        quat = (math.cos(a / 2), math.sin(a / 2), 0.0, 0.0)
        boxes.append(Box(tuple(center), (length / 2, half_chord, 0.005), quat))
    lo, hi = (0.02, -radius, floor_to_inner_wall), (length, radius, axis_z + radius)
    return Terrain("pipe", dict(inner_diameter=inner_diameter,
                                floor_to_inner_wall=floor_to_inner_wall, length=length,
                                facets=facets, start_gap=start_gap), tuple(boxes),
                   (-start_gap, 0.0), 0.0, 0.0, lo, hi, -0.2,
                   ((FLOOR_BACK, 0.0), (length, 0.0)))


def crossing_ramps(angle: float = math.radians(15.0), cell: float = 1.2, cells: int = 3,
                   start_gap: float = 0.4) -> Terrain:
    """Crossing ramps (ASTM response-robot test): cells of two ramps meeting in a ridge,
    the ridge across the path in even cells and along it in odd ones."""
    require(0.0 < angle < math.radians(45.0), "angle", "must lie in (0, 45) deg")
    require_positive(cell, "cell")
    require(isinstance(cells, int) and cells >= 1, "cells", "needs an integer >= 1")
    half, t = cell / 2, 0.05
    ridge = half * math.tan(angle)
    quarter_turn = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])
    boxes = [_floor(cells * cell + 6.0)]
    for c in range(cells):
        for sign in (1.0, -1.0):  # the rising ramp, then the falling one
            # In the cell's frame (origin at its centre, ridge along y), the ramp's top runs
            # from the cell edge at height 0 up to the ridge at height half * tan(angle).
            normal = np.array([-sign * math.sin(angle), 0.0, math.cos(angle)])
            local = np.array([-sign * half / 2, 0.0, ridge / 2]) - normal * t
            quat = np.array([math.cos(sign * angle / 2), 0.0, -math.sin(sign * angle / 2), 0.0])
            if c % 2 == 1:  # ridge along the path: turn the cell a quarter about z
                local = np.array([-local[1], local[0], local[2]])
                quat = _quat_mul(quarter_turn, quat)
            size = (half / (2 * math.cos(angle)) + 0.01, half, t)
            center = (c * cell + half + local[0], local[1], local[2])
            boxes.append(Box(center, size, tuple(quat)))
    lo, hi = _goal_x(cells * cell + 0.1, BIG, -0.02, 0.2)
    return Terrain("crossing_ramps", dict(angle=angle, cell=cell, cells=cells,
                                          start_gap=start_gap), tuple(boxes),
                   (-start_gap, 0.0), 0.0, 0.0, lo, hi, -0.5,
                   ((FLOOR_BACK, 0.0), (cells * cell + 2.0, 0.0)))


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


FAMILIES: dict[str, Callable[..., Terrain]] = {
    "flat": flat, "stairs": stairs, "step": step, "trench": trench, "l_corridor": l_corridor,
    "box": box_obstacle, "pipe": pipe, "crossing_ramps": crossing_ramps,
}


def build_terrain(family: str, **params: object) -> Terrain:
    require(family in FAMILIES, "family", f"unknown terrain family {family!r}; "
            f"known: {', '.join(sorted(FAMILIES))}")
    return FAMILIES[family](**params)
