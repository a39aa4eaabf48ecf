"""Which stairs the shift can climb: Delta_a, eq. (11), the highest riser (paper III-C, Fig. 6).

Body model: each module is its two wheel discs (radius r, on the axles) joined by a body
whose bottom face lies ``e = body_below`` under the axle-to-axle line (0 <= e <= r, else
the belly would drag on a flat tread). Only the bottom faces the stair: pitching a module
up turns its bottom towards the riser.

Derivation of Delta_a (Fig. 6). Before the shift the connecting part is module i inclined
over the nose, rising g = h - L over w = sqrt(L^2 - g^2), on module i+1 standing vertical
(the rear module of the connecting part). Driving forward with this shape, the first
contact with the stair is one of:

* the vertical module's wheels on the riser: Delta = r (Fig. 6(b));
* the nose against module i's bottom face. With the vertical module at Delta behind the
  riser, the nose sits at (Delta, g - r) from axle i; it stays below the bottom face while
  (Delta g - (g - r) w) / L > e, so contact is at Delta_body = (e L + (g - r) w) / g (Fig.
  6(a)). It is a contact with the face only if the face crosses the nose height between
  the axles, s = L (g - r) / g + e w / g in [0, L]; s <= L always holds, s >= 0 fails for
  low risers, where the face passes above the nose. (Axle i's disc reaches the nose at
  Delta <= r at most and wheel a rides at tread height, so neither comes first.)

Delta_a = max(r, Delta_body), the horizontal distance from the contact to the vertical
module. It is not monotonic in h: r for low risers, a hump where the inclined module's
face meets the nose, then falling again as the module steepens.

Eq. (11): wheel b (axle i+2) is L behind the vertical module, so it is on tread j-1 iff
d_{j-1} >= L + Delta_a. Wheel a is w ahead of the vertical module, so it is over tread j iff
w >= Delta_a, i.e. w >= r and w >= e L / r (the latter from Delta_body <= w). Hence the
highest riser (Fig. 6(c)): h_max = L + sqrt(L^2 - max(r, e L / r)^2).
"""
from __future__ import annotations

import jax.numpy as jnp

from controller_jax.shift_geometry import rise_run


def delta_a(L, r, body_below, h):
    """Fig. 6: horizontal distance from the first stair contact to the rear module [m]."""
    e = jnp.clip(body_below, 0.0, r)
    g, w, _ = rise_run(L, h)
    g_safe = jnp.maximum(g, 1e-9 * L)  # g = 0: the face is level with axle i, no contact
    on_face = L * (g - r) + e * w >= 0.0  # the face comes down to the nose ahead of axle i
    body = jnp.where(on_face, (e * L + (g - r) * w) / g_safe, r)
    return jnp.maximum(r, body)


def highest_riser(L, r, body_below):
    """Fig. 6(c): the highest riser whose tread wheel a can still reach [m]."""
    e = jnp.clip(body_below, 0.0, r)
    reach = jnp.maximum(r, e * L / r)
    return L + jnp.sqrt(jnp.maximum(L**2 - reach**2, 0.0))


def sensor_lead(L, r, h, margin):
    """III-D: how far ahead of wheel a its bottom sensor reads "on the tread" [m].

    The sensor rides on module i, inclined by g / w in the waiting shape, and its ray leans
    forward with it: a clearance read within ``margin`` of r lands (r + margin) g / w ahead
    of the axle, so the reading flips while wheel a is still that far short of the nose
    ("the wheel is determined to exist on the tread surface before it actually touches").
    Zero where module i is steep (|cos| < 1/2): a_wheel_on then waits for the riser touch
    of Fig. 6(b) instead of the ray.
    """
    g, w, _ = rise_run(L, h)
    steep = w < 0.5 * L
    return jnp.where(steep, 0.0, (r + margin) * g / jnp.maximum(w, 1e-9 * L))


def climbable(L, r, body_below, h, d_prev):
    """Eq. (11) with the riser range: (ok, margin = d_{j-1} - (L + Delta_a)) [m].

    ``ok`` needs L <= h <= h_max (two-module connecting part whose wheel a reaches tread j)
    and d_{j-1} >= L + Delta_a (wheel b on tread j-1 when the stair is touched).
    """
    margin = d_prev - (L + delta_a(L, r, body_below, h))
    riser_ok = (h >= L) & (h <= highest_riser(L, r, body_below))
    return riser_ok & (margin >= 0.0), margin
