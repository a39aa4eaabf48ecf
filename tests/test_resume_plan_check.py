"""Resuming checks each stored chunk against the episodes the study plans for it: a chunk a
`--limit` run left short is run again whole, and a chunk holding episodes the study no
longer plans (its resolved designs or terrains changed since) is refused, never mixed in."""
from __future__ import annotations

import dataclasses

import pytest

from sweep.runner import run_study
from sweep.storage import StorageError, load_results
from sweep.study import episodes, loads_study

STUDY = """
[study]
name = "plan_check"
seed = 8
sampling = "grid"
trials = 1

[design]
n_modules = 3
total_mass = 3.0

[terrain]
family = "flat"
distance = [0.2, 0.3, 0.4, 0.5, 0.6, 0.7]

[controller]
kind = "ftl"
operator = "straight"
speed = 0.3

[episode]
duration = 0.3
control_dt = 0.02
"""


@pytest.fixture(scope="module")
def study():
    return loads_study(STUDY, file="plan_check.toml")


def test_a_limited_run_resumed_without_the_limit_runs_every_episode_once(tmp_path, study):
    first = run_study(study, str(tmp_path), backend="mujoco", chunk_size=4, limit=2)
    assert first["episodes"] == 2
    again = run_study(study, str(tmp_path), backend="mujoco", chunk_size=4, resume=True)
    df = load_results(tmp_path)
    assert again["ran"] == 6  # chunk 0 (2 of its 4 stored) again, whole, and chunk 1
    assert len(df) == 6 and df["episode_id"].is_unique
    assert set(df["episode_id"]) == {ep.episode_id for ep in episodes(study)}
    # and once complete, a resume runs nothing
    assert run_study(study, str(tmp_path), backend="mujoco", chunk_size=4, resume=True)["ran"] == 0


def test_a_stored_chunk_of_episodes_the_study_no_longer_plans_is_refused(tmp_path, study):
    eps = episodes(study)
    run_study(study, str(tmp_path), backend="mujoco", chunk_size=4, episodes=eps[:4])
    # what a changed default does: same chunk ids (group and index), other instance ids
    moved = [dataclasses.replace(ep, episode_id=ep.episode_id + "x") for ep in eps]
    with pytest.raises(StorageError, match=r"chunk \S+-0000 .*4 episodes the study no longer plans"):
        run_study(study, str(tmp_path), backend="mujoco", chunk_size=4, resume=True,
                  episodes=moved)
    assert len(load_results(tmp_path)) == 4  # nothing written
