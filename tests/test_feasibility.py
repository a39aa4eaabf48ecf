"""Eq. (11) against simulation: the confusion counts per design and the written report."""
from __future__ import annotations

import pandas as pd

from sweep.feasibility import feasibility_table, stair_rows, write_feasibility


def _df():
    rows = []
    for l, cases in {0.08: [(0.2, True, True), (0.25, False, False), (0.23, False, True)],
                     0.1: [(0.2, True, True), (0.22, True, False)]}.items():
        for rise, predicted, climbed in cases:
            rows.append({"design.link_length": l, "terrain.rises": f"({rise}, {rise})",
                         "terrain.treads": "(0.25,)", "predicted_feasible": predicted,
                         "outcome": "success" if climbed else "stuck"})
    rows.append({"design.link_length": 0.1, "terrain.rises": None, "terrain.treads": None,
                 "predicted_feasible": None, "outcome": "success"})  # not a staircase
    return pd.DataFrame(rows)


def test_counts_per_design_and_agreement():
    t = feasibility_table(stair_rows(_df())).set_index("design.link_length")
    assert t.loc[0.08, ["predicted_and_climbed", "not_predicted_climbed", "neither"]].tolist() == [1, 1, 1]
    assert t.loc[0.08, "agreement_pct"] == 66.7 and not t.loc[0.08, "climbs_all"]
    assert t.loc[0.1, "predicted_not_climbed"] == 1 and t.loc[0.1, "episodes"] == 2


def test_report_files_and_nothing_without_stairs(tmp_path):
    written = write_feasibility(_df(), str(tmp_path), "note")
    assert sorted(p.rsplit("/", 1)[1] for p in written) == ["feasibility.csv", "feasibility.md",
                                                              "feasibility.png"]
    assert "| 0.08 |" in (tmp_path / "feasibility.md").read_text()
    assert write_feasibility(_df().iloc[-1:], str(tmp_path / "none")) == []
