"""Stair controller, pure JAX: the state machine on synthetic sensor sequences, limits, vmap."""
import jax
import jax.numpy as jnp
import numpy as np

from controller_jax import shift
from controller_jax import shift_machine as sm
from controller_jax.shift_stairs import sensor_lead
from controller_jax.types import Observation
from models.robot.design import RobotDesign
from models.terrain.families import stairs
from sweep.sim.controllers.shift import predicted_feasible, shift_params

DESIGN = RobotDesign()
N = DESIGN.n_modules
REST = 0.027  # bottom reading of an axle on a tread (builder.range_at_rest)
AIR = 0.30


def obs(t, ranges, psi=None):
    return Observation(t=jnp.float32(t), phi=jnp.zeros(N, jnp.float32),
                       psi=jnp.zeros(N - 1, jnp.float32) if psi is None else jnp.asarray(psi, jnp.float32),
                       effort_yaw=jnp.zeros(N, jnp.float32), effort_pitch=jnp.zeros(N - 1, jnp.float32),
                       bottom_range=jnp.asarray(ranges, jnp.float32),
                       head_quat=jnp.array([1.0, 0, 0, 0], jnp.float32), head_pos=jnp.zeros(3, jnp.float32))


def params(terrain, **cfg):
    return shift_params(DESIGN, terrain, cfg, 0.02)


def run(p, readings, t0=0.0, state=None):
    """Feed a sequence of bottom readings (one row per tick); return the states and controls."""
    step = jax.jit(shift.shift_step)
    st = shift.init_state(p, obs(t0, readings[0])) if state is None else state
    out = []
    for k, rng in enumerate(readings):
        st, ctrl = step(p, st, obs(t0 + 0.02 * k, rng))
        out.append((st, ctrl))
    return out


def test_up_head_forms_then_waits_for_wheels_a_and_b():
    p = params(stairs(), t_start=0.0)
    ground = np.full(N + 1, REST)
    head_air = ground.copy()
    head_air[0] = AIR  # wheel a (the head) not yet over the tread
    seq = [head_air] * 150 + [ground] * 10
    out = run(p, seq)
    phases = np.array([int(s.slot_phase[0]) for s, _ in out])
    assert phases[0] == sm.FORMING
    assert set(phases[110:150]) == {sm.WAITING}  # formed after t_psi, a still off
    # debounce: the shift starts on the third consecutive tick with a on the tread
    first = 150 + np.argmax(phases[150:] == sm.SHIFTING)
    assert first == 152
    # eq. (12): forward speed Delta_L / t_psi during the shift, the operator's v before;
    # Delta_L is the slip allowance r/2 plus wheel a's sensor lead (III-D) at the part's h
    h = float(out[first][0].slot_h[0])
    lead = float(sensor_lead(DESIGN.module_length, DESIGN.wheel_radius, h,
                             float(p.ground_margin + p.head_clearance)))
    assert lead > 0.02  # a 0.25 m riser's part leans its sensor ~24 deg forward
    assert np.isclose(float(out[first][1].wheel_speed[0, 0]), (0.5 * 0.05 + lead) / 2.0)
    assert np.isclose(float(out[140][1].wheel_speed[0, 0]), 0.1)


def test_shift_moves_the_part_back_one_module_and_noise_does_not_start_it():
    p = params(stairs(), t_start=0.0)
    ground = np.full(N + 1, REST)
    # Wheel a reads its tread for two ticks now and then while waiting (a noisy edge): one
    # tick short of the debounce, and the count must start again after each miss.
    head_air = ground.copy()
    head_air[0] = AIR
    blips = {115, 116, 125, 126, 135, 136, 145, 146}
    seq = [ground if k in blips else head_air for k in range(150)]
    out = run(p, seq + [ground] * 120)
    phases = [int(s.slot_phase[0]) for s, _ in out]
    assert phases[112] == sm.WAITING  # formed: the blips fall where the shift could start
    assert sm.SHIFTING not in phases[:152] and phases[152] == sm.SHIFTING
    st = out[-1][0]
    assert int(st.slot_i[0]) == 2 and int(st.n_shifts) >= 1
    # the part at i = 2 uses pitch joints 1..4; joint 5 onwards stays straight
    psi = np.asarray(out[-1][1].psi)
    assert np.allclose(psi[4:], 0.0, atol=1e-6) and np.abs(psi[:4]).max() > 0.5


