"""Where one native chunk's time goes: build, then run, split into the physics (the
substeps on `mujoco.batch`'s thread pool) and the rest of each control tick (reading the
state, the batched JAX controller, the outcome check: serial, while the pool waits).

    python -m sweep.tools.profile_chunk [METRIC] [CHUNK_SIZE]

One JSON line for the second chunk of a metric of studies/design_space.toml, run once
untimed for the compiles, then timed twice: with the tick gathered onto the episodes
still running (the default) and with every episode ticked to the end. JAX places the
controller tick on its default device; run it again under JAX_PLATFORMS=cpu to compare.
"""
from __future__ import annotations

import json
import sys
import time

import jax

from sweep.analysis.envelope import load_envelopes, metric_study
from sweep.run.assemble import build_chunk
from sweep.run.storage import plan_chunks
from sweep.sim.backends.native import TickHook, run_group
from sweep.study.load import episodes

FILE = "studies/design_space.toml"


class _PhysicsClock(TickHook):
    """The time from each tick's output to the end of its physics step."""

    def __init__(self) -> None:
        self.s, self.calls, self._t = 0.0, 0, 0.0

    def after_tick(self, carry) -> None:
        self._t = time.perf_counter()

    def after_step(self, batch) -> None:
        self.s += time.perf_counter() - self._t
        self.calls += 1


def timed(group, **kwargs) -> dict:
    clock = _PhysicsClock()
    t = time.perf_counter()
    m = run_group(group, hook=clock, **kwargs)
    run = time.perf_counter() - t
    return {"run_s": round(run, 2), "step_s": round(clock.s, 2),
            "tick_s": round(run - clock.s, 2), "ticks": clock.calls,
            "mean_t_end": round(float(m.t_end.mean()), 2)}


def main(argv: list[str]) -> None:
    name = argv[0] if argv else "max_trench_width"
    size = int(argv[1]) if len(argv) > 1 else 256
    metric = next(m for m in load_envelopes(FILE)[1] if m.name == name)
    study = metric_study(metric, metric.coarse, FILE)
    chunks = plan_chunks(episodes(study), size)  # the second chunk is timed (or the only one)
    t0 = time.perf_counter()
    group = build_chunk(study, chunks[min(1, len(chunks) - 1)])
    build = time.perf_counter() - t0
    run_group(group)  # compiles the controller tick at each size this chunk gathers to
    run_group(group, min_tick_batch=size)
    print(json.dumps({"metric": name, "jax": jax.default_backend(), "chunk": size,
                      "build_s": round(build, 2), "gathered": timed(group),
                      "ticked_to_the_end": timed(group, min_tick_batch=size)}))


if __name__ == "__main__":
    main(sys.argv[1:])
