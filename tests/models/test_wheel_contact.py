"""The wheels' contact shape (PhysicsOptions.wheel_contact): discs by default, 150 mm overall."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from models.errors import ParameterError
from models.physics import PhysicsOptions
from models.robot.design import RobotDesign
from models.scene import compile_scene
from models.terrain.families import build_terrain


def _wheel_geoms(m: mujoco.MjModel) -> list[int]:
    return [g for g in range(m.ngeom)
            if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith("wheel")]


def _half_width(m: mujoco.MjModel, d: mujoco.MjData) -> float:
    """How far the wheels reach sideways from the body's axis, in the rest pose [m]."""
    reach = 0.0
    for g in _wheel_geoms(m):
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER:
            axis = d.geom_xmat[g].reshape(3, 3)[:, 2]
            assert abs(abs(axis[1]) - 1.0) < 1e-9  # the disc turns about the axle
            half = m.geom_size[g][1]
        else:
            half = m.geom_size[g][0]
        reach = max(reach, abs(d.geom_xpos[g][1]) + half)
    return reach


def test_wheels_are_discs_as_wide_as_the_robot():
    design = RobotDesign()
    scene = compile_scene(design, build_terrain("flat"))
    m = scene.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    wheels = _wheel_geoms(m)
    assert len(wheels) == design.n_wheels
    assert all(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER for g in wheels)
    np.testing.assert_allclose(m.geom_size[wheels, 0], design.wheel_radius)
    assert abs(_half_width(m, d) - design.width / 2) < 1e-9  # 150 mm overall (Table I)


def test_sphere_contact_is_2r_wide_and_optional():
    design = RobotDesign()
    m = compile_scene(design, build_terrain("flat"), PhysicsOptions(wheel_contact="sphere")).model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert all(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE for g in _wheel_geoms(m))
    assert abs(_half_width(m, d) - (design.track_width / 2 + design.wheel_radius)) < 1e-9


def test_unknown_wheel_contact_is_rejected_naming_the_field():
    with pytest.raises(ParameterError, match="wheel_contact"):
        PhysicsOptions(wheel_contact="wedge")


def test_mjx_is_refused_disc_wheels_before_any_compile():
    from sweep.run.runner import check_backend

    with pytest.raises(ValueError, match="wheel_contact = 'cylinder'.*box-cylinder"):
        check_backend(PhysicsOptions(), "mjx")
    check_backend(PhysicsOptions(wheel_contact="sphere"), "mjx")
    for backend in ("mujoco", "warp"):
        check_backend(PhysicsOptions(), backend)