def test_b_module_in_a_connecting_part_blocks_the_shift():
    i = jnp.array([2, 3, 0, 0, 0])
    ph = jnp.array([sm.WAITING, sm.WAITING, 0, 0, 0])
    on = jnp.ones(N + 1, bool)
    ok = sm.start_condition(i, ph, on, ~on, jnp.asarray(False))
    assert not bool(ok[0]) and bool(ok[1])  # slot 2 waits for slot 3 to move on


def test_descent_waits_for_the_c_wheel_to_leave_the_tread():
    i = jnp.array([2, 0, 0, 0, 0])
    ph = jnp.array([sm.WAITING, 0, 0, 0, 0])
    on = jnp.ones(N + 1, bool)
    down = jnp.asarray(True)
    assert not bool(sm.start_condition(i, ph, on, ~on, down)[0])
    c_off = on.at[3].set(False)  # c = axle i+1
    assert bool(sm.start_condition(i, ph, c_off, ~c_off, down)[0])


def test_descent_head_folds_when_axle_2_passes_the_edge():
    p = params(stairs(direction="down"), t_start=0.0)
    ground = np.full(N + 1, REST)
    over = ground.copy()
    over[:3] = AIR  # axles 0..2 beyond the nose
    out = run(p, [ground] * 20 + [over] * 10)
    phases = np.array([int(s.slot_phase[0]) for s, _ in out])
    assert set(phases[:20]) == {sm.IDLE}
    assert phases[-1] == sm.FORMING
    assert float(out[-1][1].wheel_speed[0, 0]) == 0.0  # stops while the head folds down


def test_joint_limit_avoidance_keeps_wheel_i_minus_2_level_through_the_machine():
    L = DESIGN.module_length
    lim = np.radians(113.0)
    h = jnp.linspace(L, 2 * L, 64)[:, None]
    t = jnp.linspace(0, 1, 65)[None, :]
    for psi_L in (lim, np.radians(95.0)):  # a tighter limit brings App. A into play
        ang, exact = sm.slot_angles(L, h.ravel().repeat(65), jnp.full(64 * 65, sm.SHIFTING),
                                    jnp.tile(t.ravel(), 64), jnp.asarray(False), psi_L)
        assert float(jnp.abs(ang).max()) <= psi_L + 1e-6
        # wheel i-2 keeps its height (it stays on the tread) where the correction is exact
        from controller_jax.shift_geometry import sagittal_fk
        psi = jnp.concatenate([jnp.zeros((ang.shape[0], 1)), ang], -1)  # module i+3 level
        z = sagittal_fk(L, psi)[..., 1]  # axles i-3 .. i+3
        assert np.asarray(exact).all()  # App. A finds an exact correction on L..2L risers
        assert np.abs(np.asarray(z[:, 1] - z[:, 0])).max() < 1e-4
        nominal = sm.slot_angles(L, h.ravel().repeat(65), jnp.full(64 * 65, sm.SHIFTING),
                                 jnp.tile(t.ravel(), 64), jnp.asarray(False), np.pi)[0]
        engaged = np.asarray(jnp.any(ang != nominal, -1))
        assert not engaged.any() if psi_L == lim else engaged.mean() > 0.05


def test_composed_pitch_targets_stay_inside_the_limit_without_the_clip():
    # The output is clipped to the limit at the end, so "inside" alone would hold whatever
    # the composition did. Two shifts and the head raise on 0.185 m risers peak at 103 deg
    # (the nominal shift's 103.7 deg, test_shift_limits): a part whose angles were added
    # twice at a shared joint would sit on the 113 deg clip instead.
    p = params(stairs((0.185,) * 4, (0.255,) * 3), t_start=0.0)
    ground = np.full(N + 1, REST)
    out = run(p, [ground] * 400)
    peak = max(float(jnp.abs(ctrl.psi).max()) for _, ctrl in out)
    assert np.radians(95.0) < peak < DESIGN.pitch_limit - np.radians(5.0)
    assert int(out[-1][0].n_shifts) == 2
    assert all(float(jnp.abs(ctrl.phi).max()) == 0.0 for _, ctrl in out)  # no yaw on stairs


