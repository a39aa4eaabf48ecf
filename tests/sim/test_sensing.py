"""The bottom distance sensors: the analytic ray matches MuJoCo's own ray casting."""
from __future__ import annotations

import mujoco
import numpy as np

from models.robot.builder import range_at_rest
from reference_sim import NativeSim
from sweep.sim.sensing import NO_HIT, BoxArrays, ray_boxes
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
