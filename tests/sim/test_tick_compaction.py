"""Once few episodes of a native batch still run, the controller tick moves to a gathered
sub-batch of them: the metrics are those of ticking every episode to the end."""
from __future__ import annotations

import jax
import numpy as np

from sweep.sim.backends import native as native_batch
from sweep.run.assemble import build_chunk
from sweep.sim.metrics import Outcome
from sweep.run.storage import plan_chunks
from sweep.study.load import episodes, loads_study

from small_study import small_study

STUDY = small_study(
    "tick_compaction", 3,
    {"family": "flat", "distance": [round(0.02 + 0.05 * i, 2) for i in range(15)] + [9.0]},
    controller={"speed": 0.3}, episode={"duration": 5.5})


def test_compacted_ticks_give_the_metrics_of_ticking_everything(monkeypatch):
    study = loads_study(STUDY, file="tick_compaction.toml")
    (chunk,) = plan_chunks(episodes(study), 16)
    group = build_chunk(study, chunk)
    whole = native_batch.run_group(group, min_tick_batch=len(chunk.episodes))  # never gathers

    sizes = []
    real = native_batch._write_back
    monkeypatch.setattr(native_batch, "_write_back",
                        lambda final, rows, m: sizes.append(len(rows)) or real(final, rows, m))
    gathered = native_batch.run_group(build_chunk(study, chunk), min_tick_batch=1)

    assert sizes[0] == 16 and len(sizes) >= 3 and sizes[-1] < 4  # it did shrink, twice or more
    outcomes = np.asarray(whole.outcome)
    assert len(set(np.asarray(whole.t_end).round(2))) > 8  # episodes end at many ticks
    assert (outcomes == Outcome.TIMEOUT).sum() == 1  # the 9 m one runs to the end
    for a, b in zip(jax.tree.leaves(whole), jax.tree.leaves(gathered)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