def test_jit_vmap_over_4096_matches_single_call():
    B = 4096
    p = params(stairs(), t_start=0.0)
    rng = np.random.default_rng(1)
    ranges = np.where(rng.random((B, N + 1)) < 0.8, REST, AIR) + rng.normal(0, 0.005, (B, N + 1))
    t = rng.uniform(0, 5, B)
    o = jax.vmap(lambda tt, rr: obs(tt, rr))(jnp.asarray(t, jnp.float32), jnp.asarray(ranges, jnp.float32))
    st0 = jax.vmap(lambda oo: shift.init_state(p, oo))(o)
    st0 = st0.replace(slot_i=st0.slot_i.at[:, 0].set(1 + rng.integers(0, 6, B)),
                      slot_phase=st0.slot_phase.at[:, 0].set(rng.integers(0, 5, B)),
                      slot_h=st0.slot_h.at[:, 0].set(rng.uniform(0.18, 0.36, B)))
    batched = jax.jit(jax.vmap(shift.shift_step, in_axes=(None, 0, 0)))(p, st0, o)
    single = jax.jit(shift.shift_step)
    for k in (0, 1, 2049, B - 1):
        one = single(p, jax.tree.map(lambda x: x[k], st0), jax.tree.map(lambda x: x[k], o))
        jax.tree.map(lambda b, s: np.testing.assert_allclose(b[k], s, rtol=1e-5, atol=1e-5), batched, one)


def test_eq_11_prediction():
    assert predicted_feasible(DESIGN, stairs())
    assert predicted_feasible(DESIGN, stairs((0.185,) * 10, (0.255,) * 9))
    assert not predicted_feasible(DESIGN, stairs((0.25, 0.25), (0.22,)))  # tread < L + Delta_a
    # Fig. 9(c): 0.25 m >= L + Delta_a = 0.243 m and h = 0.35 m <= h_max = 0.354 m (Fig. 6(c))
    assert predicted_feasible(DESIGN, stairs((0.35,) * 3, (0.25,) * 2))
    assert not predicted_feasible(DESIGN, stairs((0.36,) * 3, (0.30,) * 2))  # h > h_max


def test_steep_part_takes_wheel_a_from_the_vertical_module_at_the_riser():
    # Head part (i = 1) for a 0.35 m riser: module 1 at 70 deg, module 2 vertical. Axle 0's
    # ray (module 1) reads a tread whatever lies under wheel a; axle 1's ray (module 2)
    # looks at the riser and reads r when the vertical module touches it (Fig. 6(b)).
    r, n1 = DESIGN.wheel_radius, N + 1
    tilt = jnp.zeros(n1).at[0].set(jnp.radians(70.0)).at[1].set(jnp.radians(90.0))
    on_db = jnp.ones(n1, bool)
    i = jnp.array([1, 0, 0, 0, 0])
    far = jnp.full(n1, 0.02).at[1].set(0.30)  # the riser 0.30 m ahead of axle 1
    touch = far.at[1].set(r + 0.005)
    assert not bool(sm.a_wheel_on(i, on_db, tilt, far, r, 0.025)[0])
    assert bool(sm.a_wheel_on(i, on_db, tilt, touch, r, 0.025)[0])
    # A shallow module i: wheel a's own sensor decides.
    flat = jnp.zeros(n1).at[1].set(jnp.radians(90.0))
    assert bool(sm.a_wheel_on(i, on_db, flat, far, r, 0.025)[0])
    assert not bool(sm.a_wheel_on(i, on_db.at[0].set(False), flat, touch, r, 0.025)[0])
    # riser_reach: the ray's horizontal run, nothing seen -> NaN.
    reach = sm.riser_reach(jnp.array([0.032, -1.0]), jnp.radians(jnp.array([90.0, 90.0])), 0.018)
    assert abs(float(reach[0]) - 0.05) < 1e-6 and np.isnan(float(reach[1]))


