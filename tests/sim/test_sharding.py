"""Sharding one chunk over several devices: the batch is really split, outcomes are the
one-device outcomes, and the metrics agree to float rounding.

Not bit for bit: XLA's code for a lane depends on the batch shape it is compiled for, and
a chunk of 8 split over 4 devices runs batches of 2; the same ~1e-5 relative differences
appear between batch 8 and batch 2 on one device (measured over 0.3 s: progress
2.4e-6 m, energy 7e-5 J of 0.86, peak torque ratio 1.6e-5 of 0.06, summed slip 5e-4),
while the sharded batch of 8 (2 per device) equals a one-device batch of 2 with the same
model axes bit for bit (probed 2026-12-15): the per-device batch, not the device count,
decides the bits, so running whole chunks per device would make rows identical. Run on CPU with XLA's fake host devices (`--xla_force_host_platform_device_count=4`)
in a subprocess, since the device count is fixed when JAX starts; a 3-module robot on flat
ground for 0.3 s keeps the two MJX compiles (one- and four-device) to a few minutes.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

from small_study import SPHERES, small_study

SCRIPT = r'''
import json, sys
import jax
import numpy as np
from sweep.sim.model_stack import stack_models
from sweep.sim.backends.mjx import batch_rollout, sharded_rollout
from sweep.run.runner import build_chunk
from sweep.run.storage import plan_chunks
from sweep.study.load import episodes, loads_study

study = loads_study(sys.argv[1], file="sharding.toml")
(chunk,) = plan_chunks(episodes(study), 8)
group = build_chunk(study, chunk)
model, axes = stack_models([s.model for s in group.scenes])
devices = jax.local_devices()
one = batch_rollout(group.program, group.substeps, axes)(
    jax.device_put(model, devices[0]), jax.device_put(group.params, devices[0]))
out = sharded_rollout(group.program, group.substeps, axes)(model, group.params)
shards = {str(s.device) for s in jax.tree.leaves(out)[0].addressable_shards}
one, out = jax.tree.map(np.asarray, (one, out))
same = {k: bool(np.array_equal(getattr(one, k), getattr(out, k), equal_nan=True))
        for k in ("outcome", "t_end")}
same.update({k: bool(np.allclose(getattr(one, k), getattr(out, k), rtol=1e-3, atol=1e-4,
                                 equal_nan=True))
             for k in ("progress", "energy", "peak_joint_torque", "slip_sum")})
# The engine's own path (run_study -> MjxRunner -> sharded rollout -> Parquet) stores
# the sharded run's metrics for each episode.
from sweep.run.runner import run_study
from sweep.run.storage import MANIFEST, load_results
run_study(study, sys.argv[2], backend="mjx", chunk_size=8)
rows = load_results(sys.argv[2]).set_index("episode_id")
ids = [ep.episode_id for ep in chunk.episodes]
from sweep.sim.metrics import Outcome
stored = (np.array_equal(rows.loc[ids, "progress"].to_numpy(), out.progress.astype(float))
          and list(rows.loc[ids, "outcome"]) == [Outcome(int(o)).name.lower() for o in out.outcome])
diff = {k: float(np.max(np.abs(getattr(one, k) - getattr(out, k))))
        for k in ("progress", "energy", "peak_joint_torque", "slip_sum")}
print(json.dumps({"devices": len(devices), "shards": len(shards), "same": same, "diff": diff,
                  "outcomes": one.outcome.tolist(), "stored": stored,
                  "device_column": json.loads(open(sys.argv[2] + "/" + MANIFEST).readline())["device"]}))
'''

STUDY = small_study("sharding", 4, {"family": "flat", "distance": [0.5, 1.0]}, trials=2,
                    design={"link_length": [0.08, 0.1]}, episode={"duration": 0.3},
                    physics=SPHERES)


def test_four_device_sharding_matches_one_device_and_the_engine_stores_it(tmp_path):
    env = dict(os.environ, JAX_PLATFORMS="cpu",
               XLA_FLAGS=os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4")
    proc = subprocess.run([sys.executable, "-c", SCRIPT, STUDY, str(tmp_path / "out")], env=env,
                          capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["devices"] == 4 and result["shards"] == 4  # the batch really was split
    assert all(result["same"].values()), (result["same"], result["diff"])
    assert len(result["outcomes"]) == 8
    assert result["stored"]  # `sweep run --backend mjx` stored exactly the sharded metrics
    assert result["device_column"].endswith("x4")
