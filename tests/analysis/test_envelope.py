"""Envelope boundaries from success rates, envelope-file validation, and the report."""
from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pandas as pd
import pytest

from sweep.analysis.envelope import Metric, boundaries, load_envelopes
from sweep.analysis.report import RATE_CURVES, _rate_curves, tables, write_report
from sweep.run.storage import MANIFEST, load_results
from sweep.study.load import StudyError


def _metric(name="max_step_with_riser", kind_param="height"):
    return Metric(name, kind_param, 0.3, 1.0, 0.1, 0.02, 0.5,
                  {"design": {"link_length": [0.08, 0.1]}, "terrain": {}, "study": {},
                   "controller": {}, "episode": {}, "physics": {}, "randomize": {}})


def _rows(pattern):
    rows = []
    for l, outcomes in pattern.items():
        for h, per_trial in outcomes.items():
            for trial, ok in enumerate(per_trial):
                rows.append({"design.link_length": l, "terrain.height": h, "trial": trial,
                             "outcome": "success" if ok else "stuck", "progress": 1.0,
                             "time_to_success": 10.0})
    return pd.DataFrame(rows)


def test_boundary_is_the_largest_value_climbed_by_at_least_half_the_trials():
    df = _rows({0.08: {0.3: [1, 1], 0.4: [1, 0], 0.5: [0, 0]},
                0.10: {0.3: [1, 1], 0.4: [1, 1], 0.5: [1, 1], 0.6: [0, 1], 0.7: [0, 0]}})
    b = boundaries(df, _metric()).set_index("design.link_length")
    assert b.loc[0.08, "value"] == pytest.approx(0.4)
    assert b.loc[0.10, "value"] == pytest.approx(0.6)
    rates = json.loads(b.loc[0.10, "rates"])
    assert rates["0.6000"] == 0.5 and rates["0.7000"] == 0.0


def test_success_rate_curves_name_each_design_and_the_swept_key():
    df = _rows({0.08: {0.3: [1, 1], 0.4: [1, 0]}, 0.10: {0.3: [1, 1], 0.4: [1, 1]}})
    env = boundaries(df, _metric())
    assert set(env["parameter"]) == {"height"}
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots()
    _rate_curves(ax, env, ["design.link_length"], "max_step_with_riser")
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "link_length = 0.08", "link_length = 0.1"]
    assert ax.get_xlabel() == "terrain height [m]" and ax.get_title() == "max_step_with_riser"
    assert list(ax.get_lines()[0].get_ydata()) == [1.0, 0.5]
    # many designs: evenly spaced ones, the first and last among them, and the title says so
    many = pd.concat([env.iloc[[0]].assign(**{"design.link_length": 0.06 + 0.001 * i})
                      for i in range(3 * RATE_CURVES)], ignore_index=True)
    ax.clear()
    _rate_curves(ax, many.drop(columns="parameter"), ["design.link_length"], "m")
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(labels) == RATE_CURVES and labels[0] == "link_length = 0.06"
    assert labels[-1] == f"link_length = {0.06 + 0.001 * (3 * RATE_CURVES - 1):g}"
    assert ax.get_title() == f"m ({RATE_CURVES} of {3 * RATE_CURVES} designs)"
    assert ax.get_xlabel() == "swept terrain parameter"  # an envelopes.csv from before the column
    plt.close(fig)


def test_contiguous_boundary_stops_at_the_first_failed_value():
    # 0.8 failed, one of two trials at 0.9 climbed: optimistic 0.9, contiguous 0.7.
    df = _rows({0.08: {0.6: [1, 1], 0.7: [1, 1], 0.8: [0, 0], 0.9: [1, 0], 1.0: [0, 0]}})
    b = boundaries(df, _metric()).iloc[0]
    assert b["value"] == pytest.approx(0.9)
    assert b["contiguous"] == pytest.approx(0.7)
    m = _metric("min_l_path_width", "width")
    df = _rows({0.08: {0.2: [1, 1], 0.25: [0, 0], 0.3: [1, 1], 0.35: [1, 1]}})
    b = boundaries(df.rename(columns={"terrain.height": "terrain.width"}), m).iloc[0]
    assert b["value"] == pytest.approx(0.2) and b["contiguous"] == pytest.approx(0.3)


