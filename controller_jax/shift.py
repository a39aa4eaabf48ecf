"""Semiautonomous stair climbing (paper sec. III, Fig. 4): params, state, one pure step.

``shift_step(params, state, obs) -> (state, Control)`` jits and vmaps; every branch is a
``jnp.where``. Each connecting part is a slot (shift_machine.py) that walks through
FORMING (head slot only) -> WAITING -> SHIFTING -> WAITING at i+1 -> ... -> IDLE past the
tail. The wheels drive at the operator's speed, at Delta_L / t_psi (eq. 12) while any
slot shifts, and stop while the descending head folds down. Yaw joints stay at zero.
While the last part climbed holds modules 2-3 and a next riser exists, the head module is
raised to the vertical (shift_machine.head_raise), so short treads hold the head.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from controller_jax import shift_machine as sm
from controller_jax import shift_operator as so
from controller_jax.pytree import pytree_dataclass
from controller_jax.shift_descent import descent_forward
from controller_jax.shift_stairs import highest_riser, sensor_lead
from controller_jax.types import Control, Geometry, Observation

MAX_STAGES = 16  # given riser heights are padded to this (fixed shape, no retracing)


@pytree_dataclass
class ShiftParams:
    """Controller constants; every array leaf may be batched over instances."""

    geometry: Geometry
    dt: jax.Array  # control tick [s]
    v: jax.Array  # propulsion speed (operator) [m/s]
    t_start: jax.Array  # the operator starts [s]
    t_psi: jax.Array  # duration of one shift (eq. 10) [s]
    delta_L_slip: jax.Array  # Delta_L's allowance for wheel slip, every shift (III-D) [m]
    trigger_offset: jax.Array  # descent: wheel c this far past the nose (III-E) [m]
    down: jax.Array  # bool: climbing down
    sensed: jax.Array  # bool: operator mode 'sensed' (else 'given')
    heights: jax.Array  # (MAX_STAGES,) given riser heights in the order met [m]
    n_stages: jax.Array  # int: how many of them
    h_probe: jax.Array  # sensed, up: head raised this high before a riser is seen [m]
    head_clearance: jax.Array  # the head is set this much above the estimated tread [m]
    sensor_depth: jax.Array  # e: sensor origin below the axle [m] (rest reading r - e)
    body_below: jax.Array  # bottom face under the axle line [m] (descent Delta_L)
    ground_margin: jax.Array  # |vertical reading - r| below this: on a tread [m]
    debounce: jax.Array  # int: consecutive ticks a wheel condition must hold
    est_tol: jax.Array  # sensed: band a reading's average must hold to count as settled [m]
    est_ticks: jax.Array  # int: descent: ticks the drop's fast and slow averages must agree
    no_stage_distance: jax.Array  # sensed: no riser for this travel -> no next stage [m]
    probe_block_time: jax.Array  # sensed: the probe held at stall this long -> no next stage [s]
    stuck_time: jax.Array  # no slot event for this long -> STUCK [s]
    sat_time: jax.Array  # a pitch servo saturated this long with no event -> TORQUE [s]
    stall_torque: jax.Array  # pitch servo stall torque [N m]
    roll_limit: jax.Array  # |sin roll| of the head above this -> FELL
    t_max: jax.Array  # TIMEOUT after this [s]


@pytree_dataclass
class ShiftState:
    slot_i: jax.Array  # (K,) int: front module i of each connecting part
    slot_phase: jax.Array  # (K,) int: IDLE, FORMING, WAITING, SHIFTING, UNFORMING
    slot_t0: jax.Array  # (K,) start of the current phase [s]
    slot_h: jax.Array  # (K,) riser height h_j spanned [m]
    slot_dl: jax.Array  # (K,) Delta_L of the current shift [m]
    on_count: jax.Array  # (n+1,) int: ticks each axle has been on a tread
    off_count: jax.Array  # (n+1,) int: ticks each axle has been off
    stage: jax.Array  # int: head slots formed for a riser so far
    op: so.OperatorState
    s: jax.Array  # commanded travel [m]
    t_event: jax.Array  # last slot phase change [s]
    sat_t: jax.Array  # time a pitch servo has been saturated [s]
    reason: jax.Array  # int: RUNNING or why the climb ended (shift_machine codes)
    n_shifts: jax.Array  # int: shifts completed
    v: jax.Array  # commanded forward speed [m/s]
    head_up: jax.Array  # raise of the head module towards the next riser, 0..1
    theta: jax.Array  # (n,) module pitches seen last tick [rad] (wheel speeds)
    s_off: jax.Array  # (n+1,) commanded travel s when each axle last left a tread [m]


def n_slots(n_modules: int) -> int:
    return n_modules // 2 + 1


def init_state(params: ShiftParams, obs: Observation) -> ShiftState:
    n = params.geometry.n_modules
    K = n_slots(n)
    f = jnp.zeros((), jnp.result_type(float))
    zi = jnp.zeros(K, jnp.int32)
    return ShiftState(zi, zi, jnp.zeros(K, f.dtype), jnp.zeros(K, f.dtype),
                      jnp.zeros(K, f.dtype), jnp.zeros(n + 1, jnp.int32),
                      jnp.zeros(n + 1, jnp.int32), jnp.int32(0), so.init_operator(f.dtype),
                      f, jnp.asarray(obs.t, f.dtype), f, jnp.int32(sm.RUNNING), jnp.int32(0), f, f,
                      sm.module_pitch(obs.head_quat, obs.psi).astype(f.dtype),
                      jnp.zeros(n + 1, f.dtype))


def _wheels(p: ShiftParams, st: ShiftState, obs: Observation, theta):
    g = p.geometry
    tilt = sm.sensor_tilt(theta)
    on = sm.on_tread(obs.bottom_range, tilt, p.sensor_depth, g.wheel_radius, p.ground_margin)
    on_count, off_count = sm.debounce(st.on_count, on), sm.debounce(st.off_count, ~on)
    return on_count, off_count, on_count >= p.debounce, off_count >= p.debounce


def _part_height(p, h):
    """Height a head part is shaped for: the riser plus the head clearance, but never past
    the highest riser whose tread wheel a can reach (Fig. 6(c)): above it the clearance
    alone would put the body on the nose before wheel a is over the tread."""
    g = p.geometry
    h_max = highest_riser(g.module_length, g.wheel_radius, p.body_below)
    return jnp.minimum(h + p.head_clearance, jnp.maximum(h, h_max))


def _head_slot(p, st, obs, op, off_db, t, running):
    """Operator: form a new head slot (i = 1) when modules 1, 2 are free and a stage is next.

    Sensed, up: the first head part is raised to the probe height; a later one starts at
    the riser last measured (V-B, Fig. 9(d): "the operator only had to adjust the riser
    height for the first stair"), and the sensor corrects it if the next riser differs."""
    active = st.slot_phase != sm.IDLE
    free = ~jnp.any(active & (st.slot_i <= 2))
    L = p.geometry.module_length
    drop = op.drop  # latched (shift_operator.update_drop)
    given_next = st.stage < p.n_stages
    h_given = p.heights[jnp.clip(st.stage, 0, MAX_STAGES - 1)]
    up_go = jnp.where(p.sensed, ~op.no_stage, given_next)
    down_go = off_db[2] & jnp.where(p.sensed, so.riser_in_range(drop, L), given_next)
    go = running & free & (t >= p.t_start) & jnp.where(p.down, down_go, up_go)
    h_sensed = jnp.where(op.h_last > 0.0, _part_height(p, op.h_last), p.h_probe)
    h_up = jnp.where(p.sensed, h_sensed, _part_height(p, h_given))
    h_dn = jnp.where(p.sensed, drop, h_given) - p.head_clearance
    return go, jnp.where(p.down, h_dn, h_up)


def shift_step(params: ShiftParams, state: ShiftState, obs: Observation):
    """One control tick: (state, obs) -> (new state, Control). Pure; jits and vmaps."""
    p, g, st = params, params.geometry, state
    n, L, r = g.n_modules, g.module_length, g.wheel_radius
    t = jnp.asarray(obs.t, st.slot_t0.dtype)
    running = st.reason == sm.RUNNING
    theta = sm.module_pitch(obs.head_quat, obs.psi)
    on_count, off_count, on_db, off_db = _wheels(p, st, obs, theta)

    # Operator estimate from the head's sensor (used by 'sensed').
    gh = so.head_ground(obs, theta, L, r, p.sensor_depth, so.reference_axle(st.slot_i, st.slot_phase))
    op = so.update_estimate(st.op, gh, p.est_tol, st.v * p.dt, theta[0])

    i, ph, t0, h, dl = st.slot_i, st.slot_phase, st.slot_t0, st.slot_h, st.slot_dl
    tt = (t - t0) / p.t_psi
    done = tt >= 1.0

    # Phase ends: forming -> waiting; shifting -> waiting one module back (or off the
    # tail); unforming -> idle.
    formed = (ph == sm.FORMING) & done
    shifted = (ph == sm.SHIFTING) & done
    unformed = (ph == sm.UNFORMING) & done
    i = jnp.where(shifted, i + 1, i)
    past_tail = i > n
    ph = jnp.select([formed, shifted & ~past_tail, shifted & past_tail, unformed],
                    [sm.WAITING, sm.WAITING, sm.IDLE, sm.IDLE], ph)
    t0 = jnp.where(formed | shifted | unformed, t, t0)

    # Sensed, up: settle the head slot's height on the riser seen under the head. With a
    # riser already measured the head part stands in its shape, and only a ray that looks
    # down at the tread counts (a steep head module's ray reads risers and treads beyond).
    head = (ph == sm.WAITING) & (i == 1) & ~p.down & p.sensed & ~op.locked
    ray_down = jnp.abs(jnp.cos(theta[0])) >= 0.5
    # Settled: held within est_tol while a reading on a riser face would have moved by
    # twice that (so.update_estimate).
    seen = ((op.stable >= 2.0 * p.est_tol) & so.riser_in_range(op.g_fast, L)
            & (ray_down | (op.h_last <= 0.0)))
    h = jnp.where(head & seen, _part_height(p, op.g_fast), h)
    op = op.replace(locked=op.locked | jnp.any(head & seen),
                    h_last=jnp.where(jnp.any(head & seen), op.g_fast, op.h_last))
    probing = jnp.any(head) & ~jnp.any(head & seen)
    probe_s = jnp.where(probing, op.probe_s + st.v * p.dt, 0.0)
    # A probe part whose joints stay at stall while it rises or waits meets something above
    # it (inside a pipe, the ceiling): there is no riser to climb there.
    probe = (i == 1) & ((ph == sm.FORMING) | (ph == sm.WAITING)) & ~p.down & p.sensed & ~op.locked
    held = jnp.any(probe) & jnp.any(jnp.abs(obs.effort_pitch[:2]) > 0.95 * p.stall_torque)
    block_t = jnp.where(held, op.block_t + p.dt, 0.0)
    give_up = (probing & (probe_s > p.no_stage_distance)) | (block_t > p.probe_block_time)
    ph = jnp.where(probe & give_up, sm.UNFORMING, ph)
    t0 = jnp.where(probe & give_up, t, t0)
    op = op.replace(probe_s=probe_s, block_t=block_t, no_stage=op.no_stage | give_up)

    # Start conditions (III-B, III-E) and each shift's Delta_L (eq. 12; III-E).
    tilt, z, fk_margin = sm.sensor_tilt(theta), sm.axle_heights(theta, L), p.ground_margin + p.head_clearance
    reach = sm.riser_reach(obs.bottom_range, tilt, p.sensor_depth)
    a_on = sm.a_wheel_on(i, on_db, tilt, reach, r, fk_margin)
    # Descent: a', b' also from proprioception where their sensors look along a riser. An
    # axle that rolled off a nose less than L - r of travel ago leaves the one L behind it
    # on that tread (descent_wheels_on).
    s_off = jnp.where(off_count == 1, st.s, st.s_off)
    rolled_off = (off_count > 0) & (st.s - s_off < L - r)
    on_dn = sm.descent_wheels_on(i, ph, h, on_db, tilt, z, fk_margin, rolled_off)
    a_dn = on_dn[jnp.clip(i - 1, 0, n)]
    # Sensed, down: the next drop, read below axle 1 while it is on its tread and no head
    # part holds it (forming or waiting at i = 1, axle 1 is the top of the vertical module).
    g1 = so.head_ground(obs, theta, L, r, p.sensor_depth, 1)
    head_part = jnp.any((ph != sm.IDLE) & (i == 1))
    op = so.update_drop(op, g1, on_dn[1] & ~head_part & p.down, p.est_tol, p.est_ticks, L)
    start = sm.start_condition(i, ph, jnp.where(p.down, on_dn, on_db), off_db, p.down,
                               jnp.where(p.down, a_dn, a_on)) & running
    # Down: wheel c may be past the nose when the shift starts (condition 1 held it while
    # the robot drove on); III-E's clearance is taken from where c really is.
    past = jnp.maximum(st.s - s_off[jnp.clip(i + 1, 0, n)], 0.0)
    dl_down = jax.vmap(descent_forward, (None, None, None, 0, 0, None))(
        L, r, p.body_below, h, p.trigger_offset + past, 32)
    # Delta_L (eq. 12). Up: the slip allowance (III-D) on top of the lead of wheel a's
    # sensor, so a ends over its tread. Down: III-E's clearance of the step, at least the
    # allowance; no more, as wheel a' must stay on a lower tread of L + Delta_a.
    dl_up = sensor_lead(L, r, h, fk_margin) + p.delta_L_slip
    dl = jnp.where(start, jnp.where(p.down, jnp.maximum(p.delta_L_slip, dl_down), dl_up), dl)
    ph = jnp.where(start, sm.SHIFTING, ph)
    t0 = jnp.where(start, t, t0)

    # New head slot in the first idle record.
    go, h_new = _head_slot(p, st.replace(slot_i=i, slot_phase=ph), obs, op, off_db, t, running)
    k = jnp.argmax(ph == sm.IDLE)
    new = go & (ph[k] == sm.IDLE) & (jnp.arange(i.shape[0]) == k)
    i = jnp.where(new, 1, i)
    ph = jnp.where(new, sm.FORMING, ph)
    t0 = jnp.where(new, t, t0)
    h = jnp.where(new, h_new, h)
    op = op.replace(locked=jnp.where(jnp.any(new), False, op.locked),
                    drop=jnp.where(jnp.any(new), 0.0, op.drop),
                    d_stable=jnp.where(jnp.any(new), 0, op.d_stable))
    stage = st.stage + jnp.any(new).astype(jnp.int32)

    # Pitch targets from every slot (eqs. 6-10, App. A), never beyond the limit.
    tt = jnp.clip((t - t0) / p.t_psi, 0.0, 1.0)
    ang, exact = sm.slot_angles(L, h, ph, tt, p.down, g.pitch_limit)
    # Head raised towards the next riser while the last part holds modules 2-3 (III-A, Fig. 4).
    next_stage = jnp.where(p.sensed, ~op.no_stage, stage < p.n_stages) & ~p.down & running
    head_up = sm.head_raise(i, ph, tt, st.head_up, next_stage, p.dt / p.t_psi)
    raise_psi = 0.5 * jnp.pi * sm.cam(head_up)
    psi = sm.compose_pitch(n, i, ang).at[0].add(raise_psi)
    psi = jnp.clip(psi, -g.pitch_limit, g.pitch_limit)

    # Speed: operator's v, eq. (12) while shifting, zero while the descending head folds.
    shifting = ph == sm.SHIFTING
    v_shift = jnp.min(jnp.where(shifting, dl / p.t_psi, jnp.inf))
    folding = p.down & jnp.any(ph == sm.FORMING)
    v = jnp.where(jnp.any(shifting), v_shift, jnp.where(folding, 0.0, p.v))
    v = jnp.where((t < p.t_start) | ~((st.reason == sm.RUNNING) | (st.reason == sm.SUCCESS)),
                  0.0, v)

    # Why the climb ends (the controller's own view; physics decides the episode).
    event = jnp.any(formed | shifted | unformed | start | new)
    t_event = jnp.where(event, t, st.t_event)
    sat = jnp.any(jnp.abs(obs.effort_pitch) > 0.95 * p.stall_torque)
    sat_t = jnp.where(sat & ~event, st.sat_t + p.dt, 0.0)
    w, x, y, z = obs.head_quat[0], obs.head_quat[1], obs.head_quat[2], obs.head_quat[3]
    rolled = jnp.abs(2.0 * (y * z + w * x)) > p.roll_limit
    at_limit = jnp.any(jnp.abs(obs.psi) > g.pitch_limit - jnp.radians(1.0))
    stuck_limit = jnp.any(shifting & ~exact) & at_limit
    idle = ~jnp.any(ph != sm.IDLE)
    finished = idle & (stage > 0) & jnp.where(p.sensed, op.no_stage | p.down, stage >= p.n_stages)
    finished = finished & jnp.where(p.down & p.sensed, t - t_event > p.no_stage_distance / p.v, True)
    stalled = t - t_event > p.stuck_time
    verdict = jnp.select(
        [rolled, finished, stalled & stuck_limit, sat_t > p.sat_time, stalled, t > p.t_max],
        [sm.FELL, sm.SUCCESS, sm.JOINT_LIMIT, sm.TORQUE_SATURATED, sm.STUCK, sm.TIMEOUT],
        sm.RUNNING)
    reason = jnp.where(running, verdict, st.reason).astype(jnp.int32)

    # The wheels turn on their modules, which pitch by whole quarter turns in a shift: a
    # wheel rolls the ground at r (omega + theta_dot) for a joint speed omega, so each one
    # is asked for v + r theta_dot of its module, and the robot advances at v (eq. 12).
    d_theta = theta - st.theta.astype(theta.dtype)
    # arctan2 jumps by 2 pi at +-pi; unwrap only there, so every other tick is bit for bit
    d_theta = jnp.where(jnp.abs(d_theta) > jnp.pi, d_theta - jnp.sign(d_theta) * 2.0 * jnp.pi,
                        d_theta)
    theta_dot = sm.sensor_tilt(d_theta) / p.dt
    wheel = (v + r * theta_dot).astype(psi.dtype)
    ctrl = Control(phi=jnp.zeros(n, psi.dtype), psi=psi, relax_yaw=jnp.zeros(n, bool),
                   relax_pitch=jnp.zeros(n - 1, bool),
                   wheel_speed=jnp.broadcast_to(wheel[:, None], (n + 1, 2)))
    new_state = ShiftState(i, ph, t0, h, dl, on_count, off_count, stage, op, st.s + v * p.dt,
                           t_event, sat_t, reason, st.n_shifts + jnp.sum(shifted), v,
                           head_up, theta.astype(st.theta.dtype), s_off)
    return new_state, ctrl
