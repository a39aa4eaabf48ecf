"""Eq. (11), Delta_a and the highest riser (Fig. 6), the descent's Delta_L (III-E).

The closed forms are checked against a brute-force clearance of the body model (wheel
discs and bottom faces, controller_jax/shift_clearance.py) placed by forward kinematics.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from controller_jax import shift_descent as sd
from controller_jax import shift_geometry as sg
from controller_jax import shift_stairs as ss
from controller_jax.shift_clearance import step_clearance

L, R = 0.181, 0.050  # Table I
BODIES = [0.0, 0.015, 0.035]  # belly below the axle; 0.035: models/robot default capsule
TOL = 1e-9
# Jitted once each: op-by-op dispatch would compile every primitive and dominate the time.
delta_a, climbable, highest_riser = map(jax.jit, (ss.delta_a, ss.climbable, ss.highest_riser))


def start_shape(h, gap):
    """The climb's start shape with its vertical module (i+1) ``gap`` behind the riser at 0."""
    angles = sg.shift_up_angles(L, h, 0.0)
    return sg.shift_chain(L, angles, (-gap - L, R))


@jax.jit
@jax.vmap
def start_clearance(h, gap, e):
    return step_clearance(start_shape(h, gap), R, e, 0.0, h)


@jax.jit
@jax.vmap
def climb_clearance(h, e):
    """Worst clearance over the climb at Delta_L = 0, started at first contact."""
    t = jnp.linspace(0.0, 1.0, 401)
    ax = sg.shift_chain(L, sg.shift_up_angles(L, h, t), (-delta_a(L, R, e, h) - L, R))
    return step_clearance(ax, R, e, 0.0, h).min()


@jax.jit
@jax.vmap
def descent_clearance(h, e, delta_l, offset):
    """Worst clearance over the descent (1001 samples of t~)."""
    ax = sd.descent_axles(L, R, h, jnp.linspace(0.0, 1.0, 1001), delta_l, offset)
    return step_clearance(ax, R, e, 0.0, h, up_dir=-1.0, n_samples=33).min()


@jax.jit
@jax.vmap
def descent_forward(h, e, offset):
    return sd.descent_forward(L, R, e, h, offset)


def grid(e, n=9):
    return np.linspace(L, float(highest_riser(L, R, e)), n)


@pytest.mark.parametrize("e", BODIES)
def test_delta_a_is_the_first_contact_when_driving_forward(e):
    with jax.enable_x64(True):
        h = np.linspace(L, 2 * L, 11)
        da = np.asarray(delta_a(L, R, e, h))
        ee = np.full_like(h, e)
        for extra in (0.0, 1e-4, 0.05):  # at and behind Delta_a: no overlap
            assert np.asarray(start_clearance(h, da + extra, ee)).min() >= -TOL
        assert np.asarray(start_clearance(h, da - 1e-4, ee)).max() < -1e-6


@pytest.mark.parametrize("e", BODIES)
def test_delta_a_shape_over_the_riser_range(e):
    h = np.linspace(L, 2 * L, 201)
    da = np.asarray(delta_a(L, R, e, h))
    assert np.all(da >= R - 1e-7)
    np.testing.assert_allclose(da[[0, -1]], R, rtol=1e-5)  # wheel on the riser, Fig. 6(b)
    assert da.max() > R + 0.02  # mid risers: the nose meets module i's bottom, Fig. 6(a)
    # One hump: rising, then falling (no second rise) as module i steepens.
    peak = int(np.argmax(da))
    assert np.all(np.diff(da[: peak + 1]) >= -1e-7) and np.all(np.diff(da[peak:]) <= 1e-7)
    # A lower belly (larger e) meets the nose earlier: Delta_a grows with e.
    assert np.all(np.asarray(delta_a(L, R, e + 0.005, h)) >= da - 1e-7)


@pytest.mark.parametrize("e", BODIES)
def test_eq_11_tread_condition(e):
    h = grid(e).astype(np.float32)
    da = np.asarray(delta_a(L, R, e, h))
    assert np.asarray(climbable(L, R, e, h, 0.6)[0]).all()  # generous tread
    ok, margin = map(np.asarray, climbable(L, R, e, h, L + da - 1e-3))
    assert not ok.any() and (margin < 0.0).all()
    ok, margin = map(np.asarray, climbable(L, R, e, h, L + da + 1e-3))
    assert ok.all()
    np.testing.assert_allclose(margin, 1e-3, atol=1e-6)
    # Eq. (11) is where wheel b sits: L + Delta_a behind the riser at first contact.
    ax = np.asarray(jax.jit(jax.vmap(start_shape))(h, da))
    np.testing.assert_allclose(-ax[:, 5, 0], L + da, atol=1e-6)


@pytest.mark.parametrize("e", BODIES)
def test_highest_riser_is_where_wheel_a_stops_reaching_the_tread(e):
    h_max = float(highest_riser(L, R, e))
    assert L < h_max < 2 * L
    for h, above in ((h_max - 1e-4, True), (h_max + 1e-4, False)):
        # Wheel a (row 2) at first contact: over tread j (x > 0) or not.
        assert (float(jax.jit(start_shape)(h, delta_a(L, R, e, h))[2, 0]) > 0.0) == above
        assert bool(climbable(L, R, e, h, 1.0)[0]) == above
    assert not bool(climbable(L, R, e, 0.9 * L, 1.0)[0])  # below the two-module range


