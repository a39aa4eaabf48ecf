"""Connecting-part shift: cam curve and pitch angles (paper III-A, eqs. 6-10; III-E mirror).

Setting (Fig. 5(b)): the connecting part, modules i and i+1 before the shift and i+1,
i+2 after, spans riser j (height ``h``, ``L <= h <= 2L``) between the lower tread j-1 and
the upper tread j. Module k lies between axles k-1 (head end) and k (tail end), pitch joint
k is coaxial with axle k (types.py). The shape before the shift, head to tail:

* module i-1 horizontal on the upper tread, wheel ``a`` = axle i-1 on that tread;
* module i inclined over the nose: rises ``h - L`` over ``w = sqrt(L^2 - (h - L)^2)``;
* module i+1 vertical in front of the riser (its tail axle i+1 on the lower tread);
* module i+2 horizontal on the lower tread, wheel ``b`` = axle i+2 on that tread.

So ``d_c = w + 0 + L`` (eq. 7). After the shift the pattern has moved one module to the
tail (i horizontal, i+1 inclined, i+2 vertical, i+3 horizontal) with a and b unmoved.

Frame of eqs. (6), (8)-(10): origin at wheel a, x towards the tail, y up; module i+3 is
horizontal, so module i+2 points from b to axle i+1 along (-cos psi_{i+2}, sin psi_{i+2})
and (x_a, y_a) L is the vector from a to axle i+1.

Signs versus the paper (checked by forward kinematics in the tests):
* eqs. (6) and (10) already use our sign (types.py, psi > 0: head side pitched up):
  psi_{i+2} = +pi/2 at the end is the climbing bend at the foot of the riser. No flip.
* eqs. (8)-(9) as printed, x_a = -(sin + sin), y_a = cos + cos, measure the links from the
  vertical; eq. (10) inverts the form x_a = cos psi_{i-1} + cos(psi_{i-1} + psi_i),
  y_a = sin psi_{i-1} + sin(psi_{i-1} + psi_i) (links from the horizontal module i-1),
  which is the one that is geometrically right here. We use that one.
* eq. (10) prints psi_{i+1} = -psi_{i-2} - psi_{i-1} - psi_i. We use
  psi_{i+1} = -psi_{i+2} - psi_{i-1} - psi_i: module i+3 (lower tread) must stay parallel to
  module i-1 (upper tread). psi_{i-2} = 0 in the shift (modules i-2, i-1 both lie on the
  upper tread) and the printed form would stand module i+3 up at t' = 1.
"""
from __future__ import annotations

import jax.numpy as jnp


def cam(t_tilde):
    """Fifth-order cam t' = 6 t~^5 - 15 t~^4 + 10 t~^3 (eq. 10), t~ clipped to [0, 1]."""
    t = jnp.clip(t_tilde, 0.0, 1.0)
    return t**3 * (10.0 + t * (-15.0 + 6.0 * t))


def cam_rate(t_tilde):
    """dt'/dt~ = 30 t~^2 (1 - t~)^2; zero outside [0, 1] like the clipped cam."""
    t = jnp.clip(t_tilde, 0.0, 1.0)
    return 30.0 * (t * (1.0 - t)) ** 2


def cam_accel(t_tilde):
    """d^2 t'/dt~^2 = 60 t~ (1 - t~) (1 - 2 t~); zero outside [0, 1]."""
    t = jnp.clip(t_tilde, 0.0, 1.0)
    return 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t)


def clamp_riser(L, h):
    """h clipped to the two-module range [L, 2L] and whether it was inside."""
    valid = (h >= L) & (h <= 2.0 * L)
    return jnp.clip(h, L, 2.0 * L), valid


def rise_run(L, h):
    """(g, w, valid): the inclined module rises g = h - L over w = sqrt(L^2 - g^2).

    Outside L <= h <= 2L the two-module connecting part cannot span the riser; h is then
    clamped to the range and ``valid`` is False.
    """
    hc, valid = clamp_riser(L, h)
    # L^2 - g^2 = (2L - h) h: no cancellation at h = 2L, where dw/dh is infinite.
    return hc - L, jnp.sqrt(jnp.maximum((2.0 * L - hc) * hc, 0.0)), valid


def d_c(L, h):
    """Eq. (7): horizontal distance of wheels a, b, d_c = L + sqrt(L^2 - (h - L)^2), valid."""
    _, w, valid = rise_run(L, h)
    return L + w, valid