def test_min_boundary_and_none_climbed():
    m = _metric("min_l_path_width", "width")
    df = _rows({0.08: {0.2: [0, 0], 0.25: [1, 1], 0.3: [1, 1]}, 0.10: {0.2: [0, 0]}})
    df = df.rename(columns={"terrain.height": "terrain.width"})
    b = boundaries(df, m).set_index("design.link_length")
    assert b.loc[0.08, "value"] == pytest.approx(0.25)
    assert pd.isna(b.loc[0.10, "value"])


def test_speed_counts_timeouts_still_driving_but_not_failures():
    m = Metric("propulsion_speed", "", 0.0, 0.0, 0.0, 0.0, 0.5,
               {"design": {"wheel_radius": [0.03, 0.05]}})
    df = pd.DataFrame([
        {"design.wheel_radius": 0.05, "outcome": "success", "progress": 2.0, "time_to_success": 7.0, "t_end": 7.0},
        {"design.wheel_radius": 0.05, "outcome": "fell", "progress": 0.5, "time_to_success": float("nan"), "t_end": 3.0},
        # a slow design still on its way at the end of the episode: 3.42 m in 20 s
        {"design.wheel_radius": 0.03, "outcome": "timeout", "progress": 3.42, "time_to_success": float("nan"), "t_end": 20.0},
    ]).assign(trial=0)
    b = boundaries(df, m).set_index("design.wheel_radius")
    assert b.loc[0.05, "value"] == pytest.approx(2.0 / 7.0)  # the fall is left out
    assert b.loc[0.03, "value"] == pytest.approx(0.171)


def test_speed_is_the_plain_mean_of_each_designs_runs():
    # three runs whose compensated sum (groupby's mean) is one ulp off Series.mean
    m = Metric("propulsion_speed", "", 0.0, 0.0, 0.0, 0.0, 0.5, {"design": {}})
    df = pd.DataFrame({"outcome": ["success"] * 3, "progress": [2.48, 2.73, 1.06],
                       "time_to_success": [6.9, 14.8, 17.5], "trial": [0, 1, 2]})
    speeds = df["progress"] / df["time_to_success"]
    assert speeds.mean() != speeds.groupby([0, 0, 0]).mean().iloc[0]  # the case is live
    assert boundaries(df, m).iloc[0]["value"] == speeds.mean()


def test_envelope_file_errors_name_the_metric_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[metric]]\nname = "max_trench_width"\nparameter = "width"\n'
                   'coarse = { min = 0.8, max = 0.3, step = 0.05 }\n'
                   '[metric.terrain]\nfamily = "trench"\n[metric.controller]\nkind = "ftl"\n'
                   'operator = "straight"\n')
    with pytest.raises(StudyError, match=r"metric\[0\]\.coarse"):
        load_envelopes(bad)
    bad.write_text('[[metric]]\nname = "max_jump"\n')
    with pytest.raises(StudyError, match="max_jump"):
        load_envelopes(bad)


ALL_ENVELOPES = ["max_trench_width", "max_step_without_riser", "max_step_with_riser",
                 "min_l_path_width", "propulsion_speed", "max_stair_rise"]


TABLE_FILES = ("table2", "table3")
DESIGN_SWEEPS = ("envelope_module_length", "envelope_wheel_radius", "envelope_torque",
                 "design_space")
SHIPPED_ENVELOPE_FILES = TABLE_FILES + DESIGN_SWEEPS


def test_shipped_envelope_files_validate_and_cover_what_the_tables_need():
    names = {path: [m.name for m in load_envelopes(f"studies/{path}.toml")[1]]
             for path in SHIPPED_ENVELOPE_FILES}
    assert names.pop("table2") == ["propulsion_speed", "max_trench_width", "max_step_without_riser",
                                   "max_step_with_riser", "min_l_path_width"]  # Table II's rows
    assert names.pop("table3") == ["max_step_with_riser", "max_stair_rise"]
    assert all(got == ALL_ENVELOPES for got in names.values())  # every envelope, every study


@pytest.mark.parametrize("path", SHIPPED_ENVELOPE_FILES)
def test_shipped_studies_refine_every_boundary_to_10_mm(path):
    # the issue's resolution; design_space's one-trial step limits stop at 20 mm (its file
    # says why: neighbouring designs differ by far more than 10 mm)
    for m in load_envelopes(f"studies/{path}.toml")[1]:
        if m.kind == "speed":
            continue
        one_trial_step = path == "design_space" and m.name.startswith("max_step")
        assert m.resolution == pytest.approx(0.02 if one_trial_step else 0.01), (path, m.name)
        assert all(a > b for a, b in zip((m.step,) + m.levels, m.levels)), m.name


