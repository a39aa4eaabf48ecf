"""Cam curve, eq. (7) and the shift angles of eqs. (6)-(10), checked by forward kinematics."""
import jax
import numpy as np
import pytest

from controller_jax import shift_geometry as sg

L = 0.181  # Table I module length
R = 0.050  # Table I wheel radius
RISERS = [L, 1.01 * L, 1.3 * L, 1.5 * L, 1.8 * L, 1.99 * L, 2.0 * L]
T = np.linspace(0.0, 1.0, 1001)
A, B = 2, 5  # rows of wheels a (axle i-1) and b (axle i+2) in shift_chain
# Jitted once each: op-by-op dispatch would compile every primitive and dominate the time.
cam, cam_rate, cam_accel = map(jax.jit, (sg.cam, sg.cam_rate, sg.cam_accel))
d_c, fk = jax.jit(sg.d_c), jax.jit(sg.sagittal_fk)


@jax.jit
def _up_shape(h, t):
    angles = sg.shift_up_angles(L, h, t)
    return angles, sg.shift_chain(L, angles, (0.0, R))


def up_shape(h, t):
    """Angles and axles of the climb (NumPy), wheel b on the lower tread at (0, r)."""
    return tuple(np.asarray(x) for x in _up_shape(h, t))


@jax.jit
def _down_shape(h, t):
    return sg.shift_chain(L, sg.shift_down_angles(L, h, t), (0.0, R + h))


def down_shape(h, t):
    """Axles of the descent (NumPy), wheel b' on the upper tread at (0, r + h)."""
    return np.asarray(_down_shape(h, t))


def test_cam_end_conditions_and_derivatives():
    with jax.enable_x64(True):
        t = np.linspace(0.0, 1.0, 101)
        assert float(cam(0.0)) == 0.0 and float(cam(1.0)) == 1.0
        for f in (cam_rate, cam_accel):
            assert abs(float(f(0.0))) < 1e-12 and abs(float(f(1.0))) < 1e-12
        # The closed-form derivatives are the derivatives of cam (autodiff).
        d1 = jax.jit(jax.vmap(jax.grad(sg.cam)))(t)
        d2 = jax.jit(jax.vmap(jax.grad(jax.grad(sg.cam))))(t)
        np.testing.assert_allclose(cam_rate(t), d1, atol=1e-12)
        np.testing.assert_allclose(cam_accel(t), d2, atol=1e-10)
        assert np.all(np.diff(np.asarray(cam(t))) > 0.0)  # monotonic rise
        np.testing.assert_allclose(cam(np.array([-0.5, 1.5])), [0.0, 1.0])  # clipped
        np.testing.assert_allclose(cam(0.5), 0.5)


def test_d_c_range_and_clamp():
    dc, ok = d_c(L, np.array([L, 1.5 * L, 2 * L], np.float32))
    np.testing.assert_allclose(dc, [2 * L, L + np.sqrt(0.75) * L, L], rtol=1e-6)
    assert bool(ok.all())
    dc, ok = d_c(L, np.array([0.5 * L, 2.5 * L], np.float32))
    np.testing.assert_allclose(dc, [2 * L, L], rtol=1e-6)  # clamped to h = L and 2L
    assert not bool(ok.any())


def test_fk_matches_a_plain_loop_and_the_sign_convention():
    rng = np.random.default_rng(1)
    psi = rng.uniform(-2.0, 2.0, 6)
    theta, p, pts = 0.3, np.array([0.1, -0.2]), []
    pts.append(p.copy())
    for k in range(len(psi), -1, -1):  # tail module first, head-ward
        p = p + L * np.array([np.cos(theta), np.sin(theta)])
        pts.append(p.copy())
        theta += psi[k - 1] if k > 0 else 0.0
    np.testing.assert_allclose(fk(L, psi, 0.3, (0.1, -0.2)), pts[::-1], atol=1e-6)
    # types.py: psi > 0 pitches the head-side module up (head end above the joint).
    ax = fk(L, np.array([0.5 * np.pi]))
    np.testing.assert_allclose(ax, [[L, L], [L, 0.0], [0.0, 0.0]], atol=1e-6)


