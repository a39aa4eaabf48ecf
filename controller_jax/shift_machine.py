"""Connecting-part slots of the stair controller: sensing, start conditions, pitch targets.

A robot on stairs carries up to ``K`` connecting parts at once (its 1.63 m spans several
steps). Each is a *slot* with a fixed-size record: its front module ``i`` (modules i, i+1
form the part, paper III-A), its riser height ``h``, its phase and the start time of that
phase. Slots never share a module while waiting (condition 1, III-B), so their pitch
contributions are added: each one bends only the joints around its own two modules.

Indices follow types.py: axle k = 0..n, pitch joint k = 1..n-1 is ``psi[k - 1]``.
Wheel a = axle i-1, b = axle i+2, c = axle i+1 (descent trigger, III-E).
"""
from __future__ import annotations

import jax.numpy as jnp

from controller_jax.shift_geometry import cam, shift_down_angles, shift_up_angles
from controller_jax.shift_limits import limit_shift_angles

# Slot phases.
IDLE, FORMING, WAITING, SHIFTING, UNFORMING = 0, 1, 2, 3, 4
# Why the climb ended, the controller's view (same codes as sweep.metrics.Outcome).
RUNNING, SUCCESS, STUCK, FELL, JOINT_LIMIT, TORQUE_SATURATED, TIMEOUT = 0, 1, 2, 3, 4, 5, 7


def module_pitch(head_quat, psi):
    """(n,) head-ward pitch theta_k of module k = 1..n above the horizontal [rad].

    Module 1 from the head IMU (yaw joints at zero), then theta_{k+1} = theta_k - psi_k.
    """
    w, x, y, z = head_quat[0], head_quat[1], head_quat[2], head_quat[3]
    theta1 = jnp.arctan2(2.0 * (x * z - w * y), 1.0 - 2.0 * (y * y + z * z))
    return theta1 - jnp.concatenate([jnp.zeros(1, psi.dtype), jnp.cumsum(psi)])


def sensor_tilt(theta):
    """(n+1,) pitch of each axle's bottom sensor: axle k < n sits on module k+1, n on n."""
    return jnp.concatenate([theta, theta[-1:]])


def axle_heights(theta, L):
    """(n+1,) axle heights relative to the head axle, from module pitches (sagittal FK)."""
    drop = L * jnp.sin(theta)  # z_{k-1} - z_k over module k
    return -jnp.concatenate([jnp.zeros(1, theta.dtype), jnp.cumsum(drop)])


def clearance(bottom_range, tilt, sensor_depth):
    """(n+1,) vertical distance axle centre -> ground under the ray, (rho + e) cos(tilt).

    The ray starts ``e`` below the axle along the module's -z and tilts with the module;
    NaN where the ray saw nothing.
    """
    c = (bottom_range + sensor_depth) * jnp.cos(tilt)
    return jnp.where(bottom_range >= 0.0, c, jnp.nan)


def on_tread(bottom_range, tilt, sensor_depth, r, margin):
    """(n+1,) bool: the axle's wheels stand on a tread (reading within margin of rest).

    Two-sided, so a ray along a vertical module (cos ~ 0) or hitting a riser close by is
    never taken for a tread.
    """
    c = clearance(bottom_range, tilt, sensor_depth)
    return jnp.abs(c - r) < margin


def debounce(count, cond, cap=1000):
    """Consecutive-tick counter of ``cond`` (reset on a miss)."""
    return jnp.where(cond, jnp.minimum(count + 1, cap), 0)


def _pad_true(x, n_extra):
    return jnp.concatenate([x, jnp.ones(n_extra, bool)])


