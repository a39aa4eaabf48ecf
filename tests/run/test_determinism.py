"""The same study and seed on the same backend give identical rows on two runs, and a
different seed gives different randomised trials."""
from __future__ import annotations

import pandas as pd

from sweep.run.runner import run_study
from sweep.run.storage import load_results
from sweep.study.load import loads_study

from small_study import FRICTION, small_study

STUDY = small_study(
    "determinism", 21, {"family": "step", "riser": True,
                        "height": {"min": 0.05, "max": 0.2, "step": 0.05}},
    trials=2, study={"sampling": "random", "samples": 4},
    design={"link_length": {"distribution": "uniform", "min": 0.08, "max": 0.1}},
    controller={"operator": "box_climb"}, episode={"duration": 2.0},
    randomize={**FRICTION, "sensor_noise": 0.005,
               "start_yaw_deg": {"distribution": "normal", "mean": 0.0, "std": 2.0}})


def _rows(tmp_path, name, text=STUDY):
    run_study(loads_study(text, file="determinism.toml"), str(tmp_path / name), backend="mujoco",
              chunk_size=3)
    return load_results(tmp_path / name).sort_values("episode_id").reset_index(drop=True)


def test_two_runs_give_identical_rows(tmp_path):
    a, b = _rows(tmp_path, "a"), _rows(tmp_path, "b")
    assert len(a) == 8
    pd.testing.assert_frame_equal(a, b)


def test_another_seed_draws_other_trials(tmp_path):
    a = _rows(tmp_path, "a")
    c = _rows(tmp_path, "c", STUDY.replace("seed = 21", "seed = 22"))
    drawn = lambda df: set(df.loc[df["trial"] > 0, "friction_scale"])  # noqa: E731 (trial 0: nominal)
    assert len(drawn(a)) == 4 and not drawn(a) & drawn(c)
