"""`sweep report` of a run folder: success and outcome counts per swept parameter value."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from sweep.analysis.report import write_report
from sweep.analysis.run_report import ReportError, hashable, label, summarize, swept_columns
from sweep.run.storage import MANIFEST, load_results, open_store
from sweep.study.load import loads_study

STUDY = loads_study("""
[study]
name = "report_me"
[terrain]
family = "flat"
[controller]
kind = "ftl"
operator = "straight"
[episode]
duration = 1.0
""", "report_me.toml")


def frame() -> pd.DataFrame:
    """Six episodes: two link lengths, two staircases (rises stored as text, as lists and as
    arrays, as old and new folders hold them), one module count, one operator."""
    return pd.DataFrame({
        "episode_id": list("abcdef"),
        "design.link_length": [0.09, 0.09, 0.09, 0.1, 0.1, 0.1],
        "design.n_modules": [9] * 6,
        "terrain.rises": ["(0.2, 0.2)", [0.2, 0.2], np.array([0.25, 0.2]), "(0.25, 0.2)",
                          "[0.2, 0.2]", [0.25, 0.2]],
        "controller.operator": ["given"] * 6,
        "friction_scale": [0.9, 1.0, 1.1, 0.9, 1.0, 1.1],  # randomised, not a parameter
        "outcome": ["success", "success", "stuck", "success", "fell", "stuck"]})


def test_cells_become_hashable_values_whatever_form_they_were_stored_in():
    assert hashable("(0.2, 0.2)") == hashable([0.2, 0.2]) == hashable(np.array([0.2, 0.2])) \
        == (0.2, 0.2)
    assert hashable("(0.3,)") == (0.3,) and hashable("[]") == ()
    assert hashable("box_climb") == "box_climb" and hashable("(not python") == "(not python"
    assert hashable("(3)") == "(3)" and hashable({"b": [1], "a": 2}) == (("a", 2), ("b", (1,)))
    assert hashable(math.nan) is None and hashable(None) is None
    assert hashable(np.float64(0.1)) == 0.1 and type(hashable(np.int64(3))) is int
    assert [label(v) for v in ((0.2, 0.25), (0.3,), 0.0905, True, None)] == \
        ["(0.2, 0.25)", "(0.3,)", "0.0905", "True", ""]


def test_summary_counts_each_outcome_per_value_of_each_swept_parameter():
    rows = frame()
    assert swept_columns(rows) == ["design.link_length", "terrain.rises"]
    table = summarize(rows)
    assert list(table.columns) == ["parameter", "value", "episodes", "success_rate",
                                   "success", "stuck", "fell"]
    got = [tuple(r) for r in table.itertuples(index=False)]
    assert got == [("(all)", "", 6, 0.5, 3, 2, 1),
                   ("design.link_length", "0.09", 3, pytest.approx(2 / 3), 2, 1, 0),
                   ("design.link_length", "0.1", 3, pytest.approx(1 / 3), 1, 1, 1),
                   ("terrain.rises", "(0.2, 0.2)", 3, pytest.approx(2 / 3), 2, 0, 1),
                   ("terrain.rises", "(0.25, 0.2)", 3, pytest.approx(1 / 3), 1, 2, 0)]


def test_values_sort_as_numbers_not_as_text():
    rows = pd.DataFrame({"terrain.height": [10.0, 9.0, 0.5], "terrain.rises": ["(10,)", "(9,)", "(9, 1)"],
                         "outcome": ["success"] * 3})
    table = summarize(rows)
    assert list(table.loc[table.parameter == "terrain.height", "value"]) == ["0.5", "9", "10"]
    assert list(table.loc[table.parameter == "terrain.rises", "value"]) == ["(9,)", "(9, 1)", "(10,)"]


def _stored(folder, frames):
    store = open_store(folder, STUDY, "fake", "none", 100)
    for i, f in enumerate(frames):
        store.write_chunk(f"part-{i}", f)
    return folder


def test_report_of_a_run_folder_writes_the_summary_beside_the_chunks_not_among_them(tmp_path, capsys):
    rows = frame()
    rows["terrain.rises"] = rows["terrain.rises"].map(lambda v: str(tuple(hashable(v))))
    folder = _stored(tmp_path / "run", [rows.iloc[:3], rows.iloc[3:]])
    written = write_report(str(folder))
    report = folder / "_report"
    assert sorted(written) == sorted(str(report / n) for n in (
        "summary.csv", "summary.md", "success_rate_vs_design_link_length.png",
        "success_rate_vs_terrain_rises.png"))
    for png in (p for p in written if p.endswith(".png")):
        assert open(png, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    csv = pd.read_csv(report / "summary.csv", keep_default_na=False)
    expected = summarize(load_results(folder))
    assert list(csv["value"].astype(str)) == list(expected["value"])
    assert list(csv["success"]) == [3, 2, 1, 2, 1]
    md = (report / "summary.md").read_text()
    assert "| terrain.rises | (0.25, 0.2) | 3 | 33 % | 1 | 2 | 0 |" in md and "report_me" in md
    # the folder is still a Parquet dataset of exactly the stored rows
    pd.testing.assert_frame_equal(pd.read_parquet(folder).sort_values("episode_id")
                                  .reset_index(drop=True), load_results(folder))


def test_report_of_no_folder_an_unknown_one_or_an_empty_run_is_one_clear_error(tmp_path):
    with pytest.raises(ReportError, match="no such folder"):
        write_report(str(tmp_path / "nope"))
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("x")
    with pytest.raises(ReportError, match=f"not a sweep folder.*envelopes.csv.*{MANIFEST}"):
        write_report(str(tmp_path / "other"))
    empty = _stored(tmp_path / "empty", [])
    with pytest.raises(ReportError, match="no episodes stored yet.*--resume"):
        write_report(str(empty))
    assert not (empty / "_report").exists()
