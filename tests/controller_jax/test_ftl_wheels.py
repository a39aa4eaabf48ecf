"""Eq. (4) wheel speeds (controller_jax/wheels.py)."""
import jax
import jax.numpy as jnp
import numpy as np

from controller_jax import curve as cv
from controller_jax.wheels import speed_limit, wheel_speeds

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


def _body_headings(c):
    """World heading of the rigid part carrying each axle k = 0..n-1, relative to the tail
    body: eq. (2)'s yaw joints k+1..n lie between axle k and the tail."""
    phi, _ = cv.joint_angles(c)
    return -np.cumsum(np.asarray(phi)[::-1])[::-1]


def test_axle_differential_is_the_yaw_rate_of_its_module():
    """Eq. (4) asks wheel j for (1 - kappa_y l_wj) v, so (v_R - v_L) / (2 l_w) is the yaw
    rate it drives. It must be the rate at which eq. (2) turns the module that carries the
    axle, else the driven wheels of one rigid chain disagree and slip. Head part-way into
    a turn and out of it again (straight behind the turn, the tail still straight)."""
    c = cv.straight_curve(L_LINK, N)
    for links, k in [(7, 0.0), (2.6, 1 / 0.3), (1.3, -1 / 0.5), (1.9, 0.0)]:
        for _ in range(int(round(links * L_LINK / 0.0011))):
            c = ADVANCE(c, 0.0011, k, 0.0)
    v, ds = 0.2, 1e-4  # ds below one cell: the axles stay in their cells
    w = np.asarray(wheel_speeds(c, v, LW), np.float64)
    commanded = (w[:, 1] - w[:, 0]) / (2 * LW * v)  # yaw rate per metre [1/m]
    moved = ADVANCE(c, ds, 0.0, 0.0)
    turned = (_body_headings(moved) - _body_headings(c)) / ds
    np.testing.assert_allclose(commanded[:N], turned, atol=2e-2)
    assert np.ptp(commanded[:N]) > 3.0  # the axles really see different curvatures
    # axle 1's module is behind the turn here: its wheels must agree (a module mean did not)
    straight = np.abs(turned) < 1e-3
    assert straight.any() and np.all(np.abs(commanded[:N][straight]) < 1e-6)


def test_speed_limit_keeps_eq4_ratios_and_caps_the_fastest_wheel():
    R, v, top = 0.2, 0.25, 0.288
    c = arc(1.0 / R)
    v_ok = float(speed_limit(c, v, LW, top, 1.0 / R, 0.0))
    w = np.asarray(wheel_speeds(c, v_ok, LW))
    np.testing.assert_allclose(np.abs(w).max(), top, rtol=1e-5)  # outer wheel at its limit
    np.testing.assert_allclose(w[:, 0] / w[:, 1], (R - LW) / (R + LW), rtol=1e-5)
    assert float(speed_limit(c, -v, LW, top, 1.0 / R, 0.0)) == -v_ok  # reversing alike
    straight = arc(0.0)
    assert float(speed_limit(straight, 0.15, LW, top, 0.0, 0.0)) == np.float32(0.15)  # unchanged
    assert float(speed_limit(straight, 0.5, LW, top, 0.0, 0.0)) == np.float32(top)
    # a turn the head is about to start counts already, rolled by Psi (eq. 3)
    assert float(speed_limit(straight, v, LW, top, 1.0 / R, 0.0)) == np.float32(v_ok)
    rolled = float(speed_limit(straight, v, LW, top, 0.0, 1.0 / R, -np.pi / 2))
    np.testing.assert_allclose(rolled, v_ok, rtol=1e-5)
