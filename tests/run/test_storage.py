"""Result storage: atomic chunks, a manifest that survives kills, safe resume rules, a
folder pandas reads as a Parquet dataset."""
from __future__ import annotations

import dataclasses
import json
import os
import stat
from pathlib import Path

import pandas as pd
import pytest

from sweep.run import storage
from sweep.run.storage import StorageError, load_results, open_store, plan_chunks
from sweep.study.load import episodes, loads_study

STUDY = """
[study]
name = "store"
trials = 2
[design]
link_length = [0.0905, 0.1]
[terrain]
family = "stairs"
landing = 2.0
cases = [{ rises = [0.2, 0.2], treads = [0.3] }, { rises = [0.2, 0.2, 0.2], treads = [0.3, 0.3] },
         { rises = [0.25, 0.2], treads = [0.3] }]
[controller]
kind = "ftl"
operator = "straight"
[episode]
duration = 5.0
"""


def study(**changes):
    text = STUDY
    for old, new in changes.items():
        text = text.replace(old, new)
    return loads_study(text, "store.toml")


def rows(chunk) -> pd.DataFrame:
    """What a backend would return for a chunk: one row per episode."""
    return pd.DataFrame({"episode_id": [e.episode_id for e in chunk.episodes],
                         "trial": [e.trial for e in chunk.episodes],
                         "progress": [0.1 * e.trial for e in chunk.episodes]})


def run(out, s, chunk_size=3, resume=False, force=False, stop_after=None):
    store = open_store(out, s, "native", "cpu", chunk_size, resume=resume, force=force)
    for k, chunk in enumerate(plan_chunks(episodes(s), chunk_size)):
        if stop_after is not None and k >= stop_after:
            break
        if chunk.chunk_id not in store.done:
            store.write_chunk(chunk.chunk_id, rows(chunk))
    return store


def test_chunk_plan_is_deterministic_complete_and_grouped():
    s = study()
    eps = episodes(s)
    a, b = plan_chunks(eps, 3), plan_chunks(episodes(study()), 3)
    assert [c.chunk_id for c in a] == [c.chunk_id for c in b]
    assert [[e.episode_id for e in c.episodes] for c in a] == \
        [[e.episode_id for e in c.episodes] for c in b]
    flat = [e.episode_id for c in a for e in c.episodes]
    assert sorted(flat) == sorted(e.episode_id for e in eps) and len(set(flat)) == len(eps)
    assert all(len(c.episodes) <= 3 and {e.group for e in c.episodes} == {c.group} for c in a)
    # 2 groups (2 and 3 risers): 8 episodes -> 3 chunks, 4 -> 2 chunks
    assert sorted(len(c.episodes) for c in a) == [1, 2, 3, 3, 3]
    assert len({c.chunk_id for c in a}) == 5
    assert all(c.file_name == f"chunk-{c.chunk_id}.parquet" for c in a)
    with pytest.raises(ValueError):
        plan_chunks(eps, 0)


def test_write_and_resume_round_trip(tmp_path):
    s = study()
    out = tmp_path / "out"
    run(out, s)
    header = json.loads((out / storage.MANIFEST).read_text().splitlines()[0])
    assert header["study_hash"] == s.study_hash and header["chunk_size"] == 3
    assert header["spec"] == s.spec_dict and "numpy" in header["versions"]
    assert header["backend"] == "native" and header["seed"] == s.seed
    full = load_results(out)
    assert sorted(full.episode_id) == sorted(e.episode_id for e in episodes(s))
    store = open_store(out, s, "native", "cpu", 3, resume=True)
    assert store.done == {c.chunk_id for c in plan_chunks(episodes(s), 3)}
    with pytest.raises(StorageError, match="already stored"):
        store.write_chunk(next(iter(store.done)), full.iloc[:1])


def test_resume_after_a_kill_gives_the_uninterrupted_rows(tmp_path):
    s = study()
    reference = load_results(run(tmp_path / "ref", s).out_dir)
    out = tmp_path / "out"
    run(out, s, stop_after=2)
    chunks = plan_chunks(episodes(s), 3)
    # killed while writing chunk 2: its file is on disk, its manifest line is torn; a temp
    # file of chunk 3 and a stray parquet file lie around
    rows(chunks[2]).to_parquet(out / chunks[2].file_name)
    with open(out / storage.MANIFEST, "ab") as f:
        f.write(b'{"kind": "chunk", "chunk": "' + chunks[2].chunk_id.encode())
    (out / f".{chunks[3].file_name}.tmp-999").write_bytes(b"PAR1 half a file")
    rows(chunks[4]).to_parquet(out / "chunk-stray-0000.parquet")
    partial = load_results(out)
    assert len(partial) == len(chunks[0].episodes) + len(chunks[1].episodes)
    with pytest.raises(StorageError, match="already holds"):
        run(out, s)
    store = run(out, s, resume=True)
    assert len(store.done) == len(chunks)
    got = load_results(out)
    assert not got.episode_id.duplicated().any()
    key = ["episode_id"]
    pd.testing.assert_frame_equal(got.sort_values(key).reset_index(drop=True),
                                  reference.sort_values(key).reset_index(drop=True))
    lines = (out / storage.MANIFEST).read_text().splitlines()
    assert all(json.loads(line) for line in lines)  # the torn line was cut, not kept
    kinds = [json.loads(line)["kind"] for line in lines]
    assert kinds.count("resume") == 1 and kinds[kinds.index("resume") + 1] == "chunk"


