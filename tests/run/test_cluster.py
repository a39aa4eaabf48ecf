"""Ray: a sweep run as Ray tasks stores exactly the rows of a local run, also when a
worker is killed mid-chunk (the task is retried) or the driver is killed (resume)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from sweep.run.runner import run_study
from sweep.run.storage import MANIFEST, load_results
from sweep.study.load import loads_study

from small_study import FRICTION, small_study

ray = pytest.importorskip("ray")
# ray.init starts its GCS server and raylet with Popen(preexec_fn=...), which runs JAX's
# at-fork hook and its warning; those children exec at once and never touch JAX's threads.
pytestmark = pytest.mark.filterwarnings(r"ignore:os\.fork\(\) was called:RuntimeWarning")

STUDY = small_study("ray_test", 9, {"family": "flat", "distance": [0.2, 0.4, 0.6]}, trials=2,
                    controller={"speed": [0.15, 0.25]}, episode={"duration": 4.0},
                    randomize=FRICTION)


@pytest.fixture(scope="module")
def cluster():
    """One local Ray instance for the module (two CPUs, no dashboard)."""
    from sweep.run.cluster import Cluster, resolve

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield resolve(Cluster(), None)[0], ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The same study run locally, sorted by episode id."""
    out = tmp_path_factory.mktemp("local")
    study = loads_study(STUDY, file="ray_test.toml")
    run_study(study, str(out), backend="mujoco", chunk_size=2)
    return load_results(out).sort_values("episode_id").reset_index(drop=True)


def _sorted(out: Path) -> pd.DataFrame:
    return load_results(out).sort_values("episode_id").reset_index(drop=True)


def _chunk_workers() -> list[int]:
    """Ray workers busy with a chunk (Ray titles a busy worker ray::<function name>)."""
    pids = []
    for entry in os.scandir("/proc"):
        if entry.name.isdigit():
            try:
                cmd = Path(entry.path, "cmdline").read_bytes()
            except OSError:
                continue
            if cmd.startswith(b"ray::_run_chunk"):
                pids.append(int(entry.name))
    return pids


def test_ray_run_equals_a_local_run_row_for_row(cluster, reference, tmp_path):
    from sweep.run.cluster import executor

    cfg, _ = cluster
    assert cfg.gpus_per_task == 0  # a CPU cluster: mujoco tasks
    study = loads_study(STUDY, file="ray_test.toml")
    result = run_study(study, str(tmp_path), backend="mujoco", chunk_size=2,
                       execute=executor(cfg), device="ray")
    assert result["ran"] == 12
    pd.testing.assert_frame_equal(_sorted(tmp_path), reference)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds workers through /proc")
def test_a_worker_killed_mid_chunk_is_retried_without_lost_or_duplicated_rows(
        cluster, reference, tmp_path):
    from sweep.run.cluster import executor

    cfg, _ = cluster
    study = loads_study(STUDY, file="ray_test.toml")
    killed: list[int] = []
    stop = threading.Event()

    def killer():
        while not stop.is_set() and not killed:
            pids = _chunk_workers()
            if pids:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
            time.sleep(0.05)

    thread = threading.Thread(target=killer)
    thread.start()
    try:
        run_study(study, str(tmp_path), backend="mujoco", chunk_size=2, execute=executor(cfg),
                  device="ray")
    finally:
        stop.set()
        thread.join()
    assert killed, "no busy worker was seen to kill"
    got = _sorted(tmp_path)
    assert got["episode_id"].is_unique
    pd.testing.assert_frame_equal(got, reference)


def test_driver_killed_then_resumed_on_the_cluster(cluster, reference, tmp_path):
    _, address = cluster
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "sweep.cli", "run", str(study), "--out", str(out),
           "--cluster", "ray", "--address", address, "--chunk-size", "2"]
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    log = tmp_path / "driver.stderr"  # a file, not a pipe nobody drains while polling
    with open(log, "wb") as err:
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=err)
    manifest = out / MANIFEST
    deadline = time.time() + 300  # 45 s alone on 2 cores; a loaded machine took over 120
    while proc.poll() is None and time.time() < deadline:
        if manifest.exists() and manifest.read_text().count('"kind": "chunk"') >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, log.read_text()[-2000:]
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = manifest.read_text().count('"kind": "chunk"') if manifest.exists() else 0
    assert 2 <= done < 6, f"the driver had stored {done} chunks when killed (wait: 300 s)"
    resumed = subprocess.run(cmd + ["--resume"], env=env, capture_output=True, text=True,
                             timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert "run now" in resumed.stdout
    pd.testing.assert_frame_equal(_sorted(out), reference)