@pytest.mark.parametrize("path", DESIGN_SWEEPS)
def test_design_sweeps_drive_each_metric_as_the_tables_do(path):
    """A design's envelope at the Table I design must be the table's number: the same
    controller and operator (the trench one lifts the head, a straight drive does not)."""
    tables = {m.name: m for f in TABLE_FILES for m in load_envelopes(f"studies/{f}.toml")[1]}
    for m in load_envelopes(f"studies/{path}.toml")[1]:
        want = tables[m.name].tables["controller"]
        got = m.tables["controller"]
        assert (got["kind"], got["operator"]) == (want["kind"], want["operator"]), (path, m.name)


@pytest.mark.parametrize("path,swept", [
    ("envelope_module_length", {"link_length": (0.06, 0.13)}),  # modules of 0.12-0.26 m
    ("envelope_wheel_radius", {"wheel_radius": (0.03, 0.08)}),
    ("envelope_torque", {"joint_stall_torque": (4.0, 14.0), "wheel_stall_torque": (1.0, 4.0)})])
def test_one_parameter_studies_sweep_their_parameter_over_the_issue_range(path, swept):
    for m in load_envelopes(f"studies/{path}.toml")[1]:
        design = m.tables["design"]
        assert set(design) == set(swept), m.name
        for key, (lo, hi) in swept.items():
            values = design[key]
            ends = (values["min"], values["max"]) if isinstance(values, dict) else (min(values), max(values))
            assert ends == pytest.approx((lo, hi)), (m.name, key)


def test_report_tables_compare_with_the_paper(tmp_path):
    env = pd.DataFrame([
        {"metric": "propulsion_speed", "value": 0.275, "unit": "m/s", "rates": "{}"},
        {"metric": "max_step_with_riser", "value": 0.927, "unit": "m", "rates": '{"0.9000": 1.0}'},
        {"metric": "max_stair_rise", "value": 0.25, "unit": "m", "rates": "{}"},
    ])
    t2, t3 = tables(env)
    speed = t2.set_index("metric").loc["propulsion_speed"]
    assert speed["paper"] == 0.25 and speed["diff_pct"] == pytest.approx(10.0)
    t3 = t3.set_index("metric")
    assert t3.loc["step_pct_of_length", "simulated"] == pytest.approx(100 * 0.927 / 1.729)
    assert t3.loc["max_stair_deg", "simulated"] == pytest.approx(45.0)
    # on the study's own tread, not the paper's 0.25 m: 0.25 m rises on 0.30 m treads
    t3_30 = tables(env, stair_tread=0.30)[1].set_index("metric")
    assert t3_30.loc["max_stair_deg", "simulated"] == pytest.approx(39.806, abs=1e-3)
    env.to_csv(tmp_path / "envelopes.csv", index=False)
    written = write_report(str(tmp_path), "test run")
    csv = pd.read_csv(tmp_path / "table2.csv")
    assert list(csv.columns) == ["metric", "paper", "simulated", "contiguous", "unit", "diff_pct"]
    assert "Soryu" in (tmp_path / "table3.md").read_text() or "soryu_v" in (tmp_path / "table3.md").read_text()
    assert any(p.endswith("_success_rate.png") for p in written)
    # regenerated without a note, each table keeps its provenance line; a new note wins
    assert (tmp_path / "table2.md").read_text().splitlines()[2] == "test run"
    write_report(str(tmp_path))
    assert (tmp_path / "table2.md").read_text().splitlines()[2] == "test run"
    assert (tmp_path / "table3.md").read_text().splitlines()[2] == "test run"
    write_report(str(tmp_path), "second run")
    assert (tmp_path / "table2.md").read_text().splitlines()[2] == "second run"


def test_envelope_only_unknown_metric_exits_2_before_creating_the_folder(tmp_path, capsys):
    from sweep.cli import main

    out = tmp_path / "out"
    assert main(["envelope", "studies/table2.toml", "--out", str(out), "--only", "max_jump"]) == 2
    assert "max_jump" in capsys.readouterr().err
    assert not out.exists()


