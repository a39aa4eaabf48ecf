"""Joint limit avoidance during the shift (paper Appendix A, Fig. 10).

Pitch joint k (generic index; the paper's "i") asks for psi_kd beyond the limit. It is held
at the limit, which tilts module k (its head-side module) forward by alpha = psi_kd - psi_k
about axle k. Then psi_{k-1} is recomputed so that wheel k-2 keeps its height (it stays on
its tread) and psi_{k-2} so that module k-2 and everything ahead keep their pitch: the head
part moves forward by ``dx`` instead. Modules k+1 and behind do not move.

In the nominal up-shift (shift_up_angles, L <= h <= 2L) the extremes are psi_i = -103.7 deg
(h = L) and psi_{i+1} = +103.7 deg (h = 2L), inside T2 Snake-3's 113 deg; a lower limit,
or a modified shape, brings this into play.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from controller_jax.pytree import pytree_dataclass


def _wrap(angle):
    return jnp.arctan2(jnp.sin(angle), jnp.cos(angle))


@pytree_dataclass
class LimitedPitch:
    """Pitch angles after limit avoidance."""

    psi: jax.Array  # (..., 3) [psi_{k-2}, psi_{k-1}, psi_k], head to tail [rad]
    alpha: jax.Array  # forward tilt of module k, psi_kd - psi_k [rad]
    dx: jax.Array  # forward displacement of wheel k-2 and the part ahead of it [m]
    exact: jax.Array  # bool: wheel k-2 kept its height with every angle inside the limit


def avoid_joint_limit(L, psi_d, theta_tail, psi_L):
    """Appendix A: hold joint k at +-psi_L, keep wheel k-2's height and module k-2's pitch.

    ``psi_d`` (..., 3) are the desired [psi_{k-2}, psi_{k-1}, psi_kd] (types.py sign),
    ``theta_tail`` the head-ward pitch of module k+1 above the horizontal, ``L`` the module
    length. The result never exceeds +-psi_L; when the height cannot be kept (a target
    beyond reach or a neighbour pushed past the limit) angles are clipped, ``exact`` False.
    """
    psi_d = jnp.asarray(psi_d)
    # Head-ward pitch of modules k, k-1, k-2 as desired.
    th_k_d = theta_tail + psi_d[..., 2]
    th_km1_d = th_k_d + psi_d[..., 1]
    th_km2 = th_km1_d + psi_d[..., 0]
    psi_k = jnp.clip(psi_d[..., 2], -psi_L, psi_L)
    alpha = psi_d[..., 2] - psi_k
    th_k = th_k_d - alpha
    # Height of wheel k-2 above axle k: L sin th_k + L sin th_km1, kept as desired.
    s = jnp.sin(th_km1_d) + jnp.sin(th_k_d) - jnp.sin(th_k)
    reach = jnp.abs(s) <= 1.0
    # Same branch as desired: module k-1 keeps pointing forward (or back) as asked.
    asin = jnp.arcsin(jnp.clip(s, -1.0, 1.0))
    th_km1 = jnp.where(jnp.cos(th_km1_d) >= 0.0, asin, jnp.pi - asin)
    psi_km1 = _wrap(th_km1 - th_k)
    psi_km2 = _wrap(th_km2 - th_km1)
    inside = (jnp.abs(psi_km1) <= psi_L) & (jnp.abs(psi_km2) <= psi_L)
    psi = jnp.stack(jnp.broadcast_arrays(psi_km2, psi_km1, psi_k), axis=-1)
    clamped = alpha != 0.0
    # Joint k inside the limit: psi_d as it is (bit for bit when all three are inside).
    psi = jnp.clip(jnp.where(clamped[..., None], psi, psi_d), -psi_L, psi_L)
    dx = jnp.where(
        clamped, L * (jnp.cos(th_k) + jnp.cos(th_km1) - jnp.cos(th_k_d) - jnp.cos(th_km1_d)), 0.0
    )
    exact = jnp.where(clamped, reach & inside, jnp.all(jnp.abs(psi_d) <= psi_L, axis=-1))
    return LimitedPitch(psi=psi, alpha=alpha, dx=dx, exact=exact)


def limit_shift_angles(L, angles, psi_L):
    """Appendix A applied to a shift: (..., 5) [psi_{i-2}, ..., psi_{i+2}], all within +-psi_L.

    ``angles`` (..., 4) from shift_up_angles (module i+3 horizontal). Joint i+1 first
    (keeps wheel a = axle i-1 on tread j), then joint i (keeps wheel i-2). Returns the
    angles and whether both corrections were exact.
    """
    angles = jnp.asarray(angles)
    psi = jnp.concatenate([jnp.zeros_like(angles[..., :1]), angles], axis=-1)
    exact = jnp.ones(psi.shape[:-1], bool)
    for k in (3, 2):  # column of joint i+1, then of joint i
        theta_tail = jnp.sum(psi[..., k + 1 :], axis=-1)  # module k+1's pitch, i+3 level
        part = psi[..., k - 2 : k + 1]
        out = avoid_joint_limit(L, part, theta_tail, psi_L)
        # Joint k inside: pass the neighbours on unclipped, the next joint may need them.
        clamped = out.alpha != 0.0
        part = jnp.where(clamped[..., None], out.psi, part)
        psi = jnp.concatenate([psi[..., : k - 2], part, psi[..., k + 1 :]], axis=-1)
        exact = exact & (out.exact | ~clamped)
    exact = exact & jnp.all(jnp.abs(psi) <= psi_L, axis=-1)  # psi_{i+2} if psi_L < 90 deg
    return jnp.clip(psi, -psi_L, psi_L), exact
