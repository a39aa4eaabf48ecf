"""Eq. (4) wheel speeds (controller_jax/wheels.py)."""
import jax
import jax.numpy as jnp
import numpy as np

from controller_jax import curve as cv
from controller_jax.wheels import axle_yaw_curvature, wheel_speeds

L_LINK, N, LW = 0.0905, 9, 0.075
ADVANCE = jax.jit(cv.advance)


def arc(kappa_yaw, kappa_pitch=0.0):
    c = cv.straight_curve(L_LINK, N)
    for _ in range(150):
        c = ADVANCE(c, 0.0133, kappa_yaw, kappa_pitch)
    return c


def test_straight_gives_every_wheel_v():
    w = wheel_speeds(arc(0.0), 0.25, LW)
    assert w.shape == (N + 1, 2)
    np.testing.assert_array_equal(w, 0.25)


def test_arc_inner_outer_ratio():
    R, v = 0.4, 0.25
    w = np.asarray(wheel_speeds(arc(1.0 / R), v, LW))
    # Left turn: left wheel inside.
    np.testing.assert_allclose(w[:, 0] / w[:, 1], (R - LW) / (R + LW), rtol=1e-5)
    np.testing.assert_allclose(w[:, 0], (R - LW) / R * v, rtol=1e-5)
    np.testing.assert_allclose(0.5 * (w[:, 0] + w[:, 1]), v, rtol=1e-6)
    w = np.asarray(wheel_speeds(arc(-1.0 / R), v, LW))  # right turn: right wheel inside
    np.testing.assert_allclose(w[:, 1] / w[:, 0], (R - LW) / (R + LW), rtol=1e-5)


def test_huge_radius_no_division():
    w = np.asarray(wheel_speeds(arc(1e-30), 0.25, LW))
    assert np.all(np.isfinite(w))
    np.testing.assert_allclose(w, 0.25, rtol=1e-7)


def test_uses_rolled_yaw_curvature():
    R, v = 0.5, 0.2
    c = arc(1.0 / R)  # a yaw arc rolled by pi/2 becomes a pitch arc: no differential
    np.testing.assert_allclose(wheel_speeds(c, v, LW, jnp.pi / 2), v, rtol=1e-5)
    c = arc(0.0, 1.0 / R)  # a pitch arc rolled by -pi/2 becomes a left yaw arc
    w = np.asarray(wheel_speeds(c, v, LW, -jnp.pi / 2))
    np.testing.assert_allclose(w[:, 0], (1 - LW / R) * v, rtol=1e-5)


def test_axle_curvature_is_module_mean():
    # Rebuilt curve: axle k (k = 1..n-1) sits between yaw spans k and k+1.
    phi = jnp.linspace(-0.6, 0.8, N)
    c = cv.from_joint_angles(phi, jnp.zeros(N - 1), L_LINK)
    k = np.asarray(axle_yaw_curvature(c))
    kap = -np.asarray(phi) / (2 * L_LINK)
    np.testing.assert_allclose(k[1:N], 0.5 * (kap[:-1] + kap[1:]), rtol=1e-5)
    np.testing.assert_allclose(k[0], kap[0], rtol=1e-5)
    np.testing.assert_allclose(k[N], kap[-1], rtol=1e-5)  # tail half-link only
