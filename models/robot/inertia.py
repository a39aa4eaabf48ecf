"""Mass properties of a link: a box of structure plus point-like servos (parallel-axis sums)."""
from __future__ import annotations

import numpy as np


def box_inertia(mass: float, size: np.ndarray) -> np.ndarray:
    """Principal moments of a solid box of full edge lengths `size` about its centre."""
    x, y, z = size
    return mass / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])


def combine(parts: list[tuple[float, np.ndarray, np.ndarray]]) -> tuple[float, np.ndarray, np.ndarray]:
    """Total (mass, centre of mass, diagonal inertia about the centre) of parts.

    Each part is (mass, position, diagonal inertia about its own centre), all axis-aligned,
    so the off-diagonal terms of the parallel-axis shift vanish only when the parts lie on
    a common axis; the links' parts lie on the link's x axis and y = 0, which keeps the
    sum diagonal.
    """
    mass = sum(m for m, _, _ in parts)
    com = sum(m * p for m, p, _ in parts) / mass
    inertia = np.zeros(3)
    for m, p, i in parts:
        d = p - com
        inertia += i + m * (np.dot(d, d) - d * d)
    return mass, com, inertia
