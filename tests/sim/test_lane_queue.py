"""Lanes that never idle (sweep.sim.backends.queue) on MJX: a chunk run on fewer lanes
than episodes, each lane taking the next pending episode when its own ends, gives every
episode the metrics of today's one-lane-per-episode rollout, to float rounding, and
counts its lane occupancy.

Not bit for bit: XLA's code for a lane depends on the batch it is compiled for (see
test_sharding). The MuJoCo Warp queue is checked in test_warp_backend.
"""
from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from sweep.run.runner import MjxRunner, build_chunk
from sweep.run.storage import plan_chunks
from sweep.sim.metrics import Metrics, Outcome
from sweep.sim.model_stack import stack_models
from sweep.study.load import episodes, loads_study

from poison import nan_speed
from small_study import SPHERES, small_study

# Goals at different distances at 0.3 m/s (success once the tail axle is past the goal:
# from about 1.8 s on), one out of reach (timeout); design pairs differ in the batched
# model leaves.
STUDY = small_study(
    "lane_queue", 7, {"family": "flat", "distance": [0.02, 0.1, 0.2, 9.0]},
    design={"link_length": [0.08, 0.1]}, controller={"speed": 0.3}, episode={"duration": 3.0},
    physics=SPHERES)
POISONED = 2  # its speed command is NaN: it diverges at its first tick
LANES = 3


@pytest.fixture(scope="module")
def runs():
    from sweep.sim.backends.mjx import batch_rollout

    study = loads_study(STUDY, file="lane_queue.toml")
    (chunk,) = plan_chunks(episodes(study), 8)
    group = build_chunk(study, chunk)
    group = nan_speed(group, POISONED)
    model, axes = stack_models([s.model for s in group.scenes])
    today = jax.tree.map(np.asarray, batch_rollout(group.program, group.substeps, axes)(
        model, group.params))
    runner = MjxRunner(lanes=LANES)
    queued = runner(group, (chunk.group, 8))
    return group, today, queued, runner


def test_queued_lanes_give_every_episode_its_metrics(runs):
    _, today, queued, _ = runs
    outcomes = set(today.outcome.tolist())
    assert {Outcome.SUCCESS, Outcome.TIMEOUT, Outcome.DIVERGED} <= outcomes
    assert len(set(today.t_end.round(3))) >= 4  # episodes end at many ticks
    np.testing.assert_array_equal(queued.outcome, today.outcome)
    np.testing.assert_array_equal(queued.t_end, today.t_end)
    # Sums over every tick (work, slip) gather float32 rounding of the two programs' contact
    # solves over 150 ticks: 2e-4 relative measured; the states themselves agree to 1e-4.
    # A peak joint torque is one tick's maximum of the contact solve's noisiest output:
    # 5.3e-4 relative measured on an AVX2 CPU (AMD EPYC), within 1e-4 on another.
    loose = {"energy", "slip_sum", "peak_joint_torque"}
    for f in dataclasses.fields(Metrics):
        np.testing.assert_allclose(getattr(queued, f.name), getattr(today, f.name),
                                   rtol=1e-3 if f.name in loose else 1e-4, atol=1e-5,
                                   err_msg=f.name)


def test_the_queue_counts_its_lane_ticks(runs):
    group, today, _, runner = runs
    ticks = np.rint(today.t_end / group.program.control_dt).astype(int)
    # A lane-tick is decided when it advanced a running episode: one per interval run.
    assert runner.decided == ticks.sum()
    # Three lanes on eight episodes: the loop runs at least the busiest lane's share, and
    # never as long as the eight episodes one after another.
    iterations = runner.lane_ticks // LANES
    assert runner.lane_ticks % LANES == 0
    assert (ticks.sum() + len(ticks)) / LANES <= iterations < (ticks + 1).sum()
    assert runner.decided / runner.lane_ticks > ticks.sum() / (len(ticks) * ticks.max())
