"""A chunk that does not fit the device is run in pieces, with a message, and stores the
rows an unsplit run stores (same chunk ids, no lost or duplicated episodes)."""
from __future__ import annotations

import jax
import pandas as pd
import pytest

from sweep.sim.backends import native as native_batch
from sweep.run.runner import ChunkRunner, out_of_memory, run_study
from sweep.run.storage import load_results
from sweep.study.load import loads_study

from small_study import small_study

STUDY = small_study("memory_split", 6, {"family": "flat", "distance": [0.2, 0.3, 0.4, 0.5, 0.6]})


def test_oversized_chunk_is_split_and_rows_match(tmp_path, monkeypatch):
    study = loads_study(STUDY, file="memory_split.toml")
    run_study(study, str(tmp_path / "whole"), backend="mujoco", chunk_size=5)
    expected = load_results(tmp_path / "whole").sort_values("episode_id").reset_index(drop=True)

    real, sizes = native_batch.run_group, []

    def small_device(group, nthread=0):  # a device that holds at most 2 episodes
        sizes.append(len(group.scenes))
        if len(group.scenes) > 2:
            raise jax.errors.JaxRuntimeError("RESOURCE_EXHAUSTED: Out of memory allocating 9 GiB")
        return real(group, nthread=nthread)

    monkeypatch.setattr(native_batch, "run_group", small_device)
    messages: list[str] = []
    run_study(study, str(tmp_path / "split"), backend="mujoco", chunk_size=5,
              log=messages.append)
    got = load_results(tmp_path / "split").sort_values("episode_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(got, expected)
    assert sizes == [5, 3, 2, 1, 2]  # 5 fails, 3 fails, then pieces of 2 (remembered): 2, 1 ... 2
    assert any("do not fit the device" in m and "pieces of" in m for m in messages)


def test_other_errors_are_not_mistaken_for_memory():
    assert out_of_memory(jax.errors.JaxRuntimeError("RESOURCE_EXHAUSTED: out of memory"))
    assert out_of_memory(MemoryError())
    assert not out_of_memory(jax.errors.JaxRuntimeError("INTERNAL: something else"))
    assert not out_of_memory(ValueError("RESOURCE_EXHAUSTED"))


def test_a_single_episode_that_does_not_fit_is_an_error(monkeypatch):
    study = loads_study(STUDY, file="memory_split.toml")

    def no_device(group, nthread=0):
        raise jax.errors.JaxRuntimeError("RESOURCE_EXHAUSTED: Out of memory")

    monkeypatch.setattr(native_batch, "run_group", no_device)
    from sweep.run.storage import plan_chunks
    from sweep.study.load import episodes

    (chunk,) = plan_chunks(episodes(study)[:1], 1)
    with pytest.raises(jax.errors.JaxRuntimeError, match="RESOURCE_EXHAUSTED"):
        ChunkRunner(study, "mujoco", 0, log=lambda m: None)(chunk)
