"""On the native backend the next chunk is built on a second thread while one steps: each
chunk is built once, off the stepping thread, and the stored rows are those of chunks run
one at a time, also when chunks do not fit (at build or at run) and are run in pieces."""
from __future__ import annotations

import threading

import jax
import pandas as pd
import pytest

from sweep.sim.backends import native as native_batch

from sweep.run import runner
from sweep.run.storage import load_results
from sweep.study.load import loads_study
from tests.run.test_memory_split import STUDY


@pytest.fixture(scope="module")
def expected(tmp_path_factory):
    study = loads_study(STUDY, file="prefetch.toml")
    out = tmp_path_factory.mktemp("one")
    runner.run_study(study, str(out), backend="mujoco", chunk_size=5)
    return load_results(out).sort_values("episode_id").reset_index(drop=True)


def _rows(out) -> pd.DataFrame:
    return load_results(out).sort_values("episode_id").reset_index(drop=True)


def test_chunks_are_built_once_each_beside_the_stepping_thread(tmp_path, monkeypatch, expected):
    real, builds = runner.build_chunk, []

    def counted(study_, chunk, pad_to=0):
        builds.append((chunk.chunk_id, threading.get_ident()))
        return real(study_, chunk, pad_to=pad_to)

    monkeypatch.setattr(runner, "build_chunk", counted)
    study = loads_study(STUDY, file="prefetch.toml")
    runner.run_study(study, str(tmp_path), backend="mujoco", chunk_size=2)
    ids = [c for c, _ in builds]
    assert len(ids) == 3 and len(set(ids)) == 3  # 5 episodes in chunks of 2, each built once
    assert all(t != threading.get_ident() for _, t in builds)
    pd.testing.assert_frame_equal(_rows(tmp_path), expected)


def test_a_prebuilt_chunk_too_big_to_run_is_run_in_pieces(tmp_path, monkeypatch, expected):
    real, sizes = native_batch.run_group, []

    def one_at_a_time(group, nthread=0):
        sizes.append(len(group.scenes))
        if len(group.scenes) > 1:
            raise jax.errors.JaxRuntimeError("RESOURCE_EXHAUSTED: Out of memory")
        return real(group, nthread=nthread)

    monkeypatch.setattr(native_batch, "run_group", one_at_a_time)
    study = loads_study(STUDY, file="prefetch.toml")
    runner.run_study(study, str(tmp_path), backend="mujoco", chunk_size=2, log=lambda m: None)
    assert sizes == [2, 1, 1, 1, 1, 1]  # the first chunk fails whole, then all in pieces
    pd.testing.assert_frame_equal(_rows(tmp_path), expected)


def test_a_chunk_too_big_to_build_ahead_is_rebuilt_in_pieces(tmp_path, monkeypatch, expected):
    real = runner.build_chunk

    def small_host(study_, chunk, pad_to=0):
        if len(chunk.episodes) > 1:
            raise MemoryError("host out of memory")
        return real(study_, chunk, pad_to=pad_to)

    monkeypatch.setattr(runner, "build_chunk", small_host)
    study = loads_study(STUDY, file="prefetch.toml")
    runner.run_study(study, str(tmp_path), backend="mujoco", chunk_size=2, log=lambda m: None)
    pd.testing.assert_frame_equal(_rows(tmp_path), expected)