def test_a_resume_with_nothing_left_leaves_the_manifest_as_it_was(tmp_path):
    s = study()
    out = tmp_path / "out"
    run(out, s)
    before = (out / storage.MANIFEST).read_bytes()
    store = run(out, s, resume=True)
    assert store.done == {c.chunk_id for c in plan_chunks(episodes(s), 3)}
    assert (out / storage.MANIFEST).read_bytes() == before


def test_resume_with_a_changed_study_is_refused_naming_the_change(tmp_path):
    out = tmp_path / "out"
    run(out, study(), stop_after=1)
    with pytest.raises(StorageError, match=r"\[design\] link_length"):
        open_store(out, study(**{"0.0905, 0.1": "0.0905, 0.095"}), "native", "cpu", 3,
                   resume=True)
    with pytest.raises(StorageError, match=r"\[episode\] duration"):
        open_store(out, study(**{"5.0": "6.0"}), "native", "cpu", 3, resume=True)
    with pytest.raises(StorageError, match="chunk_size 3 -> 4"):
        open_store(out, study(), "native", "cpu", 4, resume=True)
    with pytest.raises(StorageError, match="backend"):
        open_store(out, study(), "mjx", "cpu", 3, resume=True)
    assert len(load_results(out)) == 3  # refusals left the results alone


def test_other_study_needs_resume_or_force_and_force_wipes(tmp_path):
    out = tmp_path / "out"
    run(out, study())
    other = study(**{'"store"': '"other"'})
    with pytest.raises(StorageError, match="'store'.*--force"):
        open_store(out, other, "native", "cpu", 3)
    (out / "notes.txt").write_text("mine")
    store = open_store(out, other, "native", "cpu", 3, force=True)
    assert store.done == set() and load_results(out).empty
    assert not list(out.glob("chunk-*.parquet")) and (out / "notes.txt").exists()


def test_listed_chunk_file_missing_is_an_error(tmp_path):
    out = tmp_path / "out"
    run(out, study())
    next(out.glob("chunk-*.parquet")).unlink()
    with pytest.raises(StorageError, match="missing"):
        load_results(out)
    with pytest.raises(StorageError, match="missing"):
        open_store(out, study(), "native", "cpu", 3, resume=True)


def test_damaged_chunk_file_is_a_storage_error_naming_it(tmp_path):
    out = tmp_path / "out"
    store = run(out, study())
    chunk = min(store.done)
    path = out / store.entries[chunk]["file"]
    path.write_bytes(path.read_bytes()[:40])  # e.g. a disk error or a bad copy after the write
    with pytest.raises(StorageError, match=rf"{path.name} .*unreadable"):
        load_results(out)
    resumed = open_store(out, study(), "native", "cpu", 3, resume=True)
    planned = next(c for c in plan_chunks(episodes(study()), 3) if c.chunk_id == chunk)
    with pytest.raises(StorageError, match="unreadable"):
        resumed.short(planned)


def test_corrupt_manifest_line_before_the_end_is_an_error(tmp_path):
    out = tmp_path / "out"
    run(out, study())
    lines = (out / storage.MANIFEST).read_bytes().split(b"\n")
    lines[1] = b"garbage"
    (out / storage.MANIFEST).write_bytes(b"\n".join(lines))
    with pytest.raises(StorageError, match="line 2 is corrupt"):
        load_results(out)


def test_uncreatable_folder_is_a_storage_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(StorageError, match="not a folder"):
        open_store(blocker, study(), "native", "cpu", 3)
    with pytest.raises(StorageError, match="cannot create"):
        open_store(blocker / "sub", study(), "native", "cpu", 3)


def test_bad_chunk_size_touches_nothing(tmp_path):
    out = tmp_path / "never"
    with pytest.raises(StorageError, match="chunk size"):
        open_store(out, study(), "native", "cpu", 0)
    assert not out.exists()