def test_paper_stairs_are_climbable_with_a_shallow_belly():
    # Table III: 350 mm rise, 250 mm tread, climbed at 54.5 deg; Fig. 9(a), 9(d) stairs.
    for h, d in ((0.350, 0.250), (0.250, 0.270), (0.220, 0.300), (0.185, 0.255)):
        assert bool(climbable(L, R, 0.015, h, d)[0]), (h, d)
    # A 70 mm capsule centred on the axles (e = 35 mm) rests on the nose of a 350 mm riser.
    assert float(highest_riser(L, R, 0.035)) < 0.350
    np.testing.assert_allclose(highest_riser(L, R, 0.0), L + np.sqrt(L**2 - R**2), rtol=1e-6)


def test_climb_at_zero_forward_speed_stays_off_the_step():
    with jax.enable_x64(True):
        h = np.concatenate([grid(e, 5) for e in BODIES])
        e = np.repeat(BODIES, 5)
        assert np.asarray(climb_clearance(h, e)).min() >= -TOL


@pytest.mark.parametrize("e", BODIES)
def test_descent_forward_distance_clears_the_step(e):
    with jax.enable_x64(True):
        h = grid(e, 6)
        ee, zero = np.full_like(h, e), np.zeros_like(h)
        dl = np.asarray(descent_forward(h, ee, zero))
        assert np.all(dl >= np.asarray(jax.jit(sd.descent_forward_end)(L, R, e, h)) - 1e-12)
        assert np.all(np.diff(dl) >= 0.0)  # higher risers need more
        worst = lambda dl, offset: np.asarray(descent_clearance(h, ee, dl, offset))  # noqa: E731
        assert worst(dl, zero).min() >= -1e-5  # descent_forward samples 256 t~
        assert worst(0.98 * dl, zero).max() < -1e-5  # and 2 % less would not do
        assert worst(zero, zero).max() < -0.03  # Fig. 5(d)(B): Delta_L = 0 hits the step
        # Fig. 5(d): with wheel c + 1 (axle i+2) as the trigger no forward motion is needed.
        assert np.asarray(descent_forward(h, ee, zero + L)).max() <= 1e-12
        assert worst(zero, zero + L).min() >= -TOL


def test_descent_start_end_and_tread_depth():
    h = 1.5 * L
    ax = np.asarray(jax.jit(sd.descent_axles)(L, R, h, 0.0))
    np.testing.assert_allclose(ax[4], [0.0, R + h], atol=1e-6)  # wheel c at the nose
    np.testing.assert_allclose(ax[5], [-L, R + h], atol=1e-6)  # b' on tread j
    np.testing.assert_allclose(ax[2, 1], R, atol=1e-6)  # a' on the lower tread
    ax1 = np.asarray(jax.jit(sd.descent_axles)(L, R, h, 1.0, 0.1))
    np.testing.assert_allclose(ax1[5], [-L + 0.1, R + h], atol=1e-6)  # eq. (12): v t_psi
    # The lower tread must hold a' at the end, at least as deep as eq. (11) asks.
    for e in BODIES:
        dl = float(jax.jit(sd.descent_forward)(L, R, e, h))
        need = float(jax.jit(sd.descent_tread_needed)(L, R, e, h))
        end = np.asarray(jax.jit(sd.descent_axles)(L, R, h, 1.0, dl))
        np.testing.assert_allclose(end[2, 0], need, atol=1e-6)
        assert need >= L + float(delta_a(L, R, e, h)) - 1e-6


@pytest.mark.parametrize("h", [0.20, 0.255, 0.30])
def test_sensor_lead_is_where_the_tilted_ray_lands_at_the_on_tread_threshold(h):
    """The controller's own sensor model (shift_machine): on module i's tilt, the reading
    whose vertical clearance is r + margin (the last one still taken for a tread) hits the
    ground riser_reach ahead of the axle; sensor_lead must be that distance."""
    from controller_jax import shift_machine as sm
    margin, e = 0.025, 0.023
    g, w, _ = sg.rise_run(L, h)
    tilt = jnp.arctan2(g, w)
    rho = (R + margin) / jnp.cos(tilt) - e  # clearance (rho + e) cos(tilt) = r + margin
    assert np.isclose(float(sm.clearance(rho, tilt, e)), R + margin)
    assert np.isclose(float(ss.sensor_lead(L, R, h, margin)), float(sm.riser_reach(rho, tilt, e)))


def test_sensor_lead_vanishes_on_level_and_steep_parts():
    assert float(ss.sensor_lead(L, R, L, 0.025)) == 0.0  # h = L: module i level
    steep = L + L * np.sin(np.radians(65.0))  # |cos| < 1/2: a_wheel_on takes the riser touch
    assert float(ss.sensor_lead(L, R, steep, 0.025)) == 0.0
