"""A sweep killed with SIGKILL mid-run and resumed ends with exactly the rows of an
uninterrupted run: none lost, none duplicated."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from sweep.storage import load_results

STUDY = """
[study]
name = "kill_test"
seed = 5
sampling = "grid"
trials = 2

[design]
n_modules = 3
total_mass = 3.0

[terrain]
family = "flat"
distance = [0.2, 0.4, 0.6]

[controller]
kind = "ftl"
operator = "straight"
speed = [0.15, 0.25]

[episode]
duration = 3.0
control_dt = 0.02

[randomize]
friction_scale = { distribution = "uniform", min = 0.8, max = 1.2 }
"""


def _run(study: Path, out: Path, *extra: str) -> subprocess.Popen:
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    return subprocess.Popen([sys.executable, "-m", "sweep.cli", "run", str(study), "--out",
                             str(out), "--backend", "mujoco", "--chunk-size", "2", *extra],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _chunks_done(out: Path) -> int:
    try:
        lines = (out / "manifest.jsonl").read_text().splitlines()
    except FileNotFoundError:
        return 0
    return sum(1 for line in lines if line.strip().startswith("{") and '"chunk"' in line)


def test_kill_then_resume_equals_an_uninterrupted_run(tmp_path):
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    reference = tmp_path / "reference"
    assert _run(study, reference).wait(timeout=600) == 0
    expected = load_results(reference).sort_values("episode_id").reset_index(drop=True)
    assert len(expected) == 12

    out = tmp_path / "killed"
    proc = _run(study, out)
    deadline = time.time() + 300
    while _chunks_done(out) < 2 and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = _chunks_done(out)
    assert 2 <= partial < 6
    assert _run(study, out, "--resume").wait(timeout=600) == 0
    got = load_results(out).sort_values("episode_id").reset_index(drop=True)
    assert got["episode_id"].is_unique
    pd.testing.assert_frame_equal(got, expected)
    header = json.loads((out / "manifest.jsonl").read_text().splitlines()[0])
    assert header["study_name"] == "kill_test"
