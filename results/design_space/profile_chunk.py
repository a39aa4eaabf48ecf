"""Where one native chunk's time goes: build, then run, split into the physics
(`Batch.step`, on the thread pool) and the rest of each control tick (reading the state,
the batched JAX controller, the outcome check: serial, while the pool waits). One JSON
line for the second chunk of a metric of design_space.toml, run once untimed for the
compiles, then timed twice: with the tick gathered onto the episodes still running (the
default) and with every episode ticked to the end. JAX places the controller tick on its
default device; run it again under JAX_PLATFORMS=cpu to compare.
    python results/design_space/profile_chunk.py [METRIC] [CHUNK_SIZE]"""
import json
import sys
import time

import jax
from mujoco.batch import Batch

from sweep.assemble import build_chunk
from sweep.envelope import load_envelopes, metric_study
from sweep.native_batch import run_group
from sweep.storage import plan_chunks
from sweep.study import episodes

FILE = "studies/design_space.toml"
name = sys.argv[1] if len(sys.argv) > 1 else "max_trench_width"
size = int(sys.argv[2]) if len(sys.argv) > 2 else 256
metric = next(m for m in load_envelopes(FILE)[1] if m.name == name)
study = metric_study(metric, metric.coarse, FILE)
chunks = plan_chunks(episodes(study), size)  # the second chunk is timed (or the only one)
stepping = {"s": 0.0, "calls": 0}
_step = Batch.step


def timed_step(self, *args, **kwargs):
    t = time.perf_counter()
    out = _step(self, *args, **kwargs)
    stepping["s"] += time.perf_counter() - t
    stepping["calls"] += 1
    return out


def timed(group, **kwargs) -> dict:
    stepping.update(s=0.0, calls=0)
    t = time.perf_counter()
    m = run_group(group, **kwargs)
    run = time.perf_counter() - t
    return {"run_s": round(run, 2), "step_s": round(stepping["s"], 2),
            "tick_s": round(run - stepping["s"], 2), "ticks": stepping["calls"],
            "mean_t_end": round(float(m.t_end.mean()), 2)}


t0 = time.perf_counter()
group = build_chunk(study, chunks[min(1, len(chunks) - 1)])
build = time.perf_counter() - t0
run_group(group)  # compiles the controller tick at each size this chunk gathers to
run_group(group, min_tick_batch=size)
Batch.step = timed_step
print(json.dumps({"metric": name, "jax": jax.default_backend(), "chunk": size,
                  "build_s": round(build, 2), "gathered": timed(group),
                  "ticked_to_the_end": timed(group, min_tick_batch=size)}))
