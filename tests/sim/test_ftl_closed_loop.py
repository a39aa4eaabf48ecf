"""Follow-the-leader on native MuJoCo, Table I design (paper sec. II, Table II, Fig. 8(b))."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from controller_jax import ftl, operators
from models.robot.design import RobotDesign
from models.scene import compile_scene
from models.terrain.base import success
from models.terrain.families import build_terrain
from sweep.sim.controllers.ftl import FTL, geometry
from reference_sim import jax_controller, simulate

DESIGN = RobotDesign()


def _run(terrain, program, duration, **ftl_overrides):
    params = operators.ControllerParams(
        ftl.make_params(geometry(DESIGN), 0.02, **ftl_overrides), program)
    return simulate(compile_scene(DESIGN, terrain), jax_controller(FTL, params), duration)


def _first_success(terrain, traj):
    hits = np.array([success(terrain, p) for p in traj.axle_pos])
    return traj.t[np.argmax(hits)] if hits.any() else None


def test_straight_three_metres_drifts_less_than_5cm():
    traj = _run(build_terrain("flat", distance=5.0), operators.make_program(operators.STRAIGHT, v=0.25), 14.0)
    assert traj.head_pos[-1, 0] > 3.0
    assert np.abs(traj.axle_pos[:, :, 1]).max() < 0.05


def test_turn_of_radius_1m_tail_follows_the_head():
    prog = operators.make_program(operators.TURN, v=0.2, turn_curvature=1.0, turn_start=0.3,
                                  turn_length=np.pi)
    traj = _run(build_terrain("flat", distance=5.0), prog, 22.0)
    head, tail = traj.axle_pos[:, 0, :2], traj.axle_pos[:, -1, :2]
    deviation, _ = cKDTree(head).query(tail[traj.t > 9.0])
    assert deviation.max() < 0.05
    # the head drove a half circle of radius 1 m: it ends 2 m to the left of its start
    assert abs(head[-1, 1] - head[0, 1] - 2.0) < 0.1


def _l_corridor(width):
    terrain = build_terrain("l_corridor", width=width)
    radius = 0.2  # centreline arc; 2 l / R stays below the 65 deg yaw limit
    prog = operators.make_program(operators.L_CORRIDOR, v=0.15, turn_curvature=1 / radius,
                                  turn_start=-radius - terrain.start_xy[0])
    return terrain, _run(terrain, prog, 30.0)


def test_l_corridor_of_table_ii_is_passed():
    terrain, traj = _l_corridor(0.25)
    assert _first_success(terrain, traj) is not None


def test_narrower_l_corridor_is_not():
    """Table II's minimum was 0.25 m in 50 mm steps, so 0.20 m failed on the hardware."""
    terrain, traj = _l_corridor(0.20)
    assert _first_success(terrain, traj) is None
    assert traj.axle_pos[-1, -1, 1] < 0.1  # the tail never got round the corner


def _box(relax_t0):
    terrain = build_terrain("box", height=0.24)
    angle = np.radians(45.0)
    prog = operators.make_program(
        operators.BOX, v=0.1, pitch_curvature=angle / 0.15, pitch_start=0.05, pitch_length=0.15,
        level_start=0.2 + 0.25 / np.sin(angle), relax_t0=relax_t0, relax_duration=5.0)
    return terrain, _run(terrain, prog, 45.0)


@pytest.fixture(scope="module")
def box_climb():
    return _box(relax_t0=17.0)  # Fig. 8(b): the operator relaxed the pitch joints at 17-22 s


def test_box_of_fig_8b_is_climbed_with_one_adaptation(box_climb):
    terrain, traj = box_climb
    assert _first_success(terrain, traj) is not None


def test_box_is_climbed_without_the_adaptation_too(box_climb):
    """The paper relaxed to unload the joints (Fig. 8(c), next test), not to get over:
    simulated, the box is climbed without it as well, sooner by about the 5 s the robot
    stands still while relaxed."""
    terrain, traj = _box(relax_t0=1e9)
    without, with_relax = _first_success(terrain, traj), _first_success(*box_climb)
    assert without is not None and 3.0 < with_relax - without < 7.0


def test_summed_joint_effort_drops_at_adaptation(box_climb):
    """Fig. 8(c): the summed joint current fell to almost zero while relaxed."""
    _, traj = box_climb
    effort = np.abs(traj.torque_yaw).sum(1) + np.abs(traj.torque_pitch).sum(1)
    before = effort[(traj.t > 15.0) & (traj.t < 17.0)].mean()
    during = effort[(traj.t > 18.0) & (traj.t < 22.0)].mean()
    assert before > 10.0
    assert during < 0.2 * before


# Crossing ramps (Fig. 8(d)): 15 deg ramps in 1.2 m cells whose ridges alternate across and
# along the path, so each cell change meets the triangular end face of a ridge (0.16 m,
# three wheel radii). With the wheels as spheres (50 mm out beside each wheel's centre, 230
# mm overall) a straight FTL body stuck on the last face for about 5 s (the paper: "there
# were cases that the joint was stuck") and the tail-to-head pitch wave of sec. II-F freed it
# sooner; the 20 mm discs clear it and the body passes with the wave or without.
def _ramps(duration, **ftl_overrides):
    terrain = build_terrain("crossing_ramps")
    return terrain, _run(terrain, operators.make_program(operators.STRAIGHT, v=0.15), duration,
                         **ftl_overrides)


def test_crossing_ramps_are_passed_without_the_recovery_wave():
    """No joint sticks: the head never stands for 4 s, and the body passes."""
    terrain, traj = _ramps(45.0)
    t = _first_success(terrain, traj)
    print(f"crossing ramps without the recovery wave: passed at {t} s")
    assert t is not None and t < 42.0
    head, dt = traj.axle_pos[:, 0, 0], float(traj.t[1] - traj.t[0])
    window = int(round(4.0 / dt))  # 4 s
    assert all(np.ptp(head[k:k + window]) >= 0.02 for k in range(int(round(t / dt)) - window))


def test_crossing_ramps_are_passed_with_the_recovery_wave():
    terrain, traj = _ramps(50.0, auto_wave=True)
    t = _first_success(terrain, traj)
    print(f"crossing ramps with the recovery wave: passed at {t} s")
    assert t is not None and t < 42.0  # with the discs the wave changes nothing (39.1 s)
