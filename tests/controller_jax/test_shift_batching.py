"""Every shift function jits and vmaps over 4096 designs/instants and matches the single call."""
import jax
import numpy as np
import pytest

from controller_jax import shift_clearance as sc
from controller_jax import shift_descent as sd
from controller_jax import shift_geometry as sg
from controller_jax import shift_limits as sl
from controller_jax import shift_stairs as ss

N = 4096
CHECKED = [0, 1, 777, N - 1]  # instances compared with the unbatched call


def inputs(seed):
    """Random but meaningful float32 geometry: L, r, body_below, h (0.8 L .. 2.2 L), t~."""
    rng = np.random.default_rng(seed)
    L = rng.uniform(0.15, 0.25, N)
    r = rng.uniform(0.02, 0.06, N)
    f32 = lambda *a: tuple(np.asarray(x, np.float32) for x in a)  # noqa: E731
    return rng, f32, L, r, rng.uniform(0, 1, N) * r, L * rng.uniform(0.8, 2.2, N)


def cases():
    rng, f32, L, r, e, h = inputs(0)
    t = rng.uniform(-0.2, 1.2, N)
    angles = np.asarray(jax.jit(sg.shift_up_angles)(L, h, np.clip(t, 0, 1)))
    axles = np.asarray(jax.jit(sd.descent_axles)(L, r, h, np.clip(t, 0, 1), 0.1))
    psi5 = rng.uniform(-2, 2, (N, 5))
    xz = rng.uniform(-1, 1, (N, 2))
    psi3 = rng.uniform(-1.0, 1.0, (N, 3)) * np.array([1.0, 1.5, 2.6])
    limit = np.full(N, np.radians(113.0))
    return {
        "cam": (sg.cam, f32(t)),
        "cam_rate": (sg.cam_rate, f32(t)),
        "cam_accel": (sg.cam_accel, f32(t)),
        "d_c": (sg.d_c, f32(L, h)),
        "shift_up_angles": (sg.shift_up_angles, f32(L, h, t)),
        "shift_down_angles": (sg.shift_down_angles, f32(L, h, t)),
        "sagittal_fk": (sg.sagittal_fk, f32(L, psi5, t, xz)),
        "shift_chain": (sg.shift_chain, f32(L, angles, xz)),
        "shift_velocity": (sg.shift_velocity, f32(h, 1.0 + t)),
        "delta_a": (ss.delta_a, f32(L, r, e, h)),
        "highest_riser": (ss.highest_riser, f32(L, r, e)),
        "climbable": (ss.climbable, f32(L, r, e, h, 2 * L * (1 + t))),
        "descent_axles": (sd.descent_axles, f32(L, r, h, t, 0.1 + 0 * t, 0.01 * t)),
        "forward_needed": (sd.forward_needed, f32(axles, r, e, h)),
        "descent_forward_end": (sd.descent_forward_end, f32(L, r, e, h, 0.01 * t)),
        "descent_forward": (sd.descent_forward, f32(L, r, e, h, 0.01 * t)),
        "descent_tread_needed": (sd.descent_tread_needed, f32(L, r, e, h, 0.01 * t)),
        "avoid_joint_limit": (sl.avoid_joint_limit, f32(L, psi3, t, limit)),
        "limit_shift_angles": (sl.limit_shift_angles, f32(L, angles, limit)),
        "step_clearance": (sc.step_clearance, f32(axles, r, e, 0 * t, h, -1 + 0 * t)),
    }


CASES = cases()


@pytest.mark.parametrize("name", sorted(CASES))
def test_jit_vmap_matches_single_call(name):
    fn, args = CASES[name]
    batched = jax.jit(jax.vmap(fn))(*args)
    single = jax.jit(fn)
    for i in CHECKED:
        one = single(*(a[i] for a in args))
        jax.tree.map(
            lambda b, o: np.testing.assert_allclose(b[i], o, rtol=2e-5, atol=2e-6), batched, one
        )
    for leaf in jax.tree.leaves(batched):
        assert leaf.shape[0] == N and leaf.dtype in (np.float32, np.bool_)
        assert np.isfinite(np.asarray(leaf)).all()
