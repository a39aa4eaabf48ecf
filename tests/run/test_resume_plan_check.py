"""Resuming checks the stored chunks against the study's plan: a chunk a `--limit` run
left short is run again and replaces it, a smaller limit runs nothing, and a folder
holding chunks or episodes the study no longer plans (its resolved designs or terrains
changed since) is refused, never mixed in."""
from __future__ import annotations

import dataclasses

import pytest

from sweep.run.runner import run_study
from sweep.run.storage import StorageError, load_results, read_manifest
from sweep.study.load import episodes, loads_study

from small_study import small_study

STUDY = small_study("plan_check", 8, {"family": "flat", "distance": [0.2, 0.3, 0.4, 0.5, 0.6, 0.7]},
                    controller={"speed": 0.3}, episode={"duration": 0.3})


@pytest.fixture(scope="module")
def study():
    return loads_study(STUDY, file="plan_check.toml")


def _run(study, out, **kw):
    return run_study(study, str(out), backend="mujoco", chunk_size=4, **kw)


def test_a_limited_run_resumed_without_the_limit_runs_every_episode_once(tmp_path, study):
    assert _run(study, tmp_path, limit=2)["episodes"] == 2
    again = _run(study, tmp_path, resume=True)
    df = load_results(tmp_path)
    assert again["ran"] == 6  # chunk 0 (2 of its 4 stored) again, whole, and chunk 1
    assert len(df) == 6 and df["episode_id"].is_unique
    assert set(df["episode_id"]) == {ep.episode_id for ep in episodes(study)}
    _, chunks, _ = read_manifest(tmp_path)  # the replacing line is the one read
    assert sorted(e["rows"] for e in chunks.values()) == [2, 4]
    assert _run(study, tmp_path, resume=True)["ran"] == 0  # complete: nothing to run


def test_a_smaller_limit_on_resume_runs_nothing_and_keeps_what_is_stored(tmp_path, study):
    _run(study, tmp_path, limit=5)
    again = _run(study, tmp_path, resume=True, limit=3)
    assert again["ran"] == 0 and len(load_results(tmp_path)) == 5
    assert _run(study, tmp_path, resume=True, limit=6)["ran"] == 2  # chunk 1: 1 stored, 2 now


def test_a_stored_chunk_of_episodes_the_study_no_longer_plans_is_refused(tmp_path, study):
    eps = episodes(study)
    _run(study, tmp_path, episodes=eps[:4])
    # what a changed default does: same chunk ids (group and index), other instance ids
    moved = [dataclasses.replace(ep, episode_id=ep.episode_id + "x") for ep in eps]
    with pytest.raises(StorageError, match=r"chunk \S+-0000 holds 4 episodes the study no longer plans"):
        _run(study, tmp_path, resume=True, episodes=moved)
    assert len(load_results(tmp_path)) == 4  # nothing written


def test_a_stored_chunk_the_plan_does_not_name_is_refused(tmp_path, study):
    eps = episodes(study)
    _run(study, tmp_path, episodes=eps[:4])
    # a changed integer or string default changes the group, and with it the chunk ids
    regrouped = [dataclasses.replace(ep, instance=dataclasses.replace(
        ep.instance, group=ep.instance.group + "|changed")) for ep in eps]
    with pytest.raises(StorageError, match=r"chunk \S+-0000 is not in this study's plan"):
        _run(study, tmp_path, resume=True, episodes=regrouped)
    assert len(load_results(tmp_path)) == 4