@pytest.fixture
def drawn(monkeypatch):
    """(args, label) of every Axes.plot call made while the test runs."""
    import matplotlib.axes

    calls = []
    original = matplotlib.axes.Axes.plot

    def spy(self, *args, **kwargs):
        calls.append((args, kwargs.get("label")))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "plot", spy)
    return calls


def test_envelope_plot_marks_the_papers_hardware_point(tmp_path, drawn):
    from sweep.analysis.report import plots

    env = pd.DataFrame([{"metric": "min_l_path_width", "design.link_length": l, "value": v,
                         "unit": "m", "rates": '{"0.2000": 1.0}'} for l, v in ((0.06, 0.2), (0.13, 0.24))])
    plots(env, str(tmp_path))
    points = [args for args, label in drawn if label == "paper (hardware)"]
    assert points == [([0.0905], [0.25], "r*")]  # Table II's 0.25 m at Table I's link length


def test_stair_contiguous_boundary_starts_at_the_first_climbed_rise():
    # Rises under one module fail by design (eqs. 6-10: L <= h), so they do not end the run.
    pattern = {0.09: {0.10: [0, 0], 0.15: [0, 0], 0.20: [1, 1], 0.25: [1, 1], 0.26: [0, 0],
                      0.27: [1, 0]}}
    stairs = _rows(pattern).rename(columns={"terrain.height": "terrain.rises"})
    stairs["terrain.rises"] = stairs["terrain.rises"].map(lambda h: f"({h}, {h}, {h})")
    b = boundaries(stairs, _metric("max_stair_rise", "rise")).iloc[0]
    assert b["value"] == pytest.approx(0.27) and b["contiguous"] == pytest.approx(0.25)
    # a failure at a rise of L = 0.18 m or more before the first climb does end it
    late = stairs.copy()
    late.loc[late["terrain.rises"] == "(0.2, 0.2, 0.2)", "outcome"] = "stuck"
    b = boundaries(late, _metric("max_stair_rise", "rise")).iloc[0]
    assert pd.isna(b["contiguous"]) and b["value"] == pytest.approx(0.27)
    # a step that fails at its easiest height has no contiguous boundary
    b = boundaries(_rows(pattern), _metric()).iloc[0]
    assert pd.isna(b["contiguous"])


def test_stair_slope_needs_the_one_tread_of_the_stair_metric():
    from sweep.analysis.report import stair_tread

    env = pd.DataFrame([{"metric": "max_stair_rise", "value": 0.25}])
    assert stair_tread(env, pd.DataFrame({"tread": [0.3, 0.3]})) == 0.3
    with pytest.raises(ValueError, match="one tread"):
        stair_tread(env, pd.DataFrame({"tread": [0.25, 0.3]}))
    # without the stair metric no tread is asked for, whatever staircases are stored
    speed = pd.DataFrame([{"metric": "propulsion_speed", "value": 0.28}])
    assert stair_tread(speed, pd.DataFrame({"tread": [0.25, 0.3]})) is None


def _fake_run(study, folder):
    """A stand-in for the simulator: success by a fixed rule per terrain, stored like a
    real run (and resumed: a folder already stored is left alone)."""
    from sweep.run.storage import open_store
    from sweep.study.instances import terrain_values
    from sweep.study.load import episodes

    if os.path.exists(os.path.join(folder, MANIFEST)):
        return
    store = open_store(folder, study, "fake", "none", 10_000)
    rows = []
    for ep in episodes(study):
        t = terrain_values(ep.instance.terrain)
        ok = {"trench": lambda: t["width"] <= 0.44, "step": lambda: t["height"] <= 0.66,
              "l_corridor": lambda: t["width"] >= 0.21}.get(t["family"], lambda: True)()
        rows.append({"episode_id": ep.episode_id, "trial": ep.trial,
                     **{f"terrain.{k}": v for k, v in t.items() if not isinstance(v, (list, tuple))},
                     "outcome": "success" if ok else "stuck", "progress": 2.0,
                     "time_to_success": 7.0})
    store.write_chunk("all", pd.DataFrame(rows))


