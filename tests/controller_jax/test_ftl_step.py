"""ftl_step: limits, eq. (5) adaptation, sec. II-F recovery wave (controller_jax/ftl.py)."""
import jax
import jax.numpy as jnp
import numpy as np

from controller_jax import ftl
from controller_jax.types import Geometry, Observation

N, DT = 9, 0.02
GEOM = Geometry(link_length=jnp.float32(0.0905), wheel_radius=jnp.float32(0.05),
                wheel_offset=jnp.float32(0.075), yaw_limit=jnp.float32(np.deg2rad(65)),
                pitch_limit=jnp.float32(np.deg2rad(113)), n_modules=N)
L = 2 * 0.0905


def obs(t=0.0, phi=None, psi=None, effort=0.0, head_pos=(0.0, 0.0, 0.0)):
    f = jnp.float32
    return Observation(
        t=f(t), phi=jnp.zeros(N) if phi is None else jnp.asarray(phi, f),
        psi=jnp.zeros(N - 1) if psi is None else jnp.asarray(psi, f),
        effort_yaw=jnp.full(N, effort, f), effort_pitch=jnp.full(N - 1, effort, f),
        bottom_range=-jnp.ones(N + 1), head_quat=jnp.array([1.0, 0, 0, 0]),
        head_pos=jnp.asarray(head_pos, f))


def cmd(v=0.0, ky=0.0, kp=0.0, relax_pitch=False, relax_yaw=False, wave=False, Psi=0.0):
    c = ftl.zero_command(N, v)
    return c.replace(kappa_yaw=jnp.float32(ky), kappa_pitch=jnp.float32(kp), Psi=jnp.float32(Psi),
                     relax_yaw=jnp.full(N, relax_yaw), relax_pitch=jnp.full(N - 1, relax_pitch),
                     wave=jnp.asarray(wave))


STEP = jax.jit(ftl.ftl_step)  # compiled once: a Python loop beats a scan per length here


def run(params, state, obs_seq, cmd_seq):
    """ftl_step over stacked observations and commands; returns (state, stacked controls)."""
    obs_seq, cmd_seq = jax.tree.map(np.asarray, (obs_seq, cmd_seq))
    out = []
    for i in range(len(obs_seq.t)):
        state, ctl = STEP(params, state, *jax.tree.map(lambda a: a[i], (obs_seq, cmd_seq)))
        out.append(ctl)
    return state, jax.tree.map(lambda *a: np.stack(a), *out)


def stack(x, k):
    return jax.tree.map(lambda a: jnp.broadcast_to(a, (k,) + a.shape), x)


def concat(*xs):
    return jax.tree.map(lambda *a: jnp.concatenate(a), *xs)


def params(**kw):
    return ftl.make_params(GEOM, DT, **kw)