def test_head_part_height_clearance_stops_at_the_highest_riser():
    from controller_jax.shift_stairs import highest_riser
    L, r, e = DESIGN.module_length, DESIGN.wheel_radius, DESIGN.body_below
    h_max = float(highest_riser(L, r, e))
    ground = np.full(N + 1, REST)
    for rise, want in ((0.25, 0.255), (0.35, h_max)):  # Fig. 9(a), Fig. 9(c)
        p = params(stairs((rise,) * 3, (0.30,) * 2), t_start=0.0)
        st = run(p, [ground] * 2)[-1][0]
        assert int(st.slot_phase[0]) == sm.FORMING
        assert abs(float(st.slot_h[0]) - want) < 1e-5


def test_sensed_head_part_starts_at_the_riser_last_measured():
    p = params(stairs((0.20,) * 3, (0.25,) * 2), operator="sensed", t_start=0.0)
    ground = np.full(N + 1, REST)
    st = shift.init_state(p, obs(0.0, ground))
    args = (obs(1.0, ground), jnp.ones(N + 1, bool), jnp.float32(1.0), jnp.asarray(True))
    go, h = shift._head_slot(p, st, args[0], st.op, *args[1:])
    assert bool(go) and abs(float(h) - float(p.h_probe)) < 1e-6  # first riser: the probe
    op = st.op.replace(h_last=jnp.float32(0.20))
    go, h = shift._head_slot(p, st.replace(op=op), args[0], op, *args[1:])
    assert bool(go) and abs(float(h) - 0.205) < 1e-6


def _raise(slot_i, phase, tt, prev, next_stage, step=0.5):
    K = len(slot_i)
    return float(sm.head_raise(jnp.asarray(slot_i, jnp.int32), jnp.asarray(phase, jnp.int32),
                               jnp.full(K, tt, jnp.float32), jnp.float32(prev),
                               jnp.asarray(next_stage), jnp.float32(step)))


def test_head_raise_while_the_last_part_holds_modules_2_3():
    W, S, F, I = sm.WAITING, sm.SHIFTING, sm.FORMING, sm.IDLE
    # Part at i = 2 and a next riser: ramps up by `step` per tick, to 1.
    assert _raise([2, 5, 0], [W, W, I], 0.0, 0.0, True) == 0.5
    assert _raise([2, 5, 0], [S, W, I], 0.0, 0.5, True) == 1.0
    assert _raise([2, 5, 0], [W, W, I], 0.0, 1.0, True) == 1.0
    # No next riser, or the part is the head slot itself (its wheel a is the head): none.
    assert _raise([2, 5, 0], [W, W, I], 0.0, 0.0, False) == 0.0
    assert _raise([1, 4, 0], [W, W, I], 0.0, 0.0, True) == 0.0
    assert _raise([3, 6, 0], [W, W, I], 0.0, 1.0, True) == 0.5  # part gone, no head slot: down
    # The new head part forms: the raise folds back along 1 - t~ (cam(1 - t~) = 1 - cam(t~)).
    assert abs(_raise([3, 1, 0], [W, F, I], 0.25, 1.0, True) - 0.75) < 1e-6
    assert _raise([3, 1, 0], [W, F, I], 0.25, 0.0, True) == 0.0  # formed from flat: stays flat
    assert _raise([3, 1, 0], [W, F, I], 1.0, 1.0, True) == 0.0


def _descent_packed(h=0.25):
    """Parts at i = 8, 5, 2 in their waiting descent shape (Fig. 9(b) at 36.9 s): module i
    vertical, its bottom axle a' = i - 1 on the lower tread; head module level."""
    L = DESIGN.module_length
    i = jnp.array([8, 5, 2, 0, 0])
    ph = jnp.array([sm.WAITING] * 3 + [sm.IDLE] * 2)
    hs = jnp.full(5, h, jnp.float32)
    ang, _ = sm.slot_angles(L, hs, ph, jnp.zeros(5), jnp.asarray(True), DESIGN.pitch_limit)
    psi = sm.compose_pitch(N, i, ang)
    theta = sm.module_pitch(jnp.array([1.0, 0, 0, 0]), psi)
    return i, ph, hs, sm.sensor_tilt(theta), sm.axle_heights(theta, L)


