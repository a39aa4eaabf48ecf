"""Episodes with one design, terrain and physics share one compiled scene; a batch built so
runs exactly as one whose every episode was compiled on its own."""
from __future__ import annotations

import dataclasses

import jax
import numpy as np

from models.scene import compile_scene
from sweep.sim import build
from sweep.sim.backends import native as native_batch
from sweep.run.assemble import episode_spec
from sweep.study.load import episodes, loads_study

from small_study import small_study

STUDY = small_study("shared_scenes", 4, {"family": "step", "height": [0.05, 0.08], "riser": True},
                    trials=2, controller={"speed": 0.3}, randomize={"sensor_noise": 0.005})


def _specs():
    study = loads_study(STUDY, file="shared_scenes.toml")
    pairs = [episode_spec(study, ep) for ep in episodes(study)]
    return study, [s for s, _ in pairs], pairs[0][1]


def test_trials_of_one_instance_share_a_scene_and_run_as_if_compiled_apart(monkeypatch):
    study, specs, controller = _specs()
    assert len(specs) == 4 and len({s.seed for s in specs}) == 4
    shared = build.build_group(specs, controller, study.duration, study.control_dt)
    # two instances (step heights), two trials each: two compiles, each scene used twice
    assert len({id(sc) for sc in shared.scenes}) == 2
    by_height = {}
    for spec, sc in zip(specs, shared.scenes):
        assert by_height.setdefault(spec.terrain.params["height"], sc) is sc

    compiles = []
    monkeypatch.setattr(build, "compile_scene",
                        lambda *a: compiles.append(a) or compile_scene(*a))
    # a fifth episode that differs only in its seed adds no compile
    build.build_group(specs + [dataclasses.replace(specs[0], seed=99)], controller,
                      study.duration, study.control_dt)
    assert len(compiles) == 2

    apart = dataclasses.replace(shared, scenes=[compile_scene(s.design, s.terrain, s.physics)
                                                for s in specs])
    a, b = native_batch.run_group(shared), native_batch.run_group(apart)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert np.all(np.asarray(a.progress) > 0.05)  # they moved: the comparison says something


def test_trials_with_their_own_friction_or_start_yaw_get_their_own_scene():
    for randomize in ('friction_scale = { distribution = "uniform", min = 0.8, max = 1.2 }',
                      'start_yaw_deg = { distribution = "uniform", min = -5.0, max = 5.0 }'):
        text = STUDY.replace("sensor_noise = 0.005", randomize)
        study = loads_study(text, file="shared_scenes.toml")
        pairs = [episode_spec(study, ep) for ep in episodes(study)]
        group = build.build_group([s for s, _ in pairs], pairs[0][1], study.duration,
                                  study.control_dt)
        assert len({id(sc) for sc in group.scenes}) == 4, randomize  # 2 heights x 2 trials
