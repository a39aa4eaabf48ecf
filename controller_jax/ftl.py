"""Follow-the-leader steering (paper sec. II-D), terrain adaptation (II-E), recovery (II-F).

One pure step ``ftl_step(params, state, obs, cmd) -> (state, Control)`` that jits and vmaps;
every branch is a ``jnp.where``.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from controller_jax import curve as cv
from controller_jax.pytree import pytree_dataclass, static_field
from controller_jax.types import Control, Geometry, Observation
from controller_jax.wheels import speed_limit, wheel_speeds


@pytree_dataclass
class FTLParams:
    """Controller constants; every array leaf may be batched over instances."""

    geometry: Geometry  # l, l_w, joint limits, n (static)
    dt: jax.Array  # control tick [s]
    adapt_duration: jax.Array  # eq. (5) relax time [s] (paper Fig. 8(b): 5 s)
    adapt_speed_scale: jax.Array  # fraction of v kept while relaxed (0: stop and settle)
    auto_adapt: jax.Array  # bool: automatic adaptation trigger on
    effort_threshold: jax.Array  # summed |joint effort| that counts as overload [N m]
    effort_hold: jax.Array  # overload must last this long to trigger [s]
    auto_relax_yaw: jax.Array  # (n,) bool: joints relaxed by the automatic trigger
    auto_relax_pitch: jax.Array  # (n-1,) bool
    auto_wave: jax.Array  # bool: automatic recovery wave on
    stuck_window: jax.Array  # T: no head progress for this long while v > 0 -> stuck [s]
    stuck_min_progress: jax.Array  # head displacement that counts as progress [m]
    wave_amplitude: jax.Array  # sine packet amplitude on kappa_pitch [1/m]
    wave_length: jax.Array  # packet wavelength (= its length, one period) [m]
    wave_speed: jax.Array  # packet speed along the body, tail -> head [m/s]
    roll_rate: jax.Array  # max |dPsi/dt| [rad/s]
    wheel_speed_max: jax.Array  # fastest ground speed a wheel servo reaches [m/s] (inf: none)
    cells_per_link: int = static_field(default=8)
    margin_links: int = static_field(default=4)


@pytree_dataclass
class FTLState:
    curve: cv.Curve  # target curve behind the head (un-rolled)
    s_head: jax.Array  # head arc length travelled [m]
    Psi: jax.Array  # applied rolling angle [rad]
    adapting: jax.Array  # bool: eq. (5) relaxation in progress
    adapt_timer: jax.Array  # relax time left [s]
    relax_yaw: jax.Array  # (n,) bool: joints relaxed in this adaptation
    relax_pitch: jax.Array  # (n-1,) bool
    effort_timer: jax.Array  # how long summed |effort| has been above threshold [s]
    wave_active: jax.Array  # bool
    wave_pos: jax.Array  # backward distance of the packet's head-side end from the head [m]
    anchor_pos: jax.Array  # (3,) head position at the last progress [m]
    stuck_timer: jax.Array  # time since the last progress while driving [s]


@pytree_dataclass
class Command:
    """What an operator (or a script, see operators.py) asks at one tick."""

    kappa_yaw: jax.Array  # head kappa'_y [1/m] (> 0: left)
    kappa_pitch: jax.Array  # head kappa'_p [1/m] (< 0: head up)
    v: jax.Array  # ds_head/dt [m/s]
    Psi: jax.Array  # lateral rolling angle [rad] (eq. 3)
    relax_yaw: jax.Array  # (n,) bool: relax now (manual eq. (5) adaptation, held = longer)
    relax_pitch: jax.Array  # (n-1,) bool
    wave: jax.Array  # bool: start a recovery wave (repeats while held)


def make_params(geometry: Geometry, dt=0.02, **overrides) -> FTLParams:
    """Defaults from the paper where it has them (5 s relax); wave: 2 modules long, one module
    per second, peak |psi| about half the pitch limit."""
    n = geometry.n_modules
    L = geometry.module_length
    lam = 2.0 * L
    f = lambda x: jnp.asarray(x, dtype=jnp.result_type(float))  # noqa: E731
    kw = dict(
        geometry=geometry, dt=f(dt), adapt_duration=f(5.0), adapt_speed_scale=f(0.0),
        auto_adapt=jnp.asarray(False), effort_threshold=f(10.0), effort_hold=f(0.5),
        auto_relax_yaw=jnp.zeros(n, bool), auto_relax_pitch=jnp.ones(n - 1, bool),
        auto_wave=jnp.asarray(False), stuck_window=f(3.0), stuck_min_progress=f(0.02),
        wave_amplitude=0.5 * geometry.pitch_limit * jnp.pi / lam, wave_length=lam,
        wave_speed=f(1.0) * L, roll_rate=f(1.0), wheel_speed_max=f(jnp.inf),
    )
    kw.update({k: _leaf(x) for k, x in overrides.items()})
    return FTLParams(**kw)


def _leaf(x):
    """Overrides as arrays: floats in the default float dtype, bools and ints kept."""
    if isinstance(x, Geometry):
        return x
    x = jnp.asarray(x)
    return x.astype(jnp.result_type(float)) if jnp.issubdtype(x.dtype, jnp.floating) else x


def zero_command(n: int, v=0.0) -> Command:
    f = lambda x: jnp.asarray(x, dtype=jnp.result_type(float))  # noqa: E731
    return Command(f(0.0), f(0.0), f(v), f(0.0), jnp.zeros(n, bool), jnp.zeros(n - 1, bool),
                   jnp.asarray(False))


def init_state(params: FTLParams, head_pos=None) -> FTLState:
    """A straight robot, head at s_head = 0, nothing in progress."""
    g = params.geometry
    n = g.n_modules
    c = cv.straight_curve(g.link_length, n, params.cells_per_link, params.margin_links)
    z = jnp.zeros((), c.kappa_yaw.dtype)
    pos = jnp.zeros(3, z.dtype) if head_pos is None else jnp.asarray(head_pos, z.dtype)
    no = jnp.asarray(False)
    return FTLState(c, z, z, no, z, jnp.zeros(n, bool), jnp.zeros(n - 1, bool), z,
                    no, z, pos, z)


def _adaptation(p: FTLParams, st: FTLState, obs: Observation, cmd: Command):
    """Eq. (5) state machine: returns (adapting, timer, relax masks, ended, effort_timer)."""
    held = jnp.any(cmd.relax_yaw) | jnp.any(cmd.relax_pitch)
    effort = jnp.sum(jnp.abs(obs.effort_yaw)) + jnp.sum(jnp.abs(obs.effort_pitch))
    over = p.auto_adapt & ~st.adapting & (effort > p.effort_threshold)
    effort_timer = jnp.where(over, st.effort_timer + p.dt, 0.0)
    auto = effort_timer >= p.effort_hold - 0.5 * p.dt
    start = ~st.adapting & (held | auto)
    ry = cmd.relax_yaw | jnp.where(start & auto, p.auto_relax_yaw, False)
    rp = cmd.relax_pitch | jnp.where(start & auto, p.auto_relax_pitch, False)
    ry = jnp.where(st.adapting, st.relax_yaw | cmd.relax_yaw, ry)
    rp = jnp.where(st.adapting, st.relax_pitch | cmd.relax_pitch, rp)
    timer = jnp.where(start, p.adapt_duration, st.adapt_timer - p.dt)
    # Ends once the time is up and nothing is held; half a tick absorbs dt round-off.
    ended = st.adapting & (timer <= 0.5 * p.dt) & ~held
    adapting = (st.adapting | start) & ~ended
    effort_timer = jnp.where(start, 0.0, effort_timer)
    return adapting, timer, ry & adapting, rp & adapting, ended, effort_timer


def _recovery(p: FTLParams, st: FTLState, obs: Observation, cmd: Command, adapting, body):
    """Sec. II-F wave trigger and motion; stuck = no head progress for T s while v > 0."""
    moving = p.auto_wave & (cmd.v > 0) & ~adapting & ~st.wave_active
    progressed = jnp.linalg.norm(obs.head_pos - st.anchor_pos) >= p.stuck_min_progress
    reset = progressed | ~moving
    stuck_timer = jnp.where(reset, 0.0, st.stuck_timer + p.dt)
    stuck = stuck_timer >= p.stuck_window - 0.5 * p.dt
    start = ~st.wave_active & ~adapting & (cmd.wave | stuck)
    pos = jnp.where(start, body, st.wave_pos - p.wave_speed * p.dt)
    # Done once the whole packet is ahead of the head; an adaptation cancels it.
    active = (st.wave_active | start) & (pos + p.wave_length > 0.0) & ~adapting
    anchor = jnp.where(reset | stuck, obs.head_pos, st.anchor_pos)
    stuck_timer = jnp.where(stuck, 0.0, stuck_timer)
    return active, pos, anchor, stuck_timer


def ftl_step(params: FTLParams, state: FTLState, obs: Observation, cmd: Command):
    """One control tick: (state, obs, cmd) -> (new state, Control). Pure; jits and vmaps."""
    p, g = params, params.geometry
    n, c = g.n_modules, params.cells_per_link
    l = g.link_length

    dpsi = jnp.clip(cmd.Psi - state.Psi, -p.roll_rate * p.dt, p.roll_rate * p.dt)
    Psi = state.Psi + dpsi

    adapting, timer, ry, rp, ended, effort_timer = _adaptation(p, state, obs, cmd)
    # Eq. (5) after the relax time: restart FTL from the measured posture.
    rebuilt = cv.from_joint_angles(obs.phi, obs.psi, l, Psi, c, p.margin_links)
    curve = jax.tree.map(lambda a, b: jnp.where(ended, a, b), rebuilt, state.curve)

    # The relax window includes its end tick, so the rebuilt targets come out unshifted.
    relaxing = adapting | state.adapting
    v = cmd.v * jnp.where(relaxing, p.adapt_speed_scale, 1.0)
    # The curve moves no faster than the wheels can drive the body along it.
    v = speed_limit(curve, v, g.wheel_offset, p.wheel_speed_max, cmd.kappa_yaw,
                    cmd.kappa_pitch, Psi)
    ds = v * p.dt
    curve = cv.advance(curve, ds, cmd.kappa_yaw, cmd.kappa_pitch)

    active, pos, anchor, stuck_timer = _recovery(p, state, obs, cmd, adapting, n * 2.0 * l)

    phi, psi = cv.joint_angles(curve, Psi)
    starts = l * (2.0 * jnp.arange(1, n) - 1.0)
    wave = cv.packet_integrals(pos, p.wave_amplitude, p.wave_length, starts, 2.0 * l)
    psi = psi - jnp.where(active, wave, 0.0)  # eq. (2): psi_i = -int kappa_p ds
    # Relaxed joints: report the measured angle, so re-enabling them causes no jump.
    phi = jnp.clip(jnp.where(ry, obs.phi, phi), -g.yaw_limit, g.yaw_limit)
    psi = jnp.clip(jnp.where(rp, obs.psi, psi), -g.pitch_limit, g.pitch_limit)

    control = Control(phi=phi, psi=psi, relax_yaw=ry, relax_pitch=rp,
                      wheel_speed=wheel_speeds(curve, v, g.wheel_offset, Psi))
    new = FTLState(curve=curve, s_head=state.s_head + ds, Psi=Psi, adapting=adapting,
                   adapt_timer=jnp.where(adapting, timer, 0.0), relax_yaw=ry, relax_pitch=rp,
                   effort_timer=effort_timer, wave_active=active, wave_pos=pos,
                   anchor_pos=anchor, stuck_timer=stuck_timer)
    return new, control
