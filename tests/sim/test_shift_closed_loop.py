"""Stair controller on native MuJoCo, Table I design (paper Fig. 9 (a)-(d), eq. 11).

One episode per staircase and operator mode, run as a batch on mujoco.batch (run_group),
so the engine's own metrics decide the outcome from physics. `sensed` runs with 5 mm
bottom-sensor noise. Controller constants are the same for every staircase.
"""
from __future__ import annotations

import functools

import pytest

from controller_jax import shift_machine as sm
from models.robot.design import RobotDesign
from models.terrain.families import pipe, stairs
from sweep.sim.build import EpisodeSpec, build_group
from sweep.sim.metrics import Outcome
from sweep.sim.backends.native import run_group
from sweep.sim.controllers.shift import SHIFT, predicted_feasible, shift_params

DESIGN = RobotDesign()
DT = 0.02
CASES = {
    "a_up": (stairs((0.25, 0.25, 0.22), (0.30, 0.27)), 90.0),
    "b_down": (stairs((0.25, 0.25, 0.22), (0.30, 0.27), direction="down"), 90.0),
    "c_steep": (stairs((0.35,) * 3, (0.25,) * 2), 60.0),
    "d_ten": (stairs((0.185,) * 10, (0.255,) * 9), 260.0),
    "x_short_tread": (stairs((0.25, 0.25), (0.22,)), 80.0),
    # eq. (11) holds (L + Delta_a = 0.231 m), but d_1 + d_2 = 0.50 < 2L + w + r = 0.59 m:
    # without the head raise the head meets riser 3 before wheel b of riser 2's part (i = 2)
    # is on tread 1 (deadlock, STUCK at ~45 s).
    "e_tread25": (stairs((0.20,) * 3, (0.25,) * 2), 90.0),
    "f_tall_up": (stairs((0.25,) * 3, (0.35,) * 2), 80.0),
    "g_tall_down": (stairs((0.25,) * 3, (0.35,) * 2, direction="down"), 80.0),
    "h_tread25_down": (stairs((0.20,) * 3, (0.25,) * 2, direction="down"), 90.0),
    # Six steps: four parts on the flight at once, three modules apart (see below).
    "i_six_tread25_down": (stairs((0.20,) * 6, (0.25,) * 5, direction="down"), 115.0),
    "e_pipe": (pipe(), 40.0),
}


# Cases grouped by topology (one mujoco.batch run each; make_batch resets every sim to its
# own model's start pose, so a group may mix start poses).
GROUPS = (("a_up", "c_steep", "e_tread25", "f_tall_up"), ("b_down", "g_tall_down", "h_tread25_down"),
          ("d_ten",), ("x_short_tread",), ("i_six_tread25_down",), ("e_pipe",))


@functools.lru_cache(maxsize=None)
def _group(cases: tuple[str, ...]):
    """Both operator modes of every case in `cases` in one mujoco.batch run."""
    keys = [(c, m) for c in cases for m in ("given", "sensed")]
    specs = [EpisodeSpec(DESIGN, CASES[c][0], shift_params(DESIGN, CASES[c][0], {"operator": m}, DT),
                         seed=1, sensor_noise=0.005 if m == "sensed" else 0.0) for c, m in keys]
    duration = max(CASES[c][1] for c in cases)
    m = run_group(build_group(specs, SHIFT, duration, DT))
    return {k: (Outcome(int(m.outcome[j])), float(m.t_success[j]), float(m.progress[j]))
            for j, k in enumerate(keys)}


def outcome(case: str, mode: str):
    group = next(g for g in GROUPS if case in g)
    return _group(group)[(case, mode)]


# Descent: with the parts three modules apart, wheel b' of one part is wheel a' of the part
# behind, whose sensor rides on that part's vertical module (ray along the riser); the
# parts used to wait for ever there and the robot drove their shapes off the steps (TORQUE
# at 62.8 s). shift_machine.descent_wheels_on decides those wheels by proprioception.
# Sensed descent: wheel c of the head part leaves the landing when the head is already over
# the step after next on 0.27 m treads (< 2L; it read 0.47 m and formed no part, then 0.34
# and drove the part into the step: TORQUE). shift_operator.update_drop latches the first
# settled drop read below axle 1 while that axle is on its tread.
# Sensed, up: the riser under the head was measured from axle 3, the top of the previous
# part's vertical module while that part waits at i = 3 (riser 2 read 0.31 m for 0.25 m);
# shift_operator.reference_axle takes that part's wheel a then.


@pytest.mark.parametrize("mode", ["given", "sensed"])
def test_fig9a_up(mode):
    assert outcome("a_up", mode)[0] == Outcome.SUCCESS


# Sensed, rises near L: the head raise (shift_machine.head_raise) tops risers up to about
# L + r by itself, so the probe used to form with the head already on the next tread, read
# the riser after it (9(d): 0.25 m for 0.185 m) and lock that (STUCK). A later head part now
# starts at the riser last measured and takes a new height only from a ray that looks down
# at a tread (shift_operator; shift._head_slot).