@pytest.mark.parametrize("h", RISERS)
def test_d_c_is_kept_along_the_whole_shift(h):
    with jax.enable_x64(True):
        angles, ax = up_shape(h, T)
        dc, ok = d_c(L, h)
        assert bool(ok)
        np.testing.assert_allclose(ax[:, A, 0] - ax[:, B, 0], dc, atol=1e-6)
        np.testing.assert_allclose(ax[:, A, 1] - ax[:, B, 1], h, atol=1e-6)
        # Modules i-2, i-1 stay on tread j and i+3 on tread j-1, all level: this is
        # the closure psi_{i+1} = -psi_{i+2} - psi_{i-1} - psi_i (not the printed -psi_{i-2}).
        np.testing.assert_allclose(ax[:, 0:3, 1], R + h, atol=1e-6)
        np.testing.assert_allclose(ax[:, 5:7, 1], R, atol=1e-6)
        # Continuous joint motion: 1000 steps, no branch switch (a flip would be ~1 rad).
        assert np.abs(np.diff(angles, axis=0)).max() < 0.01


@pytest.mark.parametrize("h", RISERS)
def test_start_and_end_are_the_shapes_of_fig_5b(h):
    with jax.enable_x64(True):
        w = np.sqrt(L**2 - (h - L) ** 2)
        (start, end), ax = up_shape(h, np.array([0.0, 1.0]))
        # Before: i+2 level on tread j-1, i+1 vertical, i rising h - L over w, i-1 level.
        expect0 = [[2 * L + w, R + h], [L + w, R + h], [L, R + L], [L, R], [0, R], [-L, R]]
        np.testing.assert_allclose(ax[0, 1:], expect0, atol=1e-9)
        # After: the same shape one module further back, with a and b unmoved.
        expect1 = [[L + w, R + h], [w, R + h], [0, R + L], [0, R], [-L, R]]
        np.testing.assert_allclose(ax[1, 2:], expect1, atol=1e-9)
        np.testing.assert_allclose(end[3], 0.5 * np.pi, atol=1e-12)  # climbing bend, psi > 0
        np.testing.assert_allclose(end[:3], [0.0, start[0], start[1]], atol=1e-9)
        np.testing.assert_allclose(start[2:], [0.5 * np.pi, 0.0], atol=1e-9)


@pytest.mark.parametrize("h", [L, 1.4 * L, 1.9 * L])
def test_descent_is_the_climb_mirrored_and_played_backwards(h):
    with jax.enable_x64(True):
        t = T[::50]
        down = down_shape(h, t)
        _, up = up_shape(h, 1.0 - t)
        # Descent axle i-3+k is climb axle i+4-k seen in a mirror (x -> -x).
        mirror = np.array([-1.0, 1.0])
        for k in range(1, 7):
            np.testing.assert_allclose(
                down[:, k] - down[:, 5], mirror * (up[:, 7 - k] - up[:, A]), atol=1e-9
            )
        # Wheels a' (axle i-1, lower tread) and b' keep d_c; the tail stays on tread j.
        np.testing.assert_allclose(down[:, A, 0] - down[:, B, 0], d_c(L, h)[0], atol=1e-9)
        np.testing.assert_allclose(down[:, A, 1], R, atol=1e-9)
        np.testing.assert_allclose(down[:, 5:7, 1], R + h, atol=1e-9)
        # Start: module i vertical at the front, module i+2 still level on tread j.
        np.testing.assert_allclose(down[0, 3, 0] - down[0, 2, 0], 0.0, atol=1e-9)
        np.testing.assert_allclose(down[0, 4, 1], R + h, atol=1e-9)


def test_shift_velocity_is_eq_12():
    np.testing.assert_allclose(sg.shift_velocity(0.12, 3.0), 0.04)