def start_condition(slot_i, phase, on_db, off_db, down, a_on=None):
    """(K,) bool: a waiting slot may start its shift (III-B up; III-E down).

    up: module b not a connecting part (no slot within 2 behind), wheels a and b on a
    tread. down: the same for a', b' plus wheel c off the tread. A wheel beyond the tail
    (b, c of the last modules) does not exist and does not block.
    """
    n1 = on_db.shape[0]
    on = _pad_true(on_db, 3)
    off = _pad_true(off_db, 3)
    active = phase != IDLE
    behind = slot_i[None, :] - slot_i[:, None]  # [s, s']: i_{s'} - i_s
    blocked = jnp.any(active[None, :] & (behind >= 1) & (behind <= 2), axis=1)
    a = jnp.clip(slot_i - 1, 0, n1 + 2)
    b = jnp.clip(slot_i + 2, 0, n1 + 2)
    c = jnp.clip(slot_i + 1, 0, n1 + 2)
    a_ok = on[a] if a_on is None else a_on
    ok = a_ok & on[b] & ~blocked
    return (phase == WAITING) & ok & jnp.where(down, off[c], True)


def slot_angles(L, h, phase, t_tilde, down, psi_L):
    """(K, 5) [psi_{i-2} .. psi_{i+2}] of each slot and whether they are exact (App. A).

    Waiting: the shape at t~ = 0; shifting: eqs. (6)-(10) at the cam; forming (head
    slot): from straight to the t~ = 0 shape along the cam; unforming: back.
    """
    tt = jnp.where(phase == SHIFTING, t_tilde, 0.0)
    up4 = shift_up_angles(L, h, tt)
    dn4 = shift_down_angles(L, h, tt)
    up5, exact = limit_shift_angles(L, up4, psi_L)
    dn5 = jnp.clip(jnp.concatenate([jnp.zeros_like(dn4[..., :1]), dn4], -1), -psi_L, psi_L)
    ang = jnp.where(down, dn5, up5)
    exact = jnp.where(down, jnp.all(jnp.abs(dn4) <= psi_L, -1), exact)
    scale = jnp.select([phase == FORMING, phase == UNFORMING, phase == IDLE],
                       [cam(t_tilde), 1.0 - cam(t_tilde), 0.0], 1.0)
    return ang * scale[:, None], exact | (phase != SHIFTING)


def compose_pitch(n, slot_i, slot_ang):
    """(n-1,) pitch targets: each slot's 5 angles added at joints i-2..i+2 (others dropped)."""
    joints = slot_i[:, None] + jnp.arange(-2, 3)[None, :]  # paper joint numbers
    valid = (joints >= 1) & (joints <= n - 1)
    idx = jnp.clip(joints - 1, 0, n - 2)
    return jnp.zeros(n - 1, slot_ang.dtype).at[idx.ravel()].add(
        jnp.where(valid, slot_ang, 0.0).ravel())


def riser_reach(bottom_range, tilt, sensor_depth):
    """(n+1,) horizontal distance axle centre -> surface under the ray, (rho + e) |sin(tilt)|;
    NaN where the ray saw nothing. On a vertical module the ray looks along the ground."""
    c = (bottom_range + sensor_depth) * jnp.abs(jnp.sin(tilt))
    return jnp.where(bottom_range >= 0.0, c, jnp.nan)


def a_wheel_on(slot_i, on_db, tilt, reach, r, margin):
    """(K,) wheel a on tread j for the climb's condition 2 (III-B).

    Its sensor rides on module i, the inclined module of the part. Where that module is
    steep (|cos| < 0.5, risers near 2L) the ray looks along the tread from above it and
    reads "tread" long before wheel a is over it. Then the contact that defines Delta_a
    decides (III-C, Fig. 6): driving forward, the first contact with the stair is the
    vertical module i+1 on the riser or the nose on module i, and at that contact wheel a
    is w - Delta_a >= 0 over tread j whenever h <= h_max (Fig. 6(c)). Axle i's ray rides on
    that vertical module and looks at the riser: a is on when it reads Delta_a = r (Fig.
    6(b)) within margin.
    """
    n1 = on_db.shape[0]
    a = jnp.clip(slot_i - 1, 0, n1 - 1)
    k = jnp.clip(slot_i, 0, n1 - 1)
    steep = jnp.abs(jnp.cos(tilt[a])) < 0.5
    vertical = jnp.abs(jnp.cos(tilt[k])) < 0.5
    touch = vertical & (jnp.abs(reach[k] - r) < margin)
    return jnp.where(steep, touch, on_db[a])


