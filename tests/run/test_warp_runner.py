"""The runner's warp backend: a study stored through it gives native MuJoCo's outcomes,
and a chunk that overflows the contact buffers is run again with larger ones (never with
contacts dropped)."""
from __future__ import annotations

import numpy as np
import pytest

from sweep.sim.backends.warp import warp_available

pytestmark = pytest.mark.skipif(not warp_available(),
                                reason="warp-lang (MuJoCo Warp for mujoco-mjx) is not importable")

from sweep.run.runner import WarpRunner, build_chunk, run_study  # noqa: E402
from sweep.run.storage import load_results, plan_chunks  # noqa: E402
from sweep.sim.metrics import Outcome  # noqa: E402
from sweep.study.load import episodes, loads_study  # noqa: E402

from small_study import small_study  # noqa: E402

# Short modules at 0.5 m/s cross a 5 cm trench and fall into a 45 cm one.
STUDY = small_study("warp_runner", 4, {"family": "trench", "width": [0.05, 0.45], "depth": 0.3},
                    design={"link_length": 0.06}, controller={"speed": 0.5},
                    episode={"duration": 2.8})


def test_a_warp_run_stores_native_outcomes(tmp_path):
    study = loads_study(STUDY, "warp_runner.toml")
    rows = {b: load_results(run_study(study, str(tmp_path / b), backend=b)["out"])
            .sort_values("episode_id").reset_index(drop=True) for b in ("warp", "mujoco")}
    assert list(rows["warp"]["outcome"]) == list(rows["mujoco"]["outcome"])
    assert set(rows["warp"]["outcome"]) == {"success", "fell"}
    np.testing.assert_allclose(rows["warp"]["progress"], rows["mujoco"]["progress"], atol=1e-3)
    assert list(rows["warp"]["reason"].str.split(":").str[0]) == list(rows["warp"]["outcome"])


def test_an_overflowing_chunk_runs_again_with_larger_buffers():
    study = loads_study(STUDY, "warp_runner.toml")
    (chunk,) = plan_chunks(episodes(study), 2)
    group = build_chunk(study, chunk)
    runner = WarpRunner(nconmax=2)  # 8 wheels rest on the floor: 8 contacts a world
    m = runner(group, (chunk.group, 2))
    assert len(runner._cache) >= 2  # it compiled for the grown buffers too
    assert not np.any(np.asarray(m.outcome) == Outcome.DIVERGED)