def test_descent_wheels_on_tread_by_proprioception_where_the_ray_runs_along_a_riser():
    i, ph, hs, tilt, z = _descent_packed()
    steep = np.abs(np.cos(np.asarray(tilt))) < 0.5
    assert list(np.flatnonzero(steep)) == [1, 4, 7]  # a' of each part: sensor on module i
    # Sensors: every other axle on a tread except the c wheels (3, 6, 9: past their noses).
    sensed = jnp.asarray(~steep & ~np.isin(np.arange(N + 1), [3, 6, 9]))
    on = sm.descent_wheels_on(i, ph, hs, sensed, tilt, z, 0.025)
    assert list(np.flatnonzero(np.asarray(on))) == [0, 1, 2, 4, 5, 7, 8]
    # So every part meets conditions 2 and 3 (b' = a' of the part behind, or the tail's c).
    start = sm.start_condition(i, ph, on, ~on, jnp.asarray(True), on[jnp.clip(i - 1, 0, N)])
    assert list(np.asarray(start)) == [True, True, True, False, False]
    # The sensors alone see none of a' and the b' of parts at 2 and 5.
    alone = sm.start_condition(i, ph, sensed, ~sensed, jnp.asarray(True))
    assert not np.asarray(alone).any()
    # A riser height that does not match the shape (a' hanging): a' stays off, except where
    # it is level with the axle ahead on its tread (the head part, i = 2).
    on_bad = sm.descent_wheels_on(i, ph, hs + 0.05, sensed, tilt, z, 0.025)
    assert list(np.flatnonzero(np.asarray(on_bad))) == [0, 1, 2, 5, 8]
    # Nothing sensed: only what the shape alone says, the tail part's a' from c (the last
    # wheel on the upper tread, b' is beyond the tail) and down the chain; without that part,
    # nothing.
    nothing = jnp.zeros(N + 1, bool)
    alone = sm.descent_wheels_on(i, ph, hs, nothing, tilt, z, 0.025)
    assert list(np.flatnonzero(np.asarray(alone))) == [1, 4, 7]
    none = sm.descent_wheels_on(i, ph.at[0].set(sm.IDLE), hs, nothing, tilt, z, 0.025)
    assert not np.asarray(none).any()


def test_descent_a_wheel_stays_on_while_the_wheel_ahead_has_just_rolled_off_its_nose():
    # Wheel c of the part at 2 (axle 3) rolls off its nose: that is its trigger, and axle 3
    # is also the axle level with a' = 4 of the part at 5. When the tail part's a' cannot be
    # resolved (here its riser height does not fit its shape), nothing else puts axle 4 on
    # its tread, so b' of the part at 2 is lost just as its trigger fires.
    i, ph, hs, tilt, z = _descent_packed()
    steep = np.abs(np.cos(np.asarray(tilt))) < 0.5
    sensed = jnp.asarray(~steep & ~np.isin(np.arange(N + 1), [3, 6, 9]))
    hs = hs.at[0].add(0.05)  # slot 0 is the tail part, i = 8
    on = sm.descent_wheels_on(i, ph, hs, sensed, tilt, z, 0.025)
    assert not bool(on[4]) and not bool(on[7])
    # Axle 3 left its tread a moment ago: axle 4, L behind it, is still on that tread.
    rolled = jnp.zeros(N + 1, bool).at[3].set(True)
    on = sm.descent_wheels_on(i, ph, hs, sensed, tilt, z, 0.025, rolled)
    assert bool(on[4]) and not bool(on[7])
    start = sm.start_condition(i, ph, on, ~on, jnp.asarray(True), on[jnp.clip(i - 1, 0, N)])
    assert list(np.asarray(start)) == [False, False, True, False, False]
    # Not level with a' (the part at 5 shaped for another riser): rolled off or not, off.
    z_bad = z.at[4].add(0.05)
    assert not bool(sm.descent_wheels_on(i, ph, hs, sensed, tilt, z_bad, 0.025, rolled)[4])


def test_sensed_riser_reference_is_tread_j_minus_1():
    from controller_jax import shift_operator as so
    W, F, I = sm.WAITING, sm.FORMING, sm.IDLE
    ref = lambda i, ph: int(so.reference_axle(jnp.asarray(i), jnp.asarray(ph)))  # noqa: E731
    assert ref([0, 0, 0], [I, I, I]) == 3  # no part yet: wheel b of the head part
    assert ref([1, 0, 0], [F, I, I]) == 3
    assert ref([1, 5, 0], [W, W, I]) == 3  # part before it further back: axle 3 on tread j-1
    assert ref([1, 4, 0], [F, W, I]) == 3
    # Part before it at i = 3: axle 3 tops its vertical module; its wheel a, axle 2.
    assert ref([1, 3, 6], [F, W, W]) == 2
    assert ref([3, 6, 0], [W, W, I]) == 2


