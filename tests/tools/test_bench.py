"""`sweep bench --mix`: the seeded mix of design-space episodes, and a tiny native run
through the command line (one row, its JSON line, agreement with native)."""
from __future__ import annotations

import copy
import dataclasses
import json

import pytest

from sweep.tools import bench
from sweep.run.runner import check_backend
from sweep.tools.bench_mix import chunked, compare, covered, mix, mjx_study, table

METRICS = {"max_trench_width", "max_step_without_riser", "max_step_with_riser",
           "min_l_path_width", "propulsion_speed", "max_stair_rise"}


def _ids(parts) -> list[str]:
    return [e.episode_id for p in parts for e in p.episodes]


def test_the_mix_is_the_same_for_a_seed_and_differs_for_another():
    assert _ids(mix(60, 0)) == _ids(mix(60, 0))
    assert _ids(mix(60, 0)) != _ids(mix(60, 1))
    assert len(set(_ids(mix(60, 0)))) == 60  # drawn without replacement


def test_the_mix_covers_every_metric_terrain_and_many_designs():
    parts = mix(62, 0)
    assert {p.metric for p in parts} == METRICS
    assert {p.study.terrain_family for p in parts} == {"trench", "step", "l_corridor", "flat",
                                                       "stairs"}
    assert sorted(len(p.episodes) for p in parts) == [10, 10, 10, 10, 11, 11]
    for p in parts:  # each share is that metric's own episodes, on several designs
        assert {e.group for e in p.episodes} == {p.episodes[0].instance.group}
        assert p.episodes[0].instance.terrain.family == p.study.terrain_family
        designs = {dataclasses.astuple(e.instance.design) for e in p.episodes}
        assert len(designs) >= 5


def test_one_metric_alone_draws_what_it_draws_in_the_whole_mix():
    whole = {p.metric: _ids([p]) for p in mix(60, 3)}
    alone = mix(60, 3, only=["max_stair_rise"])
    assert [p.metric for p in alone] == ["max_stair_rise"]
    assert _ids(alone) == whole["max_stair_rise"]
    with pytest.raises(ValueError, match="unknown metrics"):
        mix(60, 3, only=["no_such_metric"])


def test_a_metric_left_out_does_not_bound_the_mix():
    """propulsion_speed's coarse pass has 1000 episodes: a mix of another metric alone may
    ask each share for more than that."""
    with pytest.raises(ValueError, match="propulsion_speed"):
        mix(6 * 1024, 0)
    (part,) = mix(6 * 1024, 0, only=["max_trench_width"])
    assert len(part.episodes) == 1024


def test_a_duration_cap_shortens_long_episodes_and_changes_the_key():
    full, capped = mix(6, 0), mix(6, 0, duration=25.0)
    assert [p.study.duration for p in full] == [30.0, 60.0, 60.0, 35.0, 20.0, 150.0]
    assert [p.study.duration for p in capped] == [25.0, 25.0, 25.0, 25.0, 20.0, 25.0]
    assert [p.key for p in full][4] == [p.key for p in capped][4]  # 20 s: not capped
    assert [p.key for p in full][0] != [p.key for p in capped][0]


def test_the_mjx_rows_run_a_study_mjx_accepts_and_change_only_the_wheel_contact():
    study = mix(6, 0)[0].study
    with pytest.raises(ValueError, match="wheel_contact"):
        check_backend(study.physics, "mjx")  # the mix is of the default model: disc wheels
    on_mjx = mjx_study(study)
    check_backend(on_mjx.physics, "mjx")
    assert dataclasses.replace(on_mjx, physics=study.physics) == study


def test_chunks_hold_one_metric_each_and_at_most_the_chunk_size():
    plan = chunked(mix(30, 0), 2)
    assert all(len(c.episodes) <= 2 for _, c in plan)
    assert len(plan) == 6 * 3  # 5 episodes a metric
    assert all({e.episode_id for e in c.episodes} <= {e.episode_id for e in p.episodes}
               for p, c in plan)


def test_covered_counts_overlapping_spans_once_and_clips_them():
    assert covered([(0, 2), (1, 3), (5, 6)], 0, 10) == pytest.approx(4)
    assert covered([(0, 2), (0.5, 1)], 1, 10) == pytest.approx(1)
    assert covered([(0, 1)], 2, 3) == 0


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """6 episodes (one a metric) of 0.2 s on native MuJoCo, through `sweep bench`'s main."""
    path = tmp_path_factory.mktemp("bench") / "mix.jsonl"
    code = bench.main(["--mix", "6", "--backends", "mujoco", "--duration", "0.2",
                       "--threads", "1", "--json", str(path)])
    assert code == 0
    return path


def test_a_tiny_native_run_gives_one_row_and_its_json_line(tiny, capsys):
    lines = tiny.read_text().splitlines()
    assert len(lines) == 1
    row = json.loads(lines[0])
    for key in ("backend", "device", "episodes", "episodes_per_s", "steps_per_s",
                "lane_steps_per_s", "occupancy", "compile_s_per_group", "build_s",
                "peak_bytes_per_episode", "agree_pct", "x_native", "outcomes", "by_metric"):
        assert key in row, key
    assert row["backend"] == "mujoco" and row["device"].startswith("cpu x")
    assert row["episodes"] == 6 and set(row["by_metric"]) == METRICS
    assert row["outcomes"] == {"timeout": 6}  # nothing decides an episode in 0.2 s
    assert row["steps"] == row["lane_steps"] == 6 * 100  # 0.2 s at 2 ms a step
    assert row["occupancy"] == 1.0 and not row["occupancy_measured"]
    assert set(row["compile_s_per_group"]) == METRICS
    assert row["peak_bytes_per_episode"] is None
    assert row["agree_pct"] == 100.0 and row["x_native"] == 1.0
    assert row["native_from"] == "this run"
    assert row["mix"]["n"] == 6 and row["mix"]["duration_cap"] == 0.2
    text = table([row])
    assert text.splitlines()[2].split()[0] == "mujoco" and "by construction" in text


def test_agreement_comes_from_the_files_native_row_when_native_did_not_run(tiny):
    native = json.loads(tiny.read_text().splitlines()[0])
    other = copy.deepcopy(native)
    other.update(backend="mjx", episodes_per_s=2 * native["episodes_per_s"])
    other["by_metric"]["max_stair_rise"]["outcome"] = [1]  # one of six disagrees
    del other["by_metric"]["propulsion_speed"]  # a run of five metrics' shares
    compare([other], str(tiny))
    assert other["native_from"] == str(tiny)
    assert other["agree_pct"] == pytest.approx(100 * 4 / 5)
    assert other["by_metric"]["max_stair_rise"]["agree_pct"] == 0.0
    net = sum(m["run_s"] - m["compile_s"] for k, m in native["by_metric"].items()
              if k != "propulsion_speed")
    assert other["x_native"] == pytest.approx(other["episodes_per_s"] / (5 / net))
    lone = copy.deepcopy(other)
    compare([lone], None)
    assert lone["agree_pct"] is None and lone["x_native"] is None


def test_bench_help_and_bad_mix_arguments(capsys):
    with pytest.raises(SystemExit) as e:
        bench.main(["--help"])
    assert e.value.code == 0 and "--mix N" in capsys.readouterr().out
    assert bench.main(["--mix", "6", "--backends", "mujoco,nope"]) == 2
    assert bench.main(["--mix", "0"]) == 2
    assert bench.main(["--mix", "6", "--only", "no_such_metric"]) == 2
    assert "unknown metrics" in capsys.readouterr().err