def _keep_part(folder, part):
    """Store only part(rows) of a pass folder, as a sweep stopped part way leaves it."""
    from sweep.run.storage import open_store

    rows = load_results(folder)
    header = json.loads(open(os.path.join(folder, MANIFEST)).readline())
    shutil.rmtree(folder)

    class Spec:  # what open_store reads of a study
        study_hash, name, seed, spec_dict = header["study_hash"], header["study_name"], 0, {}

    open_store(folder, Spec, "fake", "none", 10_000).write_chunk("part", part(rows))


def test_envelope_only_keeps_the_other_metrics_rows(tmp_path):
    from sweep.analysis.envelope import run_envelopes

    out = str(tmp_path / "t2")
    full = run_envelopes("studies/table2.toml", out, _fake_run)
    assert full.set_index("metric").loc["max_trench_width", "value"] == pytest.approx(0.44)
    os.remove(os.path.join(out, "envelopes.csv"))
    again = run_envelopes("studies/table2.toml", out, _fake_run, only=["propulsion_speed"])
    # every stored metric is still in envelopes.csv, in the file's order, same values
    pd.testing.assert_frame_equal(again, full)
    assert len(pd.read_csv(os.path.join(out, "envelopes.csv"))) == len(full)
    assert list(again["metric"]) == list(full["metric"]) and len(set(full["metric"])) == 5



