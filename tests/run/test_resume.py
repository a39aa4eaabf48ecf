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
import pytest

from sweep.run.storage import MANIFEST, load_results

from small_study import FRICTION, small_study

STUDY = small_study("kill_test", 5, {"family": "flat", "distance": [0.2, 0.4, 0.6]}, trials=2,
                    controller={"speed": [0.15, 0.25]}, episode={"duration": 3.0},
                    randomize=FRICTION)


def _run(study: Path, out: Path, *extra: str) -> subprocess.Popen:
    """The CLI in a child process. Its stderr goes to a file beside `out` (appended by
    each run), not to a pipe that nobody drains while the test polls or sleeps."""
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    with open(_log(out), "ab") as err:  # the child holds its own descriptor
        return subprocess.Popen([sys.executable, "-m", "sweep.cli", "run", str(study), "--out",
                                 str(out), "--backend", "mujoco", "--chunk-size", "2", *extra],
                                env=env, stdout=subprocess.DEVNULL, stderr=err)


def _log(out: Path) -> Path:
    return out.with_name(f"{out.name}.stderr")


def _succeeds(proc: subprocess.Popen, out: Path) -> None:
    assert proc.wait(timeout=600) == 0, _log(out).read_text()[-2000:]


def _chunks_done(out: Path) -> int:
    try:
        lines = (out / MANIFEST).read_text().splitlines()
    except FileNotFoundError:
        return 0
    return sum(1 for line in lines if line.strip().startswith("{") and '"chunk"' in line)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The study file and the rows of an uninterrupted run, sorted by episode id."""
    tmp = tmp_path_factory.mktemp("reference")
    study = tmp / "study.toml"
    study.write_text(STUDY)
    _succeeds(_run(study, tmp / "out"), tmp / "out")
    expected = load_results(tmp / "out").sort_values("episode_id").reset_index(drop=True)
    assert len(expected) == 12
    return study, expected


def test_kill_then_resume_equals_an_uninterrupted_run(tmp_path, uninterrupted):
    study, expected = uninterrupted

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
    _succeeds(_run(study, out, "--resume"), out)
    got = load_results(out).sort_values("episode_id").reset_index(drop=True)
    assert got["episode_id"].is_unique
    pd.testing.assert_frame_equal(got, expected)
    header = json.loads((out / MANIFEST).read_text().splitlines()[0])
    assert header["study_name"] == "kill_test"


# Kills at chosen moments: the driver patches one storage step of the CLI run so that, at its
# k-th call, it writes a torn piece of the file and SIGKILLs its own process.
DRIVER = r'''
import json, os, signal, sys
from pathlib import Path
from sweep.run import storage

mode, at = sys.argv[1], int(sys.argv[2])
calls = {"n": 0}

def die():
    os.kill(os.getpid(), signal.SIGKILL)

if mode == "parquet":  # mid-write of a chunk file (its temp file is left torn)
    real = storage._atomic_write
    def patched(path, write):
        if path.suffix == ".parquet":
            calls["n"] += 1
            if calls["n"] == at:
                import io
                buf = io.BytesIO(); write(buf); data = buf.getvalue()
                path.with_name(f".{path.name}.tmp-{os.getpid()}").write_bytes(data[:len(data) // 2])
                path.with_name(path.name).write_bytes(data[:len(data) // 3])  # even a torn final file
                die()
        return real(path, write)
    storage._atomic_write = patched
elif mode == "manifest":  # mid-append of a chunk's manifest line
    real = storage._append_line
    def patched(path, entry):
        calls["n"] += 1
        if calls["n"] == at:
            line = json.dumps(entry, sort_keys=True).encode()
            with open(path, "ab") as f:
                f.write(line[:len(line) // 2])
            die()
        return real(path, entry)
    storage._append_line = patched
elif mode == "header":  # before the header is in place: the folder holds no manifest yet
    real = storage._atomic_write
    def patched(path, write):
        if path.name == storage.MANIFEST:
            path.with_name(f".{path.name}.tmp-{os.getpid()}").write_bytes(b'{"kind": "hea')
            die()
        return real(path, write)
    storage._atomic_write = patched

from sweep.cli import main
sys.exit(main(sys.argv[3:]))
'''


@pytest.mark.parametrize("mode,at", [("header", 1), ("parquet", 1), ("parquet", 3),
                                     ("manifest", 2), ("manifest", 5)])
def test_kill_while_writing_then_resume_equals_an_uninterrupted_run(tmp_path, mode, at,
                                                                   uninterrupted):
    study, expected = uninterrupted
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER)
    out = tmp_path / "killed"
    args = ["run", str(study), "--out", str(out), "--backend", "mujoco", "--chunk-size", "2"]
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    killed = subprocess.run([sys.executable, str(driver), mode, str(at), *args], env=env,
                            capture_output=True, timeout=600)
    assert killed.returncode == -signal.SIGKILL, killed.stderr.decode()[-2000:]
    # A folder without a manifest (killed before its header) is started afresh with --resume.
    resumed = subprocess.run([sys.executable, "-m", "sweep.cli", *args, "--resume"], env=env,
                             capture_output=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr.decode()[-2000:]
    got = load_results(out).sort_values("episode_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(got, expected)
    assert not list(out.glob(".*.tmp-*"))  # the torn temp files were cleared


@pytest.mark.parametrize("delay", [0.5, 3.0])
def test_kill_at_a_random_moment_then_resume(tmp_path, delay, uninterrupted):
    """SIGKILL after a fixed delay, wherever it lands: the imports, the header, the first
    model compile (kills after stored chunks and mid-write are the tests above)."""
    study, expected = uninterrupted
    out = tmp_path / "killed"
    proc = _run(study, out)
    time.sleep(delay)
    assert proc.poll() is None, "the run ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL
    assert _chunks_done(out) < 6
    _succeeds(_run(study, out, "--resume"), out)
    got = load_results(out).sort_values("episode_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(got, expected)