@pytest.mark.parametrize("mode", ["given", "sensed"])
def test_short_treads_up(mode):
    terrain, _ = CASES["e_tread25"]
    assert predicted_feasible(DESIGN, terrain)
    assert outcome("e_tread25", mode)[0] == Outcome.SUCCESS


@pytest.mark.parametrize("mode", ["given", "sensed"])
def test_fig9b_down(mode):
    result, t, _ = outcome("b_down", mode)
    print(f"Fig. 9(b) {mode}: {result.name} in {t:.1f} s")
    assert result == Outcome.SUCCESS


@pytest.mark.parametrize("mode", ["given", "sensed"])
def test_fig9c_steep(mode):
    """Fig. 9(c): 0.35 m rises on 0.25 m treads. With the 40 mm section centred on the axle
    the belly (20 mm under it) met the nose before wheel a was over the tread (h_max 0.347
    m); the paper's 120 mm envelope puts the section above the axle (15 mm under it, h_max
    0.353 m), and the steep part takes wheel a from its vertical module at the riser."""
    assert predicted_feasible(DESIGN, CASES["c_steep"][0])
    assert outcome("c_steep", mode)[0] == Outcome.SUCCESS


# Fig. 9(e), the 194 mm pipe 180 mm above the floor. It needs the wheels as the 20 mm discs
# they are (150 mm overall; as spheres of r at y = +-0.065 m the robot is 230 mm wide) and
# bottom sensors that read the wall where the wheels meet it (one ray between them read the
# pipe's lowest line 36 mm deeper, so wheel a never counted as on its tread: STUCK). Sensed,
# the probe after the one riser rose into the pipe's ceiling at stall (TORQUE_SATURATED);
# a probe held at stall finds no next stage.
@pytest.mark.parametrize("mode", ["given", "sensed"])
def test_fig9e_pipe(mode):
    assert outcome("e_pipe", mode)[0] == Outcome.SUCCESS


# With 0.255 m treads (1.4 L) the head used to reach riser 3 while the part of riser 2 still
# held modules 2-3 and deadlock there (no head slot until modules 1-2 are free, the pushed
# head lifted wheel a); the head raise (shift_machine.head_raise) clears it.

@pytest.mark.parametrize("mode", ["given", "sensed"])
def test_fig9d_ten_steps(mode):
    result, t, _ = outcome("d_ten", mode)
    print(f"Fig. 9(d) {mode}: {result.name} in {t:.1f} s (hardware: 205 s)")
    assert result == Outcome.SUCCESS


# 0.25 m rises on 0.35 m treads, up: wheel a's sensor rides on the part's inclined module
# (24 deg) and read "tread" with the axle 2 cm short of the nose; the old Delta_L of r/2
# left the head on the nose, it slid back to the tread below and the tail part stood on the
# floor (TORQUE_SATURATED at 42 s). Delta_L now adds that sensor lead (III-D).
# Down: the wheel speeds were joint speeds, so a module pitching by a quarter turn in a
# shift rolled its wheel back by r theta_dot and the robot advanced 8 of the 12 cm asked;
# all three parts' inclined modules ended on the noses, every wheel in the air (STUCK). The
# wheels now cancel their module's pitch rate. 0.20 m on 0.25 m treads down, which the
# wheel-rate fix alone broke (it had climbed while the robot fell short of each Delta_L):
# condition 1 held the head part while the part behind it shifted, wheel c drove 3 cm past
# the nose, and the shift's full Delta_L took wheel a' off the 0.25 m tread (STUCK); III-E's
# Delta_L is now taken from where wheel c is.
# Six steps down on those treads: wheel c of one part is the axle level with a' of the part
# behind, the only evidence for it (its b' is inside the tail part). When c rolled off, its
# part lost b' at its own trigger and waited 2.4 s; its a' rolled 3 cm past the nose and the
# robot slid down the flight (STUCK). An axle that rolled off less than L - r ago now leaves
# the one L behind it on that tread (shift_machine.descent_wheels_on).

@pytest.mark.parametrize("case", ["f_tall_up", "g_tall_down", "h_tread25_down",
                                  "i_six_tread25_down"])
@pytest.mark.parametrize("mode", ["given", "sensed"])
def test_feasible_family_corners(case, mode):
    terrain, _ = CASES[case]
    assert predicted_feasible(DESIGN, terrain)
    assert outcome(case, mode)[0] == Outcome.SUCCESS


@pytest.mark.parametrize("mode", ["given", "sensed"])
def test_infeasible_tread_fails_without_success(mode):
    terrain, _ = CASES["x_short_tread"]
    assert not predicted_feasible(DESIGN, terrain)
    result, _, _ = outcome("x_short_tread", mode)
    assert result in (Outcome.STUCK, Outcome.JOINT_LIMIT, Outcome.TORQUE_SATURATED, Outcome.TIMEOUT)


def test_reason_codes_match_the_engine():
    assert (sm.SUCCESS, sm.STUCK, sm.FELL, sm.JOINT_LIMIT, sm.TORQUE_SATURATED, sm.TIMEOUT) == (
        Outcome.SUCCESS, Outcome.STUCK, Outcome.FELL, Outcome.JOINT_LIMIT,
        Outcome.TORQUE_SATURATED, Outcome.TIMEOUT)