@pytest.mark.parametrize("cut", ["coarse", "fine0"])
def test_envelope_only_leaves_out_a_metric_stopped_part_way(tmp_path, cut):
    from sweep.analysis.envelope import run_envelopes

    out = str(tmp_path / "t2")
    full = run_envelopes("studies/table2.toml", out, _fake_run)
    # the trench metric as a sweep stopped part way leaves it: one pass holds half its rows
    folder = os.path.join(out, "max_trench_width", cut)
    _keep_part(folder, lambda rows: rows[: len(rows) // 2])
    again = run_envelopes("studies/table2.toml", out, _fake_run, only=["propulsion_speed"])
    assert "max_trench_width" not in set(again["metric"])
    assert set(again["metric"]) == set(full["metric"]) - {"max_trench_width"}


TRENCH = """
[envelope]
name = "t"
[[metric]]
name = "max_trench_width"
parameter = "width"
coarse = {{ min = 0.30, max = 0.80, step = 0.10 }}
{refine}
resolution = 0.01
[metric.terrain]
family = "trench"
[metric.controller]
kind = "ftl"
operator = "straight"
[metric.episode]
duration = 30.0
"""


def test_refine_levels_narrow_the_bracket_with_fewer_episodes(tmp_path):
    from sweep.analysis.envelope import run_envelopes

    counts = {}
    for name, refine in (("one", ""), ("two", "refine = [0.05]")):
        path = tmp_path / f"{name}.toml"
        path.write_text(TRENCH.format(refine=refine))
        out = tmp_path / name
        env = run_envelopes(str(path), str(out), _fake_run)
        assert env.loc[0, "value"] == pytest.approx(0.44)  # the fake's true boundary
        counts[name] = int(env.loc[0, "episodes"])
        folders = sorted(os.listdir(out / "max_trench_width"))
        assert folders == (["coarse", "fine0"] if name == "one" else ["coarse", "fine0", "fine1.0"])
    # coarse 0.3-0.8 (6), then 0.41-0.49 (9) | 0.45 (1), then 0.41-0.44 (4)
    assert counts == {"one": 15, "two": 11}
    # the plan's bound is met exactly here: one design, one bracket per level
    from sweep.analysis.plan import plan

    for name, n in counts.items():
        p = plan(str(tmp_path / f"{name}.toml")).iloc[0]
        assert p["coarse_episodes"] + p["refine_episodes_max"] == n
        assert p["sim_s_max"] == n * 30.0


def test_envelope_plan_runs_nothing(tmp_path, capsys):
    from sweep.cli import main

    out = tmp_path / "out"
    assert main(["envelope", "studies/design_space.toml", "--out", str(out), "--plan"]) == 0
    text = capsys.readouterr().out
    assert "56000 episodes at most" in text and not out.exists()


def test_envelope_plan_with_out_counts_what_is_stored(tmp_path):
    from sweep.analysis.envelope import run_envelopes
    from sweep.analysis.plan import plan

    path = tmp_path / "t.toml"
    path.write_text(TRENCH.format(refine=""))
    out = tmp_path / "out"
    none = plan(str(path), out_dir=str(out)).iloc[0]
    assert (none["stored_coarse"], none["stored_refine"], none["complete"]) == (0, 0, False)
    assert not out.exists()  # planning creates nothing
    run_envelopes(str(path), str(out), _fake_run)  # coarse 0.3-0.8 (6), fine0 0.41-0.49 (9)
    done = plan(str(path), out_dir=str(out)).iloc[0]
    assert (done["stored_coarse"], done["stored_refine"], done["complete"]) == (6, 9, True)
    # a refine pass stopped part way: everything but one row of fine0 is stored
    _keep_part(out / "max_trench_width" / "fine0", lambda rows: rows[1:])
    part = plan(str(path), out_dir=str(out)).iloc[0]
    assert (part["stored_coarse"], part["stored_refine"], part["complete"]) == (6, 8, False)


def test_refine_steps_must_fall_to_the_resolution(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(TRENCH.format(refine="refine = [0.005]"))
    with pytest.raises(StudyError, match="refine"):
        load_envelopes(str(path))


def test_design_space_plots_slice_through_the_table_i_design(tmp_path, drawn, monkeypatch):
    import matplotlib.axes

    from sweep.analysis.report import plots

    shown, original = [], matplotlib.axes.Axes.imshow
    monkeypatch.setattr(matplotlib.axes.Axes, "imshow",
                        lambda self, x, **kw: shown.append(x) or original(self, x, **kw))
    # value = l + r + t / 100: each slice through (0.09, 0.05, 8.0) is known exactly
    grid = [(l, r, t) for l in (0.06, 0.09, 0.13) for r in (0.03, 0.04, 0.05) for t in (4.0, 8.0)]
    env = pd.DataFrame([{"metric": "max_trench_width", "design.link_length": l,
                         "design.wheel_radius": r, "design.joint_stall_torque": t,
                         "value": l + r + t / 100, "unit": "m", "rates": '{"0.2000": 1.0}'}
                        for l, r, t in grid])
    written = plots(env, str(tmp_path))
    heat = sorted(os.path.basename(p) for p in written if "heatmap" in p)
    assert heat == sorted(f"max_trench_width_heatmap_{pair}.png" for pair in (
        "link_length_wheel_radius", "link_length_joint_stall_torque",
        "wheel_radius_joint_stall_torque"))
    lines = {tuple(a[0]): list(a[1]) for a, label in drawn if label == "simulated, the others held"}
    # against link length the others sit at r = 0.05 and t = 8 (nearest 8.4), not their mean
    assert lines[(0.06, 0.09, 0.13)] == pytest.approx([0.06 + 0.13, 0.09 + 0.13, 0.13 + 0.13])
    assert lines[(4.0, 8.0)] == pytest.approx([0.09 + 0.05 + 0.04, 0.09 + 0.05 + 0.08])
    # heat maps in the order written: (l, r) at t = 8, (l, t) at r = 0.05, (r, t) at l = 0.09
    assert shown[0][:, 0] == pytest.approx([0.06 + 0.03 + 0.08, 0.09 + 0.03 + 0.08, 0.13 + 0.03 + 0.08])
    assert shown[2][0] == pytest.approx([0.09 + 0.03 + 0.04, 0.09 + 0.03 + 0.08])
    stars = [a for a, label in drawn if label == "T2 Snake-3 (Table I)"]
    assert stars == [([2], [1], "r*"), ([1], [1], "r*"), ([1], [2], "r*")]  # (col, row) cells


def test_plots_of_a_random_design_sample_average_and_draw_no_heat_map(tmp_path, drawn):
    from sweep.analysis.report import plots

    rng = np.random.default_rng(0)
    env = pd.DataFrame([{"metric": "max_trench_width", "design.link_length": l,
                         "design.wheel_radius": rng.uniform(0.03, 0.05),
                         "design.joint_stall_torque": rng.uniform(4, 14), "value": v,
                         "unit": "m", "rates": '{"0.2000": 1.0}'}
                        for l, v in ((0.06, 0.3), (0.06, 0.5), (0.13, 0.6))])
    written = plots(env, str(tmp_path))
    assert not [p for p in written if "heatmap" in p]  # three parameters, not a grid
    lines = {tuple(a[0]): list(a[1]) for a, label in drawn
             if label == "simulated, mean over the others"}
    assert lines[(0.06, 0.13)] == pytest.approx([0.4, 0.6])