def shift_up_angles(L, h, t_tilde):
    """Eqs. (6)-(10): (..., 4) pitch angles [psi_{i-1}, psi_i, psi_{i+1}, psi_{i+2}].

    Head-to-tail order as in types.py: paper joint i-1 is ``psi[..., i - 2]`` of a robot's
    pitch array, so the result fills ``psi[i - 2 : i + 2]``. h outside [L, 2L] is clamped.
    """
    dc, _ = d_c(L, h)
    hc, _ = clamp_riser(L, h)
    psi_ip2 = 0.5 * jnp.pi * cam(t_tilde)
    x_a = (dc - L * jnp.cos(psi_ip2)) / L  # eq. (6)
    y_a = (L * jnp.sin(psi_ip2) - hc) / L
    rho2 = x_a**2 + y_a**2
    # Clip: rho = 2 exactly (stretched chain) at h = 2L, t~ = 0 and h = L, t~ = 1.
    psi_i = -jnp.arccos(jnp.clip(0.5 * (rho2 - 2.0), -1.0, 1.0))
    psi_im1 = jnp.arctan2(y_a, x_a) + jnp.arccos(jnp.clip(0.5 * jnp.sqrt(rho2), -1.0, 1.0))
    psi_ip1 = -psi_ip2 - psi_im1 - psi_i
    return jnp.stack(jnp.broadcast_arrays(psi_im1, psi_i, psi_ip1, psi_ip2), axis=-1)


def shift_down_angles(L, h, t_tilde):
    """III-E: (..., 4) [psi_{i-1}, psi_i, psi_{i+1}, psi_{i+2}] of the descending shift.

    The climb mirrored in x with head and tail swapped, played backwards: mirroring and
    swapping keep every relative pitch angle (both flip the sign), reverse the joint order,
    and turn a head-to-tail shift into a tail-to-head one, hence t~ -> 1 - t~. The
    connecting part goes from modules i, i+1 (i vertical at the riser, i+1 inclined up to
    the upper tread behind) to i+1, i+2; wheels a' = axle i-1 (lower tread, ahead) and
    b' = axle i+2 (upper tread) keep their distance d_c.
    """
    return shift_up_angles(L, h, 1.0 - jnp.asarray(t_tilde))[..., ::-1]


def sagittal_fk(L, psi, theta_tail=0.0, tail_xz=(0.0, 0.0)):
    """Axle positions (..., m + 2, 2), head to tail, of a planar chain of m + 1 modules.

    ``psi`` (..., m) are the relative pitch angles head to tail (types.py sign), ``L`` the
    axle-to-axle length, ``theta_tail`` the head-ward pitch of the tail module from +x
    (x forward, z up) and ``tail_xz`` its tail axle.
    """
    psi = jnp.asarray(psi)
    theta_tail = jnp.asarray(theta_tail, psi.dtype)[..., None]
    # Module k's head-ward pitch: tail pitch plus every joint between it and the tail.
    rev_cum = jnp.cumsum(psi[..., ::-1], axis=-1)[..., ::-1]
    theta = jnp.concatenate([rev_cum, jnp.zeros_like(psi[..., :1])], axis=-1) + theta_tail
    L = jnp.asarray(L, psi.dtype)[..., None, None]
    step = L * jnp.stack([jnp.cos(theta), jnp.sin(theta)], axis=-1)
    # Axle k is the tail axle plus the modules from k to the tail.
    from_tail = jnp.cumsum(step[..., ::-1, :], axis=-2)[..., ::-1, :]
    from_tail = jnp.concatenate([from_tail, jnp.zeros_like(step[..., :1, :])], axis=-2)
    return from_tail + jnp.asarray(tail_xz, psi.dtype)[..., None, :]


def shift_chain(L, angles, b_xz=(0.0, 0.0)):
    """Axles i-3 .. i+3 (..., 7, 2) of a shift shape, row k = axle i-3+k: a = row 2, b = row 5.

    ``angles`` (..., 4) from shift_up_angles / shift_down_angles; modules i-2 and i+3 are
    horizontal (psi_{i-2} = 0) and wheel b (descent: b') sits at ``b_xz`` (x forward, z up).
    """
    angles = jnp.asarray(angles)
    psi = jnp.concatenate([jnp.zeros_like(angles[..., :1]), angles], axis=-1)
    L = jnp.asarray(L, angles.dtype)
    tail = jnp.asarray(b_xz, angles.dtype) - jnp.stack([L, jnp.zeros_like(L)], axis=-1)
    return sagittal_fk(L, psi, 0.0, tail)


def shift_velocity(Delta_L, t_psi):
    """Eq. (12): forward speed v = Delta_L / t_psi during a shift of duration t_psi."""
    return Delta_L / t_psi