def head_raise(slot_i, phase, t_tilde, raise_prev, next_stage, step):
    """Raise of the head module (0..1; the angle is cam(w) pi/2 at pitch joint 1).

    While the part of the riser the head has just climbed waits or shifts at i = 2, module 1
    (its module i-1) lies on that tread ahead of wheel a = axle 1; on a tread shorter than
    2L + w + r over two steps the head meets the next riser before wheel b of that part is
    on its tread, and the pushed head lifts wheel a (deadlock). The operator raises the head
    towards the next riser (Fig. 4, third command): module 1 pitches up about axle 1 to the
    vertical, which keeps a, b and d_c (III-A: the shape outside a and b is free) and takes
    L of tread less. It ramps up over t_psi once the part is at i = 2 and a next stage
    exists, and folds back along the cam while the new head part forms (so the sum of the
    two is smooth); no next stage or no part at i = 2: it ramps down.
    """
    at2 = jnp.any(((phase == WAITING) | (phase == SHIFTING)) & (slot_i == 2))
    head = (phase != IDLE) & (slot_i == 1)
    forming = (phase == FORMING) & (slot_i == 1)
    target = jnp.where(at2 & next_stage & ~jnp.any(head), 1.0, 0.0)
    w = raise_prev + jnp.clip(target - raise_prev, -step, step)
    fold = jnp.min(jnp.where(forming, 1.0 - jnp.clip(t_tilde, 0.0, 1.0), 1.0))
    return jnp.where(jnp.any(forming), jnp.minimum(raise_prev, fold), w)


def descent_wheels_on(slot_i, phase, h, on_db, tilt, z, margin, rolled_off=None):
    """(n+1,) bool: each axle on a tread for the descent's conditions (III-E, 2), from the
    bottom sensors where they see the ground and from proprioception where they cannot.

    A sensor rides on module k+1 of its axle k; on a vertical module (|cos| < 0.5) its ray
    runs along the riser. In the descent shape of a part at i that is module i, whose
    bottom axle is wheel a' = i-1, on the lower tread. When the parts sit three modules
    apart, b' = axle i+2 of one part is a' of the part behind it, so its sensor is blind
    too. Wheel a' of a part then counts as on its tread when the body's own shape (IMU and
    joint angles, ``z``) puts it at a tread that is known from another wheel:

    * h below wheel b' (on the upper tread, sensed or itself a' of the part behind); where
      b' is beyond the tail, h below wheel c, the last wheel on the upper tread (it is
      there until the trigger, condition 3, fires as c rolls off the nose);
    * level with axle i-2 ahead of it on the lower tread (module i-1 lies on it), sensed,
      or ``rolled_off``: past that tread's nose by less than a module of travel (axle i-2
      is wheel c of the part ahead, and its leaving is that part's trigger; a' is L behind
      it on the same tread, so it is still there).

    The parts are resolved from the tail (K passes), so a blind b' takes its part's a'.
    """
    n1 = on_db.shape[0]
    n = n1 - 1
    steep = jnp.abs(jnp.cos(tilt)) < 0.5
    sees = on_db & ~steep
    active = phase != IDLE
    a = slot_i - 1
    b, c, ahead = slot_i + 2, slot_i + 1, slot_i - 2
    ac, bc, cc, hc = (jnp.clip(x, 0, n) for x in (a, b, c, ahead))
    has_b, has_c = b <= n, c <= n
    ref = jnp.where(has_b, bc, cc)
    ref_fk = (has_b | has_c) & (jnp.abs(z[ref] - z[ac] - h) < margin)
    was_on = sees if rolled_off is None else sees | rolled_off
    level = (ahead >= 0) & was_on[hc] & (jnp.abs(z[ac] - z[hc]) < margin)
    candidate = active & (a >= 0) & steep[ac]
    on = sees
    for _ in range(slot_i.shape[0]):
        ref_on = jnp.where(has_b, on[bc], True)
        ok = candidate & ((ref_fk & ref_on) | level)
        on = on | jnp.zeros(n1, bool).at[ac].max(ok)
    return on
