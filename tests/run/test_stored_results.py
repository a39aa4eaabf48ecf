"""Every stored result still reproduces: a few stored episodes of each metric of each study
folder under results/, re-simulated from the stored study spec by today's code on the
native backend (the one that stored them), give the stored outcome and metrics.

A study that a model change has outdated is listed in results/stale.toml until it is
regenerated: it is not re-simulated, and the list may name only studies that exist."""
from __future__ import annotations

import os
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sweep.run.runner import execute_local
from sweep.run.storage import MANIFEST, load_results, plan_chunks, read_manifest
from sweep.study.load import episodes, study_from_spec

RESULTS = Path(__file__).resolve().parents[2] / "results"
PER_METRIC = 2  # the shortest stored episode of each of this many outcomes
# A chunk's batch shape changes the float32 rounding of the batched JAX tick, and contact-
# rich episodes amplify it (docs/modelling.md, "Replay and batch shape"): re-run alone, a
# stored FTL episode lands within these of its stored metrics (shift episodes: exactly);
# a peak torque is a one-tick maximum, the noisiest of them (envelope_wheel_radius, 0.20 m
# step with a riser, r = 0.08, trial 0: the same success at the same 20.1 s, its wheel
# peak 1.42 of stall in its chunk of 32 and 0.90 alone). The outcome must be the stored one.
TOLERANCE = {"t_end": 0.1, "progress": 0.005, "peak_joint_torque_ratio": 0.25,
             "peak_wheel_torque_ratio": 0.6}
ENERGY_RTOL = 0.15  # energy sums |tau omega| over every tick: the noise of each adds up
# The tick also rounds differently between machines (likely XLA's code for the CPU's
# vector width), so results stored on one machine replay on another only to rounding.
# Successes stay within TOLERANCE; a failure ends on a watchdog (stuck_time, sat_time)
# after the robot has fought the terrain, which amplifies it: on an AMD EPYC with AVX2 and
# no AVX-512, a stored TORQUE_SATURATED stair episode (table3, 0.40 m rises, trial 3) ended
# 1.96 s later at progress 1.98 against 1.91, the same outcome. A failure keeps its
# outcome, and its end within:
FAILURE_TOLERANCE = {"t_end": 5.0, "progress": 0.2}
# Stored failures that, re-run alone, end in another failure: far past a boundary the
# robot fights the terrain for long enough that the batch shape's rounding changes how
# it gives up. Each must still fail. Measured: r = 0.03 on a 1.3 m step with a riser
# (0.65 m is its limit), trial 1: JOINT_LIMIT at 26.7 s in its chunk of 32, STUCK at
# 36.9 s alone; the other three trials of that step end STUCK at 36.2-36.5 s.
DIVERGENT_FAILURES = {"c1cbdca476c8-1-21ca7630"}


def _metric_folders() -> dict[str, list[Path]]:
    """results/<study>[/<metric>] -> its pass folders (each holding a manifest)."""
    out: dict[str, list[Path]] = {}
    for root, _, files in sorted(os.walk(RESULTS)):
        if MANIFEST in files or "manifest.jsonl" in files:
            rel = Path(root).relative_to(RESULTS)
            key = "/".join(rel.parts[:2]) if len(rel.parts) > 1 else rel.parts[0]
            out.setdefault(key, []).append(Path(root))
    return out


def _sample(folders: list[Path]) -> list[tuple[Path, str]]:
    """(pass folder, episode id): the shortest episode of the first PER_METRIC outcomes
    (by their shortest t_end), so each metric is checked on its cheapest episodes."""
    frames = [load_results(f, columns=["episode_id", "outcome", "t_end"]).assign(folder=str(f))
              for f in folders]
    df = pd.concat(frames, ignore_index=True).sort_values(["t_end", "episode_id"])
    first = df.drop_duplicates("outcome").head(PER_METRIC)
    return [(Path(r.folder), r.episode_id) for r in first.itertuples()]


FOLDERS = _metric_folders()
STALE = tomllib.loads((RESULTS / "stale.toml").read_text())


def test_stale_list_names_stored_studies():
    studies = {k.split("/")[0] for k in FOLDERS}
    assert set(STALE["studies"]) <= studies
    assert STALE["why"].strip()


def test_unfinished_list_names_exactly_the_metrics_missing_from_envelopes():
    """An envelope run stopped part way (results/stale.toml's `unfinished`, resumed by its
    study's command) is declared: each envelope folder's envelopes.csv holds every metric
    of its study file but those listed (stored in part, or not yet begun)."""
    from sweep.analysis.envelope import load_envelopes

    missing = set()
    for csv in sorted(RESULTS.glob("*/envelopes.csv")):
        study_file = RESULTS.parent / "studies" / f"{csv.parent.name}.toml"
        if study_file.exists():
            have = set(pd.read_csv(csv)["metric"])
            missing |= {f"{csv.parent.name}/{m.name}" for m in load_envelopes(study_file)[1]
                        if m.name not in have}
    assert missing == set(STALE.get("unfinished", []))


def test_every_study_folder_is_sampled():
    studies = {k.split("/")[0] for k in FOLDERS}
    assert {"table2", "table3", "envelope_module_length", "envelope_wheel_radius",
            "envelope_torque", "design_space", "stairs_iso"} <= studies


@pytest.mark.parametrize("metric", sorted(FOLDERS))
def test_stored_episodes_reproduce(metric):
    if metric.split("/")[0] in STALE["studies"]:
        pytest.skip(f"{metric}: stale (results/stale.toml), to be regenerated")
    for folder, episode_id in _sample(FOLDERS[metric]):
        header, _, _ = read_manifest(folder)
        assert header["backend"] == "mujoco"
        study = study_from_spec(header["spec"], str(folder))
        assert study.study_hash == header["study_hash"]
        ep = [e for e in episodes(study) if e.episode_id == episode_id]
        assert ep, f"{folder}: today's study plans no episode {episode_id}"
        stored = load_results(folder).set_index("episode_id").loc[episode_id]
        [(_, row)] = execute_local(study, plan_chunks(ep, 1), "mujoco", 0)
        row = row.iloc[0]
        if episode_id in DIVERGENT_FAILURES:
            assert row["outcome"] not in ("success", "running"), (folder, episode_id)
            continue
        assert row["outcome"] == stored["outcome"], (folder, episode_id, row["reason"])
        failed = stored["outcome"] != "success"
        for k, atol in (FAILURE_TOLERANCE if failed else TOLERANCE).items():
            assert abs(row[k] - stored[k]) <= atol, (folder, episode_id, k, row[k], stored[k])
        if not failed:
            assert np.isclose(row["energy"], stored["energy"], rtol=ENERGY_RTOL), (folder, episode_id)
