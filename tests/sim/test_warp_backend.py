"""The MuJoCo Warp backend: a batched chunk gives each episode's metrics as it gets alone
on its own compiled model, its outcomes are native MuJoCo's, and the warp model stack
batches what differs (or refuses it), and too-small contact buffers are detected.

MuJoCo Warp runs on warp's CPU device here; its kernels build once (~/.cache/warp) and
each rollout program compiles in about half a minute, so the file shares four programs
between its tests: a 4-design step chunk batched and one episode alone, a trench chunk
with mixed outcomes, and a chunk with too small a contact pool.
"""
from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from sweep.sim.backends.warp import warp_available

pytestmark = pytest.mark.skipif(not warp_available(),
                                reason="warp-lang (MuJoCo Warp for mujoco-mjx) is not importable")

from models.robot.design import RobotDesign  # noqa: E402
from models.scene import build_spec  # noqa: E402
from models.terrain.families import build_terrain  # noqa: E402
from sweep.run.runner import build_chunk  # noqa: E402
from sweep.run.storage import plan_chunks  # noqa: E402
from sweep.sim.metrics import Metrics, Outcome  # noqa: E402
from sweep.study.load import episodes, loads_study  # noqa: E402

from poison import nan_speed
from small_study import small_study  # noqa: E402

# Four designs that differ in module length, wheel radius and mass (each pair in two of
# the three), on one step, for 1 s.
DESIGNS = small_study(
    "warp_designs", 21, {"family": "step", "riser": True, "height": 0.08},
    design={"link_length": [0.08, 0.1], "wheel_radius": [0.04, 0.05], "total_mass": [3.0, 3.6]},
    controller={"operator": "box_climb"})
PICK = (0, 3, 5, 6)  # (l, r, m) = (lo lo lo), (lo hi hi), (hi lo hi), (hi hi lo)

# Trenches narrow to wide at 0.5 m/s for 2.8 s: the short-module robot crosses the narrow
# one and falls into the wide ones; the long-module one bridges them all (timeout).
TRENCHES = small_study(
    "warp_trench", 5, {"family": "trench", "width": [0.05, 0.2, 0.3, 0.45], "depth": 0.3},
    design={"link_length": [0.06, 0.13]}, controller={"operator": "straight", "speed": 0.5},
    episode={"duration": 2.8})
POISONED = 6  # this trench episode's speed command is NaN: it diverges at its first tick


def _group(text: str, name: str, pick=None):
    study = loads_study(text, file=f"{name}.toml")
    eps = episodes(study)
    if pick is not None:
        eps = [eps[i] for i in pick]
    (chunk,) = plan_chunks(eps, len(eps))
    return chunk, build_chunk(study, chunk)


def _rows(m: Metrics, k: int) -> Metrics:
    return jax.tree.map(lambda x: np.asarray(x)[k:k + 1], m)


@pytest.fixture(scope="module")
def designs():
    from sweep.sim.backends.warp import batch_rollout
    from sweep.sim.warp_stack import stack_models

    chunk, group = _group(DESIGNS, "warp_designs", PICK)
    model, init, layout = stack_models([s.model for s in group.scenes])
    batched, overflow = jax.tree.map(np.asarray, batch_rollout(group.program, group.substeps,
                                                               layout)(model, init, group.params))
    assert not overflow.any()
    alone, run_one = [], None
    for k, scene in enumerate(group.scenes):
        m1, i1, l1 = stack_models([scene.model])  # its own compiled model, nothing batched
        if run_one is None:  # layouts of equal key share one program (as the runner does)
            run_one, key = batch_rollout(group.program, group.substeps, l1), l1.key()
        assert l1.key() == key
        out, ovf = jax.tree.map(np.asarray, run_one(m1, i1, _rows(group.params, k)))
        assert not ovf.any()
        alone.append(out)
    return chunk, group, layout, batched, jax.tree.map(lambda *x: np.concatenate(x), *alone)


def test_the_designs_differ_in_geometry_and_mass(designs):
    chunk, _, layout, batched, _ = designs
    values = {(ep.instance.design.link_length, ep.instance.design.wheel_radius,
               ep.instance.design.total_mass) for ep in chunk.episodes}
    assert len(values) == 4 and all(len({v[i] for v in values}) == 2 for i in range(3))
    stacked = {jax.tree_util.keystr(p) for p, a in
               jax.tree_util.tree_flatten_with_path(layout.axes)[0] if a == 0}
    for derived in (".geom_rbound", ".geom_aabb", ".body_subtreemass", ".body_invweight0",
                    ".dof_invweight0", ".actuator_acc0", ".body_mass", ".geom_size", ".qpos0"):
        assert derived in stacked  # compile-time derived fields too: each instance's own
    pairs = np.triu_indices(4, 1)
    gap = lambda x: np.abs(x[:, None] - x[None, :])[pairs]  # noqa: E731
    # the episodes do differ, by far more than the tolerance below: in progress, or (same
    # module length, so the same tail path) in the motors' work
    assert np.all((gap(batched.progress) > 1e-4) | (gap(batched.energy) > 1e-2))


