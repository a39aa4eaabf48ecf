"""Every terrain family builds, the robot starts clear of it, and success/fall detection
fires on hand-made passes and fails."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from models.robot.design import RobotDesign
from models.scene import compile_scene
from models.terrain.base import fell, path_distance, success
from models.terrain.families import FAMILIES, build_terrain

DESIGN = RobotDesign()
VARIANTS = [(f, {}) for f in FAMILIES] + [
    ("stairs", {"direction": "down"}), ("stairs", {"open_risers": True, "side_walls": True}),
    ("step", {"riser": False, "height": 0.6})]


@pytest.mark.parametrize("family,params", VARIANTS, ids=lambda v: str(v))
def test_family_builds_and_robot_starts_clear(family, params):
    scene = compile_scene(DESIGN, build_terrain(family, **params))
    m = scene.model
    data = mujoco.MjData(m)
    mujoco.mj_forward(m, data)
    wheels = {g for g in scene.layout.geom_robot if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE}
    for c in data.contact[: data.ncon]:
        # only wheels may touch anything at the start, and only by the placement clearance
        assert c.geom1 in wheels or c.geom2 in wheels
    # the robot is placed on the start ground, wheels just above it
    axles = data.site_xpos[scene.layout.site_axle]
    expected = scene.terrain.start_ground_z + DESIGN.wheel_radius
    assert np.all(np.abs(axles[:, 2] - expected) < 0.005)
    # 0.5 s later it is standing, not falling through or sinking into the terrain
    mujoco.mj_step(m, data, nstep=250)
    axles = data.site_xpos[scene.layout.site_axle]
    assert np.all(np.abs(axles[:, 2] - expected) < 0.005)
    assert not success(scene.terrain, axles) and not fell(scene.terrain, axles)


def _line_of_axles(x_head: float, z: float, y: float = 0.0, heading=(1.0, 0.0)) -> np.ndarray:
    k = np.arange(DESIGN.n_axles)
    back = -k * DESIGN.module_length
    return np.stack([x_head + back * heading[0], y + back * heading[1], np.full(k.shape, z)], -1)


@pytest.mark.parametrize("family,params,pass_head,pass_z,fail_head,fail_z", [
    ("flat", {"distance": 3.0}, (5.0, 0.0), 0.05, (4.0, 0.0), 0.05),
    ("stairs", {}, (2.3, 0.0), 0.72 + 0.05, (1.0, 0.0), 0.72 + 0.05),
    ("stairs", {"direction": "down"}, (6.0, 0.0), 0.05, (3.5, 0.0), 0.05),
    ("step", {"height": 1.0}, (2.2, 0.0), 1.05, (1.5, 0.0), 1.05),
    ("trench", {"width": 0.5}, (2.6, 0.0), 0.05, (2.0, 0.0), 0.05),
    ("box", {}, (2.5, 0.0), 0.05, (1.9, 0.0), 0.05),
    ("pipe", {}, (2.1, 0.0), 0.18 + 0.05, (1.5, 0.0), 0.18 + 0.05),
])
def test_success_detection_on_hand_made_pass_and_fail(family, params, pass_head, pass_z,
                                                      fail_head, fail_z):
    terrain = build_terrain(family, **params)
    assert success(terrain, _line_of_axles(pass_head[0], pass_z))
    assert not success(terrain, _line_of_axles(fail_head[0], fail_z))
    fallen = _line_of_axles(pass_head[0], pass_z)
    fallen[3, 2] = terrain.fall_z - 0.01
    assert fell(terrain, fallen) and not success(terrain, fallen)


def test_l_corridor_success_needs_the_whole_robot_round_the_corner():
    terrain = build_terrain("l_corridor", width=0.25)
    turned = _line_of_axles(0.0, 0.05, y=2.1, heading=(0.0, 1.0))
    turned[:, 0] = 0.0
    assert success(terrain, turned)
    half_way = turned.copy()
    half_way[:, 1] -= 1.0  # tail still in the first leg's corner
    assert not success(terrain, half_way)


def test_path_distance_follows_the_corner():
    terrain = build_terrain("l_corridor", width=0.25)
    d0 = path_distance(terrain.path, np.array(terrain.start_xy))
    d1 = path_distance(terrain.path, np.array([0.0, 1.0]))
    assert d0 == pytest.approx(terrain.params["leg1"] + terrain.start_xy[0])
    assert d1 == pytest.approx(terrain.params["leg1"] + 1.0)
