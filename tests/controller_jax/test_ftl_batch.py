"""The whole controller jits and vmaps over 4096 instances, matching unbatched calls."""
import jax
import jax.numpy as jnp
import numpy as np

from controller_jax import ftl
from controller_jax import operators as op
from controller_jax.types import Geometry, Observation

N, DT, B, T = 9, 0.02, 4096, 12


def batched_inputs(rng):
    """B designs + programs (link length, limits, thresholds, program kind vary) and T
    ticks of random measurements per instance (efforts straddle the thresholds)."""
    u = lambda lo, hi: rng.uniform(lo, hi, B).astype(np.float32)  # noqa: E731
    g = Geometry(link_length=u(0.06, 0.12), wheel_radius=np.full(B, 0.05, np.float32),
                 wheel_offset=u(0.05, 0.09), yaw_limit=u(0.8, 1.2),
                 pitch_limit=np.full(B, 1.9, np.float32), n_modules=N)
    one = jax.tree.map(lambda x: x[0], g)
    fp = ftl.make_params(one, DT, auto_adapt=True, auto_wave=True, effort_hold=0.04,
                         stuck_window=0.1, adapt_duration=0.06)
    prog = op.make_program(op.STRAIGHT, v=0.25, turn_curvature=4.0, pitch_curvature=3.0,
                           pitch_length=0.05, relax_t0=0.1, relax_duration=0.04)
    params = jax.tree.map(lambda x: np.broadcast_to(x, (B,) + np.shape(x)),
                          op.ControllerParams(fp, prog))
    params = params.replace(
        ftl=params.ftl.replace(geometry=g, effort_threshold=u(5.0, 20.0),
                               wave_amplitude=u(2.0, 6.0), wave_length=u(0.3, 0.5)),
        program=params.program.replace(kind=rng.integers(0, 4, B).astype(np.int32)))
    r = lambda *shape: rng.normal(size=(B, T) + shape).astype(np.float32)  # noqa: E731
    obs = Observation(t=np.broadcast_to(np.arange(T, dtype=np.float32) * DT, (B, T)),
                      phi=0.5 * r(N), psi=0.5 * r(N - 1), effort_yaw=np.abs(r(N)),
                      effort_pitch=np.abs(r(N - 1)), bottom_range=-np.ones((B, T, N + 1)),
                      head_quat=np.broadcast_to(np.array([1.0, 0, 0, 0]), (B, T, 4)),
                      head_pos=np.cumsum(0.003 * r(3), axis=1))
    return params, obs


def rollout(params, obs):
    state = ftl.init_state(params.ftl)
    return jax.lax.scan(lambda s, o: op.controller_step(params, s, o), state, obs)


def test_controller_jits_vmaps_and_matches_unbatched():
    params, obs = batched_inputs(np.random.default_rng(0))
    state, ctl = jax.jit(jax.vmap(rollout))(params, obs)
    assert ctl.phi.shape == (B, T, N) and ctl.wheel_speed.shape == (B, T, N + 1, 2)
    assert ctl.relax_pitch.dtype == jnp.bool_ and np.all(np.isfinite(np.asarray(ctl.phi)))
    assert np.asarray(ctl.relax_pitch).any() and np.asarray(state.wave_active).any()
    single = jax.jit(rollout)
    batched = jax.tree.leaves(jax.tree.map(np.asarray, (ctl, state)))
    for b in (0, 1, 2, 3, 1234, B - 1):
        s1, c1 = single(*jax.tree.map(lambda x: x[b], (params, obs)))
        for a, e in zip(jax.tree.leaves((c1, s1)), batched):
            np.testing.assert_allclose(np.asarray(a), e[b], rtol=1e-5, atol=1e-6)
