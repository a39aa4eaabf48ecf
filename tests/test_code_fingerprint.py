"""The manifest's code fingerprint (sweep/fingerprint.py) and what a resume does with it."""
from __future__ import annotations

import json

from sweep import fingerprint, storage
from sweep.fingerprint import code_fingerprint
from sweep.storage import open_store, plan_chunks
from sweep.study import episodes

from test_storage import rows, study


def _tree(root):
    for rel, text in {"controller_jax/ftl.py": "a = 1\n", "models/robot/robot.xml": "<mujoco/>\n",
                      "sweep/native.py": "b = 2\n", "sweep/report.py": "c = 3\n"}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)


def test_fingerprint_follows_outcome_code_only(tmp_path):
    _tree(tmp_path)
    base = code_fingerprint(tmp_path)
    assert code_fingerprint(tmp_path) == base and len(base) == 16
    (tmp_path / "sweep/report.py").write_text("c = 4\n")  # presentation only
    (tmp_path / "sweep/__pycache__").mkdir()
    (tmp_path / "sweep/__pycache__/native.cpython-311.pyc").write_bytes(b"\0")
    assert code_fingerprint(tmp_path) == base
    for rel in ("controller_jax/ftl.py", "models/robot/robot.xml", "sweep/native.py"):
        before = (tmp_path / rel).read_text()
        (tmp_path / rel).write_text(before + "# edit\n")
        assert code_fingerprint(tmp_path) != base, rel
        (tmp_path / rel).write_text(before)
    (tmp_path / "models/new.py").write_text("")  # a new module counts too
    assert code_fingerprint(tmp_path) != base


def test_the_repository_fingerprint_covers_the_controller_and_not_the_cli():
    names = {p.relative_to(fingerprint.ROOT).as_posix() for p in fingerprint.source_files()}
    assert {"controller_jax/operators.py", "sweep/controllers.py", "sweep/native_batch.py"} <= names
    assert not {"sweep/cli.py", "sweep/report.py", "sweep/storage.py"} & names


def test_resume_under_other_code_is_flagged_and_recorded(tmp_path, monkeypatch):
    s, out = study(), tmp_path / "out"
    chunks = plan_chunks(episodes(s), 3)
    monkeypatch.setattr(storage, "code_fingerprint", lambda: "a" * 16)
    store = open_store(out, s, "native", "cpu", 3)
    assert store.header["code"] == "a" * 16 and store.code_changed is None
    store.write_chunk(chunks[0].chunk_id, rows(chunks[0]))
    assert open_store(out, s, "native", "cpu", 3, resume=True).code_changed is None
    monkeypatch.setattr(storage, "code_fingerprint", lambda: "b" * 16)
    store = open_store(out, s, "native", "cpu", 3, resume=True)
    assert store.code_changed == ("a" * 16, "b" * 16)
    store.write_chunk(chunks[1].chunk_id, rows(chunks[1]))
    lines = [json.loads(x) for x in (out / "manifest.jsonl").read_text().splitlines()]
    assert [x["kind"] for x in lines] == ["header", "chunk", "resume", "chunk"]
    assert lines[0]["code"] == "a" * 16 and lines[2]["code"] == "b" * 16