def test_a_batched_episode_equals_the_episode_alone_on_its_own_model(designs):
    # Measured on warp's CPU device: bit-identical. The tolerance leaves room for another
    # device's reduction order, far below the 0.02 m spread of progress between designs.
    _, _, _, batched, alone = designs
    np.testing.assert_array_equal(batched.outcome, alone.outcome)
    for f in dataclasses.fields(Metrics):
        np.testing.assert_allclose(getattr(batched, f.name), getattr(alone, f.name),
                                   rtol=1e-5, atol=1e-5, err_msg=f.name)


def test_batched_designs_agree_with_native_mujoco(designs):
    from sweep.sim.backends.native import run_group

    _, group, _, batched, _ = designs
    native = run_group(group)
    np.testing.assert_array_equal(batched.outcome, native.outcome)
    np.testing.assert_allclose(batched.progress, native.progress, atol=1e-3)


@pytest.fixture(scope="module")
def trenches():
    from sweep.sim.backends.native import run_group
    from sweep.sim.backends.warp import rollout

    chunk, group = _group(TRENCHES, "warp_trench")
    group = nan_speed(group, POISONED)
    return chunk, run_group(group), rollout(group)


def test_warp_and_native_outcomes_agree_on_trenches(trenches):
    chunk, native, on_warp = trenches
    for k, ep in enumerate(chunk.episodes):
        print(f"l={ep.instance.design.link_length} w={ep.instance.terrain.params['width']} "
              f"native={Outcome(int(native.outcome[k])).name} "
              f"warp={Outcome(int(on_warp.outcome[k])).name} "
              f"progress {native.progress[k]:.4f} {on_warp.progress[k]:.4f}")
    np.testing.assert_array_equal(on_warp.outcome, native.outcome)
    outcomes = set(native.outcome.tolist())
    assert {Outcome.SUCCESS, Outcome.FELL, Outcome.TIMEOUT, Outcome.DIVERGED} <= outcomes
    clean = np.arange(len(chunk.episodes)) != POISONED
    # Where the short robot ends wedged in the 0.2 m trench (TIMEOUT) the two engines' disc-
    # on-edge contacts (Warp's convex clipping, native MuJoCo's) part: it stopped at 0.47
    # against 0.71 of progress. Every episode that crosses, falls or bridges agrees.
    wedged = (np.asarray(native.outcome) == Outcome.TIMEOUT) & (np.asarray(native.progress) < 0.75)
    assert wedged.sum() <= 1
    keep = clean & ~wedged
    np.testing.assert_allclose(on_warp.progress[keep], native.progress[keep], atol=0.01)
    assert on_warp.t_end[POISONED] == 0.0


def test_chunks_differing_where_warp_cannot_batch_are_refused():
    from sweep.sim.warp_stack import UnbatchableFieldError, stack_models

    a = build_spec(RobotDesign(n_modules=3), build_terrain("step")).compile()
    b = build_spec(RobotDesign(n_modules=3), build_terrain("step")).compile()
    b.geom_condim[-1] = 1  # per-geom contact dimension: compiled into MuJoCo Warp's pairs
    with pytest.raises(UnbatchableFieldError, match="geom_condim"):
        stack_models([a, b])
    c = build_spec(RobotDesign(n_modules=5), build_terrain("step")).compile()
    with pytest.raises(UnbatchableFieldError):
        stack_models([a, c])


def test_a_too_small_contact_pool_is_detected():
    from sweep.sim.backends.warp import CapacityError, rollout

    text = small_study("warp_overflow", 3, {"family": "flat"},
                       design={"link_length": [0.08, 0.1]}, episode={"duration": 0.3})
    _, group = _group(text, "warp_overflow")
    with pytest.raises(CapacityError, match="BROADPHASE|NARROWPHASE") as err:
        rollout(group, nconmax=2)  # 8 wheels rest on the floor: 8 contacts a world
    assert np.all(err.value.metrics.outcome == Outcome.DIVERGED)
    assert np.all(err.value.metrics.t_end < 0.3) and np.all(err.value.overflow != 0)
