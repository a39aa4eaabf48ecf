"""The manifest's code fingerprint (sweep/fingerprint.py) and what a resume does with it."""
from __future__ import annotations

import ast
import json
import sys

import pytest

from sweep.run import fingerprint

from sweep.run import storage
from sweep.run.fingerprint import code_fingerprint
from sweep.run.storage import open_store, plan_chunks
from sweep.study.load import episodes

from test_storage import rows, study


def _tree(root):
    for rel, text in {"controller_jax/ftl.py": 'def f():\n    """Eq. 1."""\n    return 1\n',
                      "models/robot/robot.xml": '<mujoco><geom size="0.05"/></mujoco>\n',
                      "models/terrain.toml": "height = 0.2\n",
                      "sweep/sim/native.py": "b = 2\n", "sweep/analysis/report.py": "c = 3\n"}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)


def _edited(root, rel, old, new):
    before = (root / rel).read_text()
    (root / rel).write_text(before.replace(old, new))
    assert (root / rel).read_text() != before, (rel, old)
    fp = code_fingerprint(root)
    (root / rel).write_text(before)
    return fp


def test_fingerprint_follows_outcome_code_only(tmp_path):
    _tree(tmp_path)
    base = code_fingerprint(tmp_path)
    assert code_fingerprint(tmp_path) == base and len(base) == 16
    (tmp_path / "sweep/analysis/report.py").write_text("c = 4\n")  # presentation only
    (tmp_path / "sweep/sim/__pycache__").mkdir()
    (tmp_path / "sweep/sim/__pycache__/native.cpython-311.pyc").write_bytes(b"\0")
    assert code_fingerprint(tmp_path) == base
    for rel, old, new in [("controller_jax/ftl.py", "return 1", "return 2"),
                          ("models/robot/robot.xml", '"0.05"', '"0.06"'),
                          ("models/terrain.toml", "0.2", "0.3"),
                          ("sweep/sim/native.py", "b = 2", "b = 2.5")]:
        assert _edited(tmp_path, rel, old, new) != base, rel
    (tmp_path / "models/new.py").write_text("")  # a new module counts too
    assert code_fingerprint(tmp_path) != base


def test_comments_docstrings_and_layout_leave_the_fingerprint_alone(tmp_path):
    _tree(tmp_path)
    base = code_fingerprint(tmp_path)
    for rel, old, new in [("controller_jax/ftl.py", '"""Eq. 1."""', '"""Eq. (1), reworded."""'),
                          ("controller_jax/ftl.py", "return 1", "return (1)  # why"),
                          ("models/robot/robot.xml", "<geom", "<!-- wheel --><geom"),
                          ("models/terrain.toml", "height = 0.2", "# [m]\nheight   = 0.2")]:
        assert _edited(tmp_path, rel, old, new) == base, (rel, new)
    # a string that is not a docstring is code
    assert _edited(tmp_path, "sweep/sim/native.py", "b = 2", "b = 2\n'x'") != base


# one snippet with a class, a def, optional fields left out, a None in a list, an f-string
SNIPPET = ("class A(B, k=1):\n    def f(self, x: int = None) -> None:\n"
           "        return {'a': x, **y}[0] if x else f'{x!r:>3}'\n")
_BODY = ("Return(value=IfExp(test=Name(id='x', ctx=Load()), body=Subscript(value=Dict("
         "keys=[Constant(value='a'), None], values=[Name(id='x', ctx=Load()), Name(id='y', "
         "ctx=Load())]), slice=Constant(value=0), ctx=Load()), orelse=JoinedStr(values=["
         "FormattedValue(value=Name(id='x', ctx=Load()), conversion=114, format_spec="
         "JoinedStr(values=[Constant(value='>3')]))])))")
_ARGS = ("arguments(posonlyargs=[], args=[arg(arg='self'), arg(arg='x', annotation=Name("
         "id='int', ctx=Load()))], kwonlyargs=[], kw_defaults=[], defaults=[Constant(value=None)])")


def _module(type_params):
    return (f"Module(body=[ClassDef(name='A', bases=[Name(id='B', ctx=Load())], keywords=["
            f"keyword(arg='k', value=Constant(value=1))], body=[FunctionDef(name='f', "
            f"args={_ARGS}, body=[{_BODY}], decorator_list=[], returns=Constant(value=None)"
            f"{type_params})], decorator_list=[]{type_params})], type_ignores=[])")


def test_the_tree_is_written_as_python_3_11_dumps_it_on_any_python():
    # the expected strings are ast.dump(ast.parse(SNIPPET)) from Python 3.11.7 and 3.12.1;
    # 3.12's adds type_params=[], and 3.13's ast.dump drops empty fields: without
    # dump_tree the device host's Python 3.12 gave this code another fingerprint
    tree = ast.parse(SNIPPET)
    assert fingerprint.dump_tree(tree) == _module("")
    assert fingerprint.dump_tree(tree, as_312=True) == _module(", type_params=[]")
    if sys.version_info[:2] in {(3, 11), (3, 12)}:  # and the running Python agrees
        as_312 = sys.version_info[:2] == (3, 12)
        for path in fingerprint.source_files():
            if path.suffix == ".py":
                tree = ast.parse(path.read_bytes())
                assert fingerprint.dump_tree(tree, as_312) == ast.dump(tree), path


@pytest.mark.parametrize("legacy", ["bytes", "python 3.12"])
def test_a_folder_stored_under_a_legacy_fingerprint_resumes_unflagged(tmp_path, legacy):
    s, out = study(), tmp_path / "out"
    chunks = plan_chunks(episodes(s), 3)
    store = open_store(out, s, "native", "cpu", 3)
    store.write_chunk(chunks[0].chunk_id, rows(chunks[0]))
    lines = (out / storage.MANIFEST).read_text().splitlines()
    header = json.loads(lines[0])
    assert header["code"] == code_fingerprint() != fingerprint.byte_fingerprint()
    header["code"] = (fingerprint.byte_fingerprint() if legacy == "bytes"  # as it once was
                      else fingerprint.python312_fingerprint())
    assert header["code"] in fingerprint.legacy_fingerprints()
    (out / storage.MANIFEST).write_text("\n".join([json.dumps(header)] + lines[1:]) + "\n")
    assert open_store(out, s, "native", "cpu", 3, resume=True).code_changed is None
    header["code"] = "0" * 16
    (out / storage.MANIFEST).write_text("\n".join([json.dumps(header)] + lines[1:]) + "\n")
    assert open_store(out, s, "native", "cpu", 3, resume=True).code_changed == \
        ("0" * 16, code_fingerprint())


def test_the_repository_fingerprint_covers_the_controller_and_not_the_cli():
    names = {p.relative_to(fingerprint.ROOT).as_posix() for p in fingerprint.source_files()}
    assert {"controller_jax/operators.py", "sweep/sim/controllers/ftl.py",
            "sweep/sim/backends/native.py", "sweep/sim/metrics.py"} <= names
    # what plans, stores or presents results lies outside sweep/sim: nothing to exclude
    assert all(n.startswith(("controller_jax/", "models/", "sweep/sim/")) for n in names)
    assert not {"sweep/cli.py", "sweep/analysis/report.py", "sweep/run/storage.py"} & names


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
    lines = [json.loads(x) for x in (out / storage.MANIFEST).read_text().splitlines()]
    assert [x["kind"] for x in lines] == ["header", "chunk", "resume", "chunk"]
    assert lines[0]["code"] == "a" * 16 and lines[2]["code"] == "b" * 16
