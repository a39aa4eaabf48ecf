"""The sensed operator's riser estimate settles on a tread seen while driving, never on a
riser face, at a standstill, or at the turn of a sweep (shift_operator.update_estimate)."""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from controller_jax import shift_operator as so

TOL = 0.01  # the controller's est_tol
SETTLED = 2.0 * TOL  # shift.shift_step: held while a face reading would move by 2 est_tol
V, DT = 0.1, 0.02  # the operator's speed and the control tick


def _run(readings, tilt, ds=V * DT):
    st = so.init_operator()
    held = []
    for g in readings:
        st = so.update_estimate(st, jnp.float32(g), TOL, jnp.float32(ds), jnp.float32(tilt))
        held.append(float(st.stable) >= SETTLED)
    return st, np.asarray(held)


def test_a_tread_seen_while_driving_settles_on_its_height():
    st, held = _run([0.25] * 40, np.radians(30.0))
    assert held.any()
    # The average converges, then 2 est_tol of travel (cot clipped at 1 below 45 deg): 10 ticks.
    assert 10 <= np.argmax(held) <= 25
    assert abs(float(st.g_fast) - 0.25) < 1e-3


def test_a_riser_face_never_settles_at_any_tilt():
    # Driving at a face moves the reading by ds / tan(tilt) each tick (up the face).
    for deg in (20.0, 45.0, 60.0, 75.0, 85.0):
        tilt = np.radians(deg)
        step = V * DT / np.tan(tilt)
        face = 0.05 + step * np.arange(400)
        _, held = _run(np.minimum(face, 0.6), tilt)
        assert not held[face < 0.6].any(), deg


def test_a_standstill_does_not_settle_any_reading():
    _, held = _run([0.18] * 300, np.radians(30.0), ds=0.0)
    assert not held.any()


def test_the_turn_of_a_sweep_does_not_settle():
    # The ray sweeps down a face and back up (0.25 -> 0.12 -> 0.25 at 5 mm a tick): fast and
    # slow averages used to agree at the turn and lock 0.157 m for a 0.25 m riser.
    down = np.arange(0.25, 0.12, -0.005)
    sweep = np.concatenate([down, down[::-1]])
    st, held = _run(sweep, np.radians(25.0))
    assert not held.any()


def test_a_miss_restarts_the_run():
    g = np.full(30, 0.25)
    g[8] = np.nan
    _, held = _run(g, np.radians(30.0))
    assert not held[:18].any() and held[-1]
