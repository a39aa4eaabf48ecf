"""The bottom distance sensors: the analytic ray matches MuJoCo's own ray casting."""
from __future__ import annotations

import mujoco
import numpy as np

from models.robot.builder import range_at_rest
from reference_sim import NativeSim
from sweep.sim.sensing import NO_HIT, BoxArrays, bottom_range, ray_boxes
from tests.conftest import scene_for


def test_ray_matches_mj_ray_against_terrain_geoms():
    scene = scene_for("crossing_ramps")  # rotated boxes as well as axis-aligned ones
    m = scene.model
    data = mujoco.MjData(m)
    mujoco.mj_forward(m, data)
    boxes = BoxArrays.from_terrain(scene.terrain)
    rng = np.random.default_rng(0)
    origins = rng.uniform([-1, -1, 0.05], [4, 1, 0.6], size=(200, 3))
    dirs = rng.normal(size=(200, 3))
    dirs[:, 2] = -np.abs(dirs[:, 2]) - 0.3
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    ours = ray_boxes(origins, dirs, boxes)
    geomgroup = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # terrain geoms are group 0 ...
    m.geom_group[scene.layout.geom_robot] = 1  # ... and the robot's are moved out of it
    geomid = np.zeros(1, dtype=np.int32)
    theirs = np.array([mujoco.mj_ray(m, data, o, v, geomgroup, 1, -1, geomid)
                       for o, v in zip(origins, dirs)])
    local = np.einsum("bji,nbj->nbi", boxes.rot, origins[:, None] - boxes.center)
    inside = np.any(np.all(np.abs(local) <= boxes.half, axis=-1), axis=-1)
    assert np.all(ours[inside] == 0.0)  # MuJoCo would report the exit; we report contact
    hit = (theirs >= 0) & ~inside
    assert hit.sum() > 100
    np.testing.assert_allclose(ours[hit], theirs[hit], atol=1e-9)
    assert np.all(ours[(theirs < 0) & ~inside] == NO_HIT)


def test_sensors_read_the_tread_under_every_axle_at_rest(flat_scene):
    sim = NativeSim(flat_scene)
    reading = sim.ranges()
    np.testing.assert_allclose(reading, range_at_rest(flat_scene.design) + 0.002, atol=1e-6)


def test_sensor_over_a_step_edge_reads_the_drop():
    scene = scene_for("stairs", direction="down")
    sim = NativeSim(scene)
    lay = scene.layout
    # Move the robot so that its head axle hangs 0.2 m past the top edge.
    root = scene.model.jnt_qposadr[0]
    sim.data.qpos[root] += 0.2 + scene.terrain.params["start_gap"]
    mujoco.mj_forward(scene.model, sim.data)
    reading = sim.ranges()
    rest = range_at_rest(scene.design) + 0.002
    top_rise = scene.terrain.params["rises"][-1]
    assert lay.site_range.shape == (10,)
    # Axles 0 and 1 (0.2 m and 0.019 m past the edge) see the next tread down, exactly one
    # rise further; the rest still read their own tread.
    np.testing.assert_allclose(reading[:2], rest + top_rise, atol=1e-6)
    np.testing.assert_allclose(reading[2:], rest, atol=1e-6)


def _site_frame(roll: float, pitch: float) -> np.ndarray:
    """A sensor site's frame (columns: its axes in world) looking down, rolled and pitched."""
    down = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # the builder's quat [0, 1, 0, 0]
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return ry @ rx @ down


def test_two_wheel_rays_read_a_tilted_plane_as_one_ray_on_the_axis():
    tilt = np.radians(12.0)
    rot = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    plane = BoxArrays(np.array([[0.0, 0.0, -0.5]]) @ rot.T, np.array([[5.0, 5.0, 0.5]]), rot[None])
    origin = np.array([[0.3, 0.02, 0.1]])
    for roll, pitch in ((0.0, 0.0), (0.1, -0.3), (-0.2, 0.4)):
        mat = _site_frame(roll, pitch)[None]
        axis = ray_boxes(origin, mat[:, :, 2], plane)
        np.testing.assert_allclose(bottom_range(origin, mat, plane, 0.075), axis, atol=1e-12)


def test_two_wheel_rays_read_a_pipe_wall_where_the_wheels_meet_it():
    scene = scene_for("pipe")
    boxes = BoxArrays.from_terrain(scene.terrain)
    radius, axis_z = 0.097, 0.180 + 0.097
    origin = np.array([[1.0, 0.0, axis_z]])  # on the pipe's axis, looking down
    mat = _site_frame(0.0, 0.0)[None]
    centre = ray_boxes(origin, mat[:, :, 2], boxes)[0]
    wheels = bottom_range(origin, mat, boxes, 0.075)[0]
    # The 16 facets are tangent to the circle: the axis ray meets the bottom facet at R,
    # the wheel rays the facets near y = 0.075 m, about sqrt(R^2 - 0.075^2) = 61.5 mm down.
    assert abs(centre - radius) < 1e-9
    assert 0.058 < wheels < 0.066
    # One ray that sees nothing leaves the other's reading.
    far = BoxArrays(np.array([[0.0, 0.5, -0.5]]), np.array([[5.0, 0.5, 0.5]]), np.eye(3)[None])
    one = bottom_range(np.array([[0.0, 0.0, 0.1]]), mat, far, 0.075)[0]
    assert abs(one - 0.1) < 1e-12
