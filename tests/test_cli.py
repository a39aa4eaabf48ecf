"""The command line: bad input exits 2 before touching anything; a run stores its rows."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from sweep.cli import main
from sweep.storage import load_results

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


def test_run_stores_one_row_per_episode_and_refuses_to_overwrite(tmp_path, capsys):
    study = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    assert main(["run", str(study), "--out", str(out), "--backend", "mujoco"]) == 0
    df = load_results(out)
    assert sorted(df["terrain.distance"]) == [0.3, 1.5]
    assert df["episode_id"].is_unique
    # 6 s at 0.2 m/s: the tail (0.54 m behind the head) passes 0.3 m, not 1.5 m: the shorter goal is reached, the longer one not
    assert set(df.loc[df["terrain.distance"] == 0.3, "outcome"]) == {"success"}
    assert set(df.loc[df["terrain.distance"] == 1.5, "outcome"]) == {"timeout"}
    assert main(["run", str(study), "--out", str(out), "--backend", "mujoco"]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["run", str(study), "--out", str(out), "--backend", "mujoco", "--resume"]) == 0
    assert len(load_results(out)) == 2


def test_console_script_entry_point_runs():
    result = subprocess.run([sys.executable, "-m", "sweep.cli", "--help"], capture_output=True,
                            text=True, check=True)
    assert "validate" in result.stdout and "run" in result.stdout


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
        assert not out.exists()
