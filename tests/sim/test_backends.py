"""MJX and native MuJoCo agree: batched models equal fresh compiles, and outcomes match.

MJX on CPU compiles slowly (about 1.5 min for a 3-module robot), so this file runs one
small group of 32 instances through both backends and shares it between its tests.
"""
from __future__ import annotations

import jax
import numpy as np
import pytest
from mujoco import mjx

from models.physics import PhysicsOptions
from models.robot.design import RobotDesign
from models.scene import build_spec
from models.terrain.families import build_terrain
from sweep.sim.model_stack import stack_models, unstack
from sweep.run.runner import MJX_WHEEL_CONTACT, build_chunk
from sweep.run.storage import plan_chunks
from sweep.study.load import episodes, loads_study

from poison import nan_speed
from small_study import SPHERES, small_study

MJX_PHYSICS = PhysicsOptions(wheel_contact=MJX_WHEEL_CONTACT)  # MJX's JAX collision has no box-cylinder
CROSS = small_study(
    "cross_check", 11, {"family": "step", "riser": True,
                        "height": {"min": 0.02, "max": 0.32, "step": 0.02}},
    design={"link_length": [0.08, 0.1]}, controller={"operator": "box_climb"},
    episode={"duration": 12.0}, physics=SPHERES)


def test_stacked_model_equals_a_fresh_compile_of_each_instance():
    designs = [RobotDesign(link_length=0.08 + 0.005 * i, wheel_radius=0.04 + 0.004 * i,
                           total_mass=8.0 + 0.3 * i) for i in range(4)]
    models = [build_spec(d, build_terrain("step", height=0.1 + 0.1 * i), MJX_PHYSICS).compile()
              for i, d in enumerate(designs)]
    batched, axes = stack_models(models)
    stacked = [jax.tree_util.keystr(p) for p, a in jax.tree_util.tree_flatten_with_path(axes)[0]]
    for derived in (".geom_rbound", ".geom_aabb", ".body_invweight0", ".actuator_acc0", ".dof_M0"):
        assert derived in stacked  # compile-time derived fields differ and are per instance
    for i, m in enumerate(models):
        fresh = jax.tree_util.tree_leaves(mjx.put_model(m))
        mine = jax.tree_util.tree_leaves(unstack(batched, axes, i))
        assert len(fresh) == len(mine)
        for a, b in zip(fresh, mine):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_models_of_different_topology_are_refused():
    a = build_spec(RobotDesign(), build_terrain("step"), MJX_PHYSICS).compile()
    b = build_spec(RobotDesign(n_modules=5), build_terrain("step"), MJX_PHYSICS).compile()
    with pytest.raises(ValueError, match="cannot share one compiled program"):
        stack_models([a, b])


POISONED = 5  # this episode's speed command is NaN: its controller outputs NaN


@pytest.fixture(scope="module")
def both_backends():
    from sweep.sim.backends.mjx import batch_rollout
    from sweep.sim.backends.native import run_group

    study = loads_study(CROSS, file="cross_check.toml")
    eps = episodes(study)
    assert len(eps) == 32
    (chunk,) = plan_chunks(eps, 32)
    group = build_chunk(study, chunk)
    group = nan_speed(group, POISONED)
    native = run_group(group)
    model, axes = stack_models([s.model for s in group.scenes])
    on_mjx = jax.tree.map(np.asarray, batch_rollout(group.program, group.substeps, axes)(
        model, group.params))
    return chunk, native, on_mjx


CLEAN = np.arange(32) != POISONED  # the 31 episodes that share the batch with the NaN one


def test_backends_agree_on_outcome_beside_a_nan_episode(both_backends):
    from sweep.sim.metrics import Outcome

    chunk, native, on_mjx = both_backends
    agree = native.outcome == on_mjx.outcome
    for k in np.flatnonzero(~agree):
        ep = chunk.episodes[k]
        print(f"disagree: l={ep.instance.design.link_length} h={ep.instance.terrain.params['height']}"
              f" native={native.outcome[k]} mjx={on_mjx.outcome[k]}")
    assert agree[CLEAN].sum() >= 29
    climbed = native.outcome[CLEAN] == Outcome.SUCCESS
    assert climbed.sum() >= 3 and (~climbed).sum() >= 3  # both climbs and failures to agree on


def test_backends_agree_on_progress(both_backends):
    _, native, on_mjx = both_backends
    diff = np.abs(native.progress - on_mjx.progress)[CLEAN]
    assert (diff < 0.1).sum() >= 27


def test_a_nan_episode_is_diverged_at_once_on_both_backends(both_backends):
    # Lanes of a vmapped batch are independent by construction (test_divergence shows
    # bit-identical rows alone and in a batch, natively); the clean lanes' agreement with
    # native MuJoCo above is measured in the same batch as this poisoned one.
    from sweep.sim.metrics import Outcome

    _, native, on_mjx = both_backends
    for m in (native, on_mjx):
        assert m.outcome[POISONED] == Outcome.DIVERGED and m.t_end[POISONED] == 0.0
        assert np.sum(m.outcome == Outcome.DIVERGED) == 1


def test_native_batch_starts_every_simulation_at_its_own_initial_pose():
    # mujoco.batch's set_models keeps models[0]'s state for all: a group mixing wheel radii
    # or start yaws would start from the wrong pose (found 2026-12-15; MJX was right).
    from sweep.sim.backends.native import make_batch

    import dataclasses

    models = [build_spec(RobotDesign(wheel_radius=r), dataclasses.replace(
        build_terrain("flat"), start_heading=h)).compile() for r, h in ((0.04, 0.0), (0.07, 0.3))]
    qpos = np.asarray(make_batch(models).bind("qpos"))
    for k, m in enumerate(models):
        np.testing.assert_array_equal(qpos[k], m.qpos0)
    assert qpos[0, 2] != qpos[1, 2]