def stepped_curve(p):
    """Drive 3 m with the head curvatures changed in steps: a non-trivial shape."""
    k = 150
    seq = [cmd(0.25, ky, kp) for ky, kp in [(3.0, -2.0), (-4.0, 1.0), (1.0, 3.0), (-2.0, -3.5)]]
    cmds = concat(*[stack(c, k // 4 + 1) for c in seq])
    s, ctl = run(p, ftl.init_state(p), stack(obs(), 4 * (k // 4 + 1)), cmds)
    return s, jax.tree.map(lambda a: a[-1], ctl)


def test_ftl_targets_shift_by_one_joint_per_module():
    p = params()
    s, c0 = stepped_curve(p)
    v = L / (40 * DT)  # one module in 40 ticks
    s, ctl = run(p, s, stack(obs(), 40), stack(cmd(v, 5.0, 5.0), 40))
    c1 = jax.tree.map(lambda a: a[-1], ctl)
    assert np.std(np.asarray(c0.phi)) > 0.05
    np.testing.assert_allclose(c1.phi[1:], c0.phi[:-1], atol=2e-5)
    np.testing.assert_allclose(c1.psi[1:], c0.psi[:-1], atol=2e-5)


def test_joint_limits_hold_on_a_very_tight_curve():
    p = params()
    s, ctl = run(p, ftl.init_state(p), stack(obs(), 200),
                 stack(cmd(0.25, 60.0, -60.0, Psi=0.3), 200))
    assert np.max(np.abs(np.asarray(ctl.phi))) <= float(GEOM.yaw_limit) + 1e-7
    assert np.max(np.abs(np.asarray(ctl.psi))) <= float(GEOM.pitch_limit) + 1e-7
    assert np.isclose(np.max(np.abs(np.asarray(ctl.phi))), float(GEOM.yaw_limit))  # saturated


def test_curve_moves_no_faster_than_the_wheels_can_drive():
    """wheel_speed_max caps v, not each wheel alone: the curve advances at the speed the
    servos reach and every wheel keeps its eq. (4) share (here a 0.3 m turn, 0.4 m/s asked)."""
    top = 0.288
    p = params(wheel_speed_max=jnp.float32(top))
    s, ctl = run(p, ftl.init_state(p), stack(obs(), 60), stack(cmd(0.4, 1 / 0.3), 60))
    w = np.asarray(ctl.wheel_speed)
    assert np.abs(w).max() <= top * (1 + 1e-5) and np.isclose(np.abs(w[-1]).max(), top, rtol=1e-4)
    np.testing.assert_allclose(w[-1, 0, 0] / w[-1, 0, 1], (0.3 - 0.075) / (0.3 + 0.075), rtol=1e-4)
    # from the first tick on (the turn is commanded then), at the outer wheel's share
    np.testing.assert_allclose(float(s.s_head), 60 * DT * top / (1 + 0.075 / 0.3), rtol=1e-5)
    free = params()  # no limit: the curve runs at the command
    s, _ = run(free, ftl.init_state(free), stack(obs(), 60), stack(cmd(0.4, 1 / 0.3), 60))
    np.testing.assert_allclose(float(s.s_head), 60 * DT * 0.4, rtol=1e-5)


def test_manual_adaptation_rebuilds_curve_from_measured_angles():
    p = params(adapt_duration=jnp.float32(0.2))  # 10 ticks
    s, _ = stepped_curve(p)
    rng = np.random.default_rng(3)
    phi_m = rng.uniform(-0.9, 0.9, N).astype(np.float32)
    psi_m = rng.uniform(-1.5, 1.5, N - 1).astype(np.float32)
    # A one-tick manual trigger, then 10 more ticks: relaxed on ticks 0..9, rebuilt on 10.
    o = stack(obs(phi=phi_m, psi=psi_m), 11)
    c = concat(stack(cmd(0.25, relax_pitch=True), 1), stack(cmd(0.25), 10))
    s, ctl = run(p, s, o, c)
    rp = np.asarray(ctl.relax_pitch)
    assert rp[:10].all() and not rp[10].any() and not np.asarray(ctl.relax_yaw).any()
    np.testing.assert_array_equal(np.asarray(ctl.wheel_speed), 0.0)  # stopped to settle
    assert not np.allclose(s.curve.kappa_yaw, 0.0)
    np.testing.assert_allclose(ctl.phi[10], phi_m, atol=1e-5)
    np.testing.assert_allclose(ctl.psi[10], psi_m, atol=1e-5)
    # FTL resumes from the adapted shape: after one more module it has moved one joint.
    v = L / (40 * DT)
    s, ctl = run(p, s, stack(obs(), 40), stack(cmd(v), 40))
    np.testing.assert_allclose(ctl.phi[-1][1:], phi_m[:-1], atol=2e-5)
    np.testing.assert_allclose(ctl.psi[-1][1:], psi_m[:-1], atol=2e-5)


def test_held_relax_extends_adaptation():
    p = params(adapt_duration=jnp.float32(0.1))
    c = concat(stack(cmd(relax_yaw=True), 20), stack(cmd(), 5))
    _, ctl = run(p, ftl.init_state(p), stack(obs(), 25), c)
    ry = np.asarray(ctl.relax_yaw)
    assert ry[:20].all() and not ry[20:].any()


def test_auto_adaptation_fires_on_high_effort_only():
    p = params(auto_adapt=jnp.asarray(True), effort_threshold=jnp.float32(10.0),
               effort_hold=jnp.float32(0.2))
    # High: 17 joints x 1 N m = 17 N m > 10 N m for 0.3 s.
    _, hi = run(p, ftl.init_state(p), stack(obs(effort=1.0), 15), stack(cmd(0.2), 15))
    _, lo = run(p, ftl.init_state(p), stack(obs(effort=0.5), 50), stack(cmd(0.2), 50))
    rp = np.asarray(hi.relax_pitch)
    assert not rp[:9].any() and rp[10:].all()  # fires after 0.2 s of overload
    assert not np.asarray(hi.relax_yaw).any()  # default auto masks: pitch joints only
    assert not np.asarray(lo.relax_pitch).any()
    off = params(effort_threshold=jnp.float32(10.0))
    _, ctl = run(off, ftl.init_state(off), stack(obs(effort=1.0), 50), stack(cmd(0.2), 50))
    assert not np.asarray(ctl.relax_pitch).any()  # switch off


def _wave_run(p, s, k, wave_ticks=1, v=0.05):
    c = concat(stack(cmd(v, wave=True), wave_ticks), stack(cmd(v), k - wave_ticks))
    return run(p, s, stack(obs(), k), c)


def test_recovery_wave_travels_tail_to_head_and_leaves_no_trace():
    p = params()
    s0, _ = stepped_curve(p)
    k = int(np.ceil((N * L + float(p.wave_length)) / float(p.wave_speed) / DT)) + 5
    _, base = _wave_run(p, s0, k, 0)
    s, ctl = _wave_run(p, s0, k)
    dev = np.abs(np.asarray(ctl.psi) - np.asarray(base.psi))
    moving = dev.max(axis=1) > 1e-3
    lead = np.argmax(dev, axis=1)[moving]
    assert moving.sum() > 100 and np.max(dev) > 0.3
    # The packet's two lobes (one period) tie on neighbouring joints, so the most deviating
    # joint may step back by one; its sweep and each joint's peak time go tail -> head.
    assert lead[0] == N - 2 and lead[-1] == 0 and np.all(np.diff(lead) <= 1)
    arrival = np.argmax(dev > 0.5 * dev.max(axis=0), axis=0)  # first tick at half its peak
    assert np.all(np.diff(arrival) < 0)
    np.testing.assert_allclose(ctl.psi[-1], base.psi[-1], atol=1e-6)  # passed: no trace
    np.testing.assert_allclose(ctl.phi, base.phi, atol=1e-6)  # pitch only
    assert not bool(s.wave_active)


def test_auto_wave_on_no_progress():
    p = params(auto_wave=jnp.asarray(True), stuck_window=jnp.float32(1.0))
    st = ftl.init_state(p)
    k = 120
    stuck = stack(obs(), k)  # head_pos never moves
    s, ctl = run(p, st, stuck, stack(cmd(0.1), k))
    assert bool(s.wave_active)
    # Fires after T = 1 s (tick 49); the packet enters at the tail, reaching the last
    # pitch joint's span l later (25 ticks at one module per second).
    deviates = np.abs(np.asarray(ctl.psi)).max(axis=1) > 1e-4
    assert not deviates[:74].any() and deviates[76:].all()
    t = jnp.arange(k) * DT
    moving = stuck.replace(head_pos=jnp.stack([0.1 * t, 0 * t, 0 * t], axis=1))
    s, _ = run(p, st, moving, stack(cmd(0.1), k))
    assert not bool(s.wave_active)
    s, _ = run(p, st, stuck, stack(cmd(0.0), k))  # v = 0: standing still is not stuck
    assert not bool(s.wave_active)
