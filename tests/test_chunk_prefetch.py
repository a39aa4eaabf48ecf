"""On the native backend the next chunk is built on a second thread while one steps: each
chunk is built once, off the stepping thread, and the stored rows are those of chunks run
one at a time (the memory-split test covers a prebuilt chunk that does not fit)."""
from __future__ import annotations

import threading

import pandas as pd

from sweep import runner
from sweep.storage import load_results
from sweep.study import loads_study
from tests.test_memory_split import STUDY


def test_chunks_are_built_once_each_beside_the_stepping_thread(tmp_path, monkeypatch):
    study = loads_study(STUDY, file="prefetch.toml")
    runner.run_study(study, str(tmp_path / "one"), backend="mujoco", chunk_size=5)
    expected = load_results(tmp_path / "one").sort_values("episode_id").reset_index(drop=True)

    real, builds = runner.build_chunk, []

    def counted(study_, chunk, pad_to=0):
        builds.append((chunk.chunk_id, threading.get_ident()))
        return real(study_, chunk, pad_to=pad_to)

    monkeypatch.setattr(runner, "build_chunk", counted)
    runner.run_study(study, str(tmp_path / "three"), backend="mujoco", chunk_size=2)
    got = load_results(tmp_path / "three").sort_values("episode_id").reset_index(drop=True)

    ids = [c for c, _ in builds]
    assert len(ids) == 3 and len(set(ids)) == 3  # 5 episodes in chunks of 2, each built once
    assert all(t != threading.get_ident() for _, t in builds)
    pd.testing.assert_frame_equal(got, expected)