def test_read_only_folder_is_a_storage_error(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as root: chmod does not make the folder read-only")
        with pytest.raises(StorageError, match="read-only"):
            open_store(ro, study(), "native", "cpu", 3)
        with pytest.raises(StorageError, match="cannot create"):
            open_store(ro / "sub", study(), "native", "cpu", 3)
    finally:
        ro.chmod(stat.S_IRWXU)


def test_write_is_atomic_and_leaves_no_temp_files(tmp_path, monkeypatch):
    out = tmp_path / "out"
    s = study()
    store = open_store(out, s, "native", "cpu", 3)
    chunk = plan_chunks(episodes(s), 3)[0]

    def die(*args, **kwargs):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(pd.DataFrame, "to_parquet", die)
    with pytest.raises(StorageError, match="No space left"):
        store.write_chunk(chunk.chunk_id, rows(chunk))
    assert sorted(p.name for p in Path(out).iterdir()) == [storage.MANIFEST]
    assert store.done == set()


def test_a_finished_folder_opens_with_nothing_to_run_and_an_unfinished_one_is_refused(tmp_path):
    s, out = study(), tmp_path / "out"
    plan = plan_chunks(episodes(s), 3)
    run(out, s, stop_after=2)
    with pytest.raises(StorageError, match=r"unfinished run of the same study \(2 of 5 chunks "
                                           r"done\); resume it \(--resume\)"):
        open_store(out, s, "native", "cpu", 3, plan=plan)
    assert open_store(out, s, "native", "cpu", 3, plan=plan[:2]).missing(plan[:2]) == []
    run(out, s, resume=True)
    before = (out / storage.MANIFEST).read_bytes()
    store = open_store(out, s, "native", "cpu", 3, plan=plan)
    assert store.done == {c.chunk_id for c in plan} and store.missing(plan) == []
    assert (out / storage.MANIFEST).read_bytes() == before
    # a chunk stored short (a --limit run) is not done: only the one-episode chunk is
    short = tmp_path / "short"
    store = open_store(short, s, "native", "cpu", 3)
    for chunk in plan:
        cut = dataclasses.replace(chunk, episodes=chunk.episodes[:1])
        store.write_chunk(chunk.chunk_id, rows(cut))
    with pytest.raises(StorageError, match=r"\(1 of 5 chunks done\)"):
        open_store(short, s, "native", "cpu", 3, plan=plan)


def test_a_finished_folder_of_other_settings_is_still_refused_without_resume_advice(tmp_path):
    s, out = study(), tmp_path / "out"
    run(out, s)
    plan = plan_chunks(episodes(s), 3)
    for args, words in (((study(**{"5.0": "6.0"}), "native", "cpu", 3), "results of study 'store'"),
                        ((s, "mjx", "cpu", 3), "backend 'native', chunk size 3"),
                        ((s, "native", "cpu", 4), "backend 'native', chunk size 3")):
        with pytest.raises(StorageError, match=words) as e:
            open_store(out, *args, plan=plan)
        assert "--force" in str(e.value) and "--resume" not in str(e.value)


def test_pandas_reads_the_folder_into_the_rows_load_results_gives(tmp_path):
    s, out = study(), tmp_path / "out"
    run(out, s, stop_after=2)
    (out / ".chunk-x.parquet.tmp-9").write_bytes(b"PAR1 half a file")  # a kill mid-write
    store = run(out, s, resume=True)
    assert (out / "_manifest.jsonl").is_file() and not (out / "manifest.jsonl").exists()
    key = ["episode_id"]
    got = pd.read_parquet(out).sort_values(key).reset_index(drop=True)
    want = load_results(out).sort_values(key).reset_index(drop=True)
    assert len(want) == len(episodes(s)) and len(store.done) == 5
    pd.testing.assert_frame_equal(got, want)


def test_a_folder_stored_before_the_rename_is_read_and_resumed_under_its_name(tmp_path):
    s, out = study(), tmp_path / "out"
    run(out, s, stop_after=2)
    (out / storage.MANIFEST).rename(out / "manifest.jsonl")
    assert len(load_results(out)) == 6 and len(storage.load_tree(tmp_path)) == 6
    with pytest.raises(StorageError, match="already holds"):
        run(out, s)
    store = run(out, s, resume=True)
    assert store.manifest_path.name == "manifest.jsonl"
    assert not (out / storage.MANIFEST).exists()
    assert len(load_results(out)) == len(episodes(s))
    kinds = [json.loads(x)["kind"] for x in (out / "manifest.jsonl").read_text().splitlines()]
    assert kinds == ["header", "chunk", "chunk", "resume", "chunk", "chunk", "chunk"]
    (out / storage.MANIFEST).write_bytes((out / "manifest.jsonl").read_bytes())
    with pytest.raises(StorageError, match="both"):
        load_results(out)
    (out / storage.MANIFEST).unlink()
    store = open_store(out, s, "native", "cpu", 3, force=True)  # starts over under the new name
    assert sorted(p.name for p in out.iterdir()) == [storage.MANIFEST]