def test_sensed_descent_latches_the_first_drop_seen_below_axle_1():
    # Fig. 9(b) on 0.27 m treads (< 2L): by the time wheel c (axle 2) leaves the landing the
    # head is over the step after next and reads both drops; the part must span the first.
    p = params(stairs(direction="down"), operator="sensed", t_start=0.0)
    ground = np.full(N + 1, REST)
    first = ground.copy()
    first[0] = REST + 0.25  # head past the nose, axle 1 still on the landing
    both = ground.copy()
    both[0], both[1:3] = REST + 0.47, AIR  # head over the next step down, axles 1, 2 past the nose
    out = run(p, [ground] * 20 + [first] * 100 + [both] * 10)
    st = out[-1][0]
    assert int(st.slot_phase[0]) == sm.FORMING
    assert abs(float(st.slot_h[0]) - (0.25 - 0.005)) < 0.005
    # Without the first reading the out-of-range drop forms no part.
    late = run(p, [ground] * 20 + [both] * 100)
    assert int(late[-1][0].slot_phase[0]) == sm.IDLE


def test_wheels_cancel_their_modules_pitch_rate():
    """A wheel rolls the ground at r (omega + theta_dot): each is asked for v + r theta_dot
    of the module it rides on (axle k < n on module k + 1, the tail axle on module n)."""
    p = params(stairs(), t_start=0.0)
    ground = np.full(N + 1, REST)
    st = shift.init_state(p, obs(0.0, ground))
    step = jax.jit(shift.shift_step)
    st, c0 = step(p, st, obs(0.0, ground))
    psi = np.zeros(N - 1)
    psi[3] = 0.02  # joint 4 bends by 0.02 rad in one 0.02 s tick: modules 5.. pitch down 1 rad/s
    st, c1 = step(p, st, obs(0.02, ground, psi))
    v = float(st.v)
    theta_dot = np.zeros(N + 1)
    theta_dot[4:] = -1.0  # axle 4 rides on module 5, axles 5..n on modules 6..n
    want = v + DESIGN.wheel_radius * theta_dot
    np.testing.assert_allclose(np.asarray(c1.wheel_speed), np.stack([want, want], 1), atol=1e-5)
    np.testing.assert_allclose(np.asarray(c0.wheel_speed), float(st.v), atol=1e-6)


def test_pipe_riser_is_the_wall_under_the_wheels_outer_faces():
    """Fig. 9(e): the head part is shaped for where the wheels meet the curved wall, not for
    the pipe's lowest line (floor to inner wall, 180 mm)."""
    from models.terrain.families import pipe
    from sweep.sim.controllers.shift import riser_heights
    (h,), down = riser_heights(pipe(), DESIGN)
    R, y = 0.097, 0.5 * (DESIGN.track_width + DESIGN.wheel_width)
    assert not down
    assert np.isclose(h, 0.180 + R - np.sqrt(R**2 - y**2))
    assert 0.21 < h < 0.22


def test_wheel_rate_of_a_module_pitch_that_wraps_at_pi():
    """Module pitches come from arctan2 and jump by 2 pi at +-pi: the rate must not."""
    p = params(stairs(), t_start=0.0)
    ground = np.full(N + 1, REST)

    def at(t, theta1):  # head pitch theta_1 = -alpha for a rotation alpha about +y
        o = obs(t, ground)
        a = -theta1
        return o.replace(head_quat=jnp.array([np.cos(a / 2), 0.0, np.sin(a / 2), 0.0], jnp.float32))

    step = jax.jit(shift.shift_step)
    st = shift.init_state(p, at(0.0, np.pi - 0.01))
    st, _ = step(p, st, at(0.0, np.pi - 0.01))
    st, c = step(p, st, at(0.02, -np.pi + 0.01))  # +0.02 rad across the jump: 1 rad/s
    want = float(st.v) + DESIGN.wheel_radius * 1.0
    np.testing.assert_allclose(np.asarray(c.wheel_speed), want, atol=1e-4)
