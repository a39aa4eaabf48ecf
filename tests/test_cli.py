"""The command line: bad input exits 2 in one line before touching anything; a run stores
its rows, a rerun of a finished one runs nothing, a report summarises it."""
from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from sweep.cli import WARP_LINES, QuietImport, main
from sweep.run.storage import MANIFEST, load_results, read_manifest

from small_study import small_study

SMALL = small_study("cli_small", 3, {"family": "flat", "distance": [0.3, 1.5]},
                    controller={"speed": 0.2}, episode={"duration": 6.0})


def _write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_validate_accepts_the_smoke_study(capsys):
    assert main(["validate", "studies/smoke.toml"]) == 0
    assert "24 instances" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["validate", "run"])
def test_bad_study_exits_2_naming_the_key_and_creates_nothing(tmp_path, capsys, command):
    bad = _write(tmp_path, SMALL.replace("total_mass = 3.0", "total_mass = 3.0\nwheel_radius = -0.05"))
    out = tmp_path / "out"
    argv = [command, str(bad)] + (["--out", str(out), "--backend", "mujoco"] if command == "run" else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "[design] wheel_radius" in err and str(bad) in err
    assert not out.exists()


def test_run_stores_one_row_per_episode_a_rerun_says_it_is_finished_and_report_sums_up(
        tmp_path, capsys):
    study = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    run = ["run", str(study), "--out", str(out), "--backend", "mujoco"]
    assert main(run) == 0
    df = load_results(out)
    assert sorted(df["terrain.distance"]) == [0.3, 1.5]
    assert df["episode_id"].is_unique
    # 6 s at 0.2 m/s: the tail (0.54 m behind the head) passes 0.3 m, not 1.5 m: the shorter goal is reached, the longer one not
    assert set(df.loc[df["terrain.distance"] == 0.3, "outcome"]) == {"success"}
    assert set(df.loc[df["terrain.distance"] == 1.5, "outcome"]) == {"timeout"}
    # pandas reads the folder as the Parquet dataset of exactly these rows
    pd.testing.assert_frame_equal(pd.read_parquet(out).sort_values("episode_id").reset_index(drop=True),
                                  df.sort_values("episode_id").reset_index(drop=True))
    capsys.readouterr()
    before = sorted((p.name, p.stat().st_mtime_ns) for p in out.iterdir())
    for again in (run, run + ["--resume"]):  # finished: said so, nothing run, nothing written
        assert main(again) == 0
        said = capsys.readouterr().out.strip()
        assert said.startswith(f"{out}: finished, nothing to run: 2 episodes") and \
            "success 1, timeout 1; results in " + str(out) in said and len(said.splitlines()) == 1
        assert sorted((p.name, p.stat().st_mtime_ns) for p in out.iterdir()) == before
    assert main(run + ["--seed", "9"]) == 2  # another study: no resume advice
    err = capsys.readouterr().err
    assert "results of study 'cli_small'" in err and "--force" in err and "--resume" not in err
    # a same-study folder that is not finished still asks for --resume
    part = tmp_path / "part"
    assert main(["run", str(study), "--out", str(part), "--backend", "mujoco", "--limit", "1"]) == 0
    capsys.readouterr()
    assert main(["run", str(study), "--out", str(part), "--backend", "mujoco"]) == 2
    err = capsys.readouterr().err
    assert "unfinished run of the same study (0 of 1 chunks done)" in err and "--resume" in err
    assert main(["run", str(study), "--out", str(part), "--backend", "mujoco", "--resume"]) == 0
    assert "2 episodes (2 run now)" in capsys.readouterr().out  # the short chunk, again whole
    # the report: one row per distance, files outside the dataset, pandas still reads it
    assert main(["report", str(out)]) == 0
    paths = capsys.readouterr().out.split()
    assert paths == [str(out / "_report" / n) for n in (
        "summary.csv", "summary.md", "success_rate_vs_terrain_distance.png")]
    table = pd.read_csv(paths[0])
    table = table[table.parameter == "terrain.distance"]
    assert list(table.value) == [0.3, 1.5] and list(table.success_rate) == [1.0, 0.0]
    assert list(table.timeout) == [0, 1] and len(pd.read_parquet(out)) == 2


def test_console_script_entry_point_runs():
    result = subprocess.run([sys.executable, "-m", "sweep.cli", "--help"], capture_output=True,
                            text=True, check=True)
    assert "validate" in result.stdout and "run" in result.stdout


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out == f"sweep {importlib.metadata.version('snakesweep')}\n"


@pytest.mark.parametrize("what", ["missing", "empty", "file", "corrupt"])
def test_report_of_bad_input_exits_2_in_one_line(tmp_path, capsys, what):
    folder = tmp_path / "f"
    if what == "empty":
        folder.mkdir()
    elif what == "file":
        folder.write_text("x")
    elif what == "corrupt":
        folder.mkdir()
        (folder / MANIFEST).write_text("not json\n")
    assert main(["report", str(folder)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"error: {folder}") and \
        "Traceback" not in err


def test_the_mjx_import_prints_no_warp_failure():
    """mujoco.mjx prints two 'Failed to import ...' lines without warp-lang; the CLI drops
    just those."""
    code = "from sweep.cli import quiet_warp; quiet_warp(); import mujoco.mjx; print('imported')"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout == "imported\n" and "Failed to import" not in result.stderr


def test_quiet_import_drops_only_the_named_lines(tmp_path, monkeypatch, capsys):
    (tmp_path / "noisy_mod.py").write_text(
        "print('Failed to import warp: no warp')\nprint('kept')\n"
        "print('Failed to import mujoco_warp: no warp')\nVALUE = 3\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    finder = QuietImport("noisy_mod", WARP_LINES)
    monkeypatch.setattr(sys, "meta_path", [finder] + sys.meta_path)
    monkeypatch.delitem(sys.modules, "noisy_mod", raising=False)
    import noisy_mod

    assert noisy_mod.VALUE == 3 and capsys.readouterr().out == "kept\n"
    del sys.modules["noisy_mod"]


SHIFT = """
[study]
name = "cli_shift"
seed = 1
sampling = "grid"
trials = 1

[terrain]
family = "stairs"
rises = [0.25, 0.25, 0.22]
treads = [0.30, 0.27]

[controller]
kind = "shift"
operator = ["given", "sensed"]
speed = 0.1

[episode]
duration = 1.0
control_dt = 0.02
"""


def test_shift_study_runs_through_the_engine(tmp_path):
    # The [controller] table (kind included) reaches the shift controller's parameters.
    out = tmp_path / "out"
    assert main(["run", str(_write(tmp_path, SHIFT)), "--out", str(out), "--backend", "mujoco"]) == 0
    df = load_results(out)
    assert sorted(df["controller.operator"]) == ["given", "sensed"]
    assert set(df["controller.kind"]) == {"shift"}
    assert df["predicted_feasible"].tolist() == [True, True]
    assert set(df["outcome"]) == {"timeout"}  # 1 s is far too short to climb


if str(Path(__file__).parent / "study") not in sys.path:  # as pytest adds it, for this file alone
    sys.path.insert(0, str(Path(__file__).parent / "study"))
from test_study import BAD, dump, variant  # noqa: E402  (the loader's malformed-study matrix)


@pytest.mark.parametrize("command", ["validate", "run"])
@pytest.mark.parametrize("changes,table,key,words", BAD, ids=[str(b[:2]) for b in BAD])
def test_every_malformed_study_exits_2_on_both_commands_touching_nothing(
        tmp_path, capsys, command, changes, table, key, words):
    bad = _write(tmp_path, dump(variant(**changes)))
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("a user's file")
    before = sorted(p.name for p in out.iterdir())
    argv = [command, str(bad)] + (["--out", str(out), "--backend", "mujoco"] if command == "run" else [])
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bad) in err and words in err
    if key:
        assert f"[{table}] {key}" in err
    assert sorted(p.name for p in out.iterdir()) == before  # no manifest, nothing touched


@pytest.mark.parametrize("command", ["validate", "run"])
def test_missing_unreadable_and_syntax_error_files_exit_2(tmp_path, capsys, command):
    syntax = _write(tmp_path, "[study\nname = 'x'\n", "syntax.toml")
    unreadable = _write(tmp_path, SMALL, "unreadable.toml")
    unreadable.chmod(0)
    cases = [tmp_path / "nope.toml", syntax, tmp_path]
    if not os.access(unreadable, os.R_OK):  # root reads anything
        cases.append(unreadable)
    for path in cases:
        out = tmp_path / "never"
        argv = [command, str(path)] + (["--out", str(out)] if command == "run" else [])
        assert main(argv) == 2, path
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and str(path) in err
        assert f"{path}::" not in err  # 'FILE: message', not 'FILE:: message'
        assert not out.exists()


def test_what_the_quick_start_leaves_is_ignored_by_git():
    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists():
        pytest.skip("not a git checkout")
    for path in ("results/runs/smoke/_manifest.jsonl", ".venv/bin/python"):
        assert subprocess.run(["git", "check-ignore", "-q", path], cwd=root).returncode == 0, path
    assert subprocess.run(["git", "check-ignore", "-q", "results/table2/table2.md"],
                          cwd=root).returncode == 1  # the stored results are not


def test_without_a_backend_the_machine_picks_it_and_says_which(tmp_path, capsys):
    import jax

    out = tmp_path / "out"
    assert main(["run", str(_write(tmp_path, SMALL)), "--out", str(out), "--limit", "1"]) == 0
    want = "mujoco" if jax.default_backend() == "cpu" else "warp"
    assert f"backend: {want} (" in capsys.readouterr().err
    header, _, _ = read_manifest(out)
    assert header["backend"] == want


def test_the_cli_offers_every_backend_the_runner_has():
    from sweep import cli
    from sweep.run import runner

    assert cli.BACKENDS == runner.BACKENDS


def test_sweep_bench_takes_its_own_options(capsys):
    with pytest.raises(SystemExit) as done:
        main(["bench", "--help"])
    assert done.value.code == 0 and "--mix" in capsys.readouterr().out
