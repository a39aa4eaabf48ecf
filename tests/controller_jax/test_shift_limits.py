"""Appendix A joint limit avoidance, checked by forward kinematics."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from controller_jax import shift_geometry as sg
from controller_jax import shift_limits as sl

L, R = 0.181, 0.050
PSI_L = np.radians(113.0)  # Table I


@jax.jit
def shift_grid(psi_L):
    """Nominal and limited shift over risers L..2L x t~ in [0, 1], as axles (rows i-3..i+3)."""
    h = jnp.linspace(L, 2 * L, 21)[:, None]
    t = jnp.linspace(0.0, 1.0, 501)[None, :]
    nominal = sg.shift_up_angles(L, h, t)
    psi, exact = sl.limit_shift_angles(L, nominal, psi_L)
    pad = jnp.concatenate([jnp.zeros_like(nominal[..., :1]), nominal], axis=-1)
    tail = jnp.array([-L, R])
    return pad, psi, exact, sg.sagittal_fk(L, pad, 0.0, tail), sg.sagittal_fk(L, psi, 0.0, tail)


def shift_grid_np(psi_L):
    return tuple(np.asarray(x) for x in shift_grid(psi_L))


def test_nominal_shift_stays_inside_113_deg_and_is_left_alone():
    with jax.enable_x64(True):
        pad, psi, exact, _, _ = shift_grid_np(PSI_L)
        assert np.abs(pad).max() < np.radians(104.0)  # 103.7 deg at h = L and 2L
        assert exact.all() and (psi == pad).all()


@pytest.mark.parametrize("limit_deg", [100.0, 95.0])
def test_limited_shift_keeps_wheel_i_minus_2_on_its_tread(limit_deg):
    psi_L = np.radians(limit_deg)
    with jax.enable_x64(True):
        pad, psi, exact, ax0, ax = shift_grid_np(psi_L)
        assert np.abs(psi).max() <= psi_L + 1e-12
        assert exact.all() and (psi != pad).any()
        np.testing.assert_allclose(ax[..., 1, 1], ax0[..., 1, 1], atol=1e-9)  # wheel i-2 height
        np.testing.assert_allclose(ax[..., 0, 1], ax[..., 1, 1], atol=1e-9)  # head part level
        np.testing.assert_allclose(ax[..., 4:, :], ax0[..., 4:, :], atol=1e-9)  # i+1 back: still
        assert np.abs(np.diff(psi, axis=1)).max() < 0.02  # continuous in t~
        # Where only joint i hits the limit (h = L) the head part moves forward.
        moved = ax[0, :, 1, 0] - ax0[0, :, 1, 0]
        changed = np.any(psi[0] != pad[0], axis=-1)
        assert changed.any() and (moved[changed] > 0.0).all()


def test_avoid_joint_limit_on_random_targets():
    rng = np.random.default_rng(3)
    n = 2000
    sign = rng.choice([-1.0, 1.0], n)
    psi_d = rng.uniform(-1.0, 1.0, (n, 3)) * np.array([1.0, 1.5, 0.0])
    psi_d[:, 2] = sign * rng.uniform(PSI_L, 2.6, n)  # beyond the limit, either way
    theta_tail = rng.uniform(-1.5, 1.5, n)
    with jax.enable_x64(True):
        out = jax.tree.map(np.asarray, jax.jit(sl.avoid_joint_limit)(L, psi_d, theta_tail, PSI_L))
        assert np.abs(out.psi).max() <= PSI_L + 1e-12  # never beyond +-113 deg
        np.testing.assert_allclose(out.psi[:, 2], sign * PSI_L)
        np.testing.assert_allclose(out.alpha, psi_d[:, 2] - sign * PSI_L)
        ok = out.exact
        assert ok.mean() > 0.5
        fk = jax.jit(sg.sagittal_fk)
        ax, ax_d = (np.asarray(fk(L, p, theta_tail)) for p in (out.psi, psi_d))  # axles k-3..k+1
        np.testing.assert_allclose(ax[ok, 1, 1], ax_d[ok, 1, 1], atol=1e-9)  # wheel k-2 height
        head, head_d = ax[:, 0] - ax[:, 1], ax_d[:, 0] - ax_d[:, 1]
        np.testing.assert_allclose(head[ok], head_d[ok], atol=1e-9)  # module k-2 keeps pitch
        np.testing.assert_allclose(out.dx[ok], ax[ok, 1, 0] - ax_d[ok, 1, 0], atol=1e-9)
        np.testing.assert_allclose(ax[:, 3:], ax_d[:, 3:], atol=1e-9)  # module k+1 unmoved
        # Module k is tilted forward (pitched down) by alpha about axle k.
        module_k = lambda a: (a[:, 2] - a[:, 3]) @ np.array([1.0, 1j])  # noqa: E731
        tilt = np.angle(module_k(ax_d) / module_k(ax))
        np.testing.assert_allclose(tilt, out.alpha, atol=1e-9)


def test_avoid_joint_limit_is_identity_inside_the_limit():
    psi_d = np.array([0.2, -0.4, 1.5], np.float32)
    out = jax.tree.map(np.asarray, jax.jit(sl.avoid_joint_limit)(L, psi_d, 0.3, PSI_L))
    assert (out.psi == psi_d).all() and out.alpha == 0.0 and out.exact
    # A neighbour beyond the limit is clipped, never passed on, and flagged.
    out = jax.tree.map(np.asarray, jax.jit(sl.avoid_joint_limit)(L, [0.2, 2.5, 1.5], 0.3, PSI_L))
    np.testing.assert_allclose(out.psi, [0.2, PSI_L, 1.5], rtol=1e-6)
    assert not out.exact
