"""Replaying a stored episode: same outcome as the sweep, a readable rerun recording, loud
mismatches, exit status 2 on bad input."""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rerun.chunk as rrc

from controller_jax.curve import straight_curve
from sweep.tools.rerun_log import connecting_strips, curve_points, find_field
from sweep.tools.replay import add_replay_parser, replay
from sweep.study.load import study_from_spec
from sweep.run.runner import run_study
from sweep.run.storage import MANIFEST, load_results
from sweep.study.load import loads_study

from small_study import FRICTION, small_study

STUDY = small_study("replay_tiny", 1, {"family": "flat", "distance": 0.3}, trials=2,
                    episode={"duration": 4.0}, randomize=FRICTION)


@pytest.fixture(scope="module")
def sweep_out(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("replay") / "out"
    run_study(loads_study(STUDY, "replay.toml"), str(out), backend="mujoco")
    return out


@pytest.fixture(scope="module")
def replayed(sweep_out):
    row = load_results(sweep_out).query("trial == 1").iloc[0]  # a randomised trial
    rrd = sweep_out.parent / "ep.rrd"
    return row, replay(sweep_out, row["episode_id"], rrd_path=rrd)


def _cli(*argv: str) -> int:
    parser = argparse.ArgumentParser()
    add_replay_parser(parser.add_subparsers())
    args = parser.parse_args(["replay", *argv])
    return args.func(args)


def test_replay_reproduces_the_stored_row(replayed):
    row, result = replayed
    assert result.match and result.outcome == row["outcome"], result.message
    assert result.t_end == pytest.approx(row["t_end"], abs=1e-6)
    assert float(result.trace.metrics.progress) == pytest.approx(row["progress"], abs=1e-6)
    assert len(result.trace.t) == round(result.t_end / 0.02) + 1  # every tick, t = 0 included


def test_recording_holds_scene_curve_scalars_and_outcome(replayed):
    _, result = replayed
    assert result.rrd_path.stat().st_size > 0
    chunks: dict[str, list] = {}
    for chunk in rrc.RrdReader(result.rrd_path).stream().to_chunks():
        chunks.setdefault(chunk.entity_path, []).append(chunk.to_record_batch().to_pydict())

    def column(entity: str, name: str) -> list:
        return [v for c in chunks[entity] if name in c for v in c[name]]

    assert len(column("/world/terrain", "Boxes3D:half_sizes")[0]) == 1  # flat: one box
    # The section: a link is a capsule of the body's half height (85 mm section) and spans
    # the link length; the wheels are discs of the wheel radius, 20 mm wide.
    np.testing.assert_allclose(column("/world/robot/link0/link0", "Capsules3D:radii"), [[0.0425]])
    np.testing.assert_allclose(column("/world/robot/link0/link0", "Capsules3D:lengths"), [[0.0905]])
    np.testing.assert_allclose(column("/world/robot/wheel0_L/wheel0_L", "Cylinders3D:radii"), [[0.05]])
    np.testing.assert_allclose(column("/world/robot/wheel0_L/wheel0_L", "Cylinders3D:lengths"), [[0.02]])
    head = column("/world/robot/link0", "Transform3D:translation")
    assert len(head) == len(result.trace.t)
    np.testing.assert_allclose(head[-1][0], result.trace.xpos[-1, 0], atol=1e-5)
    assert column("/world/target_curve", "LineStrips3D:strips")
    for entity in ("/joints/yaw1/target", "/joints/pitch2/measured", "/sensors/range3/on_tread",
                   "/wheels/axle3_R/speed", "/controller/adapting"):
        assert len(column(entity, "Scalars:scalars")) == len(result.trace.t), entity
    text = column("/outcome", "TextLog:text")[0][0]
    assert text.startswith(f"{result.outcome}: ")
    at = column("/outcome", "sim_time")[0]
    assert at.total_seconds() == pytest.approx(result.t_end, abs=1e-6)


def test_target_curve_passes_through_the_axles(replayed):
    """Driving straight, the curve from the head pose runs through every axle."""
    _, result = replayed
    tr, k = result.trace, len(result.trace.t) - 1
    curve = find_field(tr.state, "curve")
    one = type(curve)(*(np.asarray(getattr(curve, f))[k:k + 1] for f in
                        ("kappa_yaw", "kappa_pitch", "head_frac", "link_length", "tail_rise")),
                      curve.n_modules, curve.cells_per_link, curve.margin_links)
    obs = tr.probe["obs"]
    pts = curve_points(one, np.zeros(1), obs.head_pos[k:k + 1], obs.head_quat[k:k + 1])[0]
    dist = np.linalg.norm(tr.probe["axle_pos"][k][:, None] - pts[None], axis=-1).min(axis=1)
    assert dist.max() < 0.01, (pts[::8], tr.probe["axle_pos"][k])


def test_curve_points_bend_the_documented_way():
    """kappa_yaw > 0 turns left as s grows (so the body behind lies to the left), on a
    circle of radius 1 / kappa; kappa_pitch > 0 bends down (the body behind lies below)."""
    c = straight_curve(0.1, n_modules=3)
    arr = lambda x: np.asarray(x)[None]  # noqa: E731
    for field, axis in (("kappa_yaw", 1), ("kappa_pitch", 2)):
        kappa = {"kappa_yaw": arr(c.kappa_yaw), "kappa_pitch": arr(c.kappa_pitch)}
        kappa[field] = kappa[field] + 2.0
        curve = type(c)(kappa["kappa_yaw"], kappa["kappa_pitch"], arr(c.head_frac),
                        arr(c.link_length), arr(c.tail_rise), 3, c.cells_per_link, c.margin_links)
        pts = curve_points(curve, np.zeros(1), np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]]))[0]
        centre = np.zeros(3)
        centre[axis] = 0.5 if axis == 1 else -0.5
        np.testing.assert_allclose(np.linalg.norm(pts - centre, axis=1), 0.5, atol=1e-4)
        assert np.all(pts[1:, 0] < 0)  # and it trails behind the head


def test_connecting_parts_are_the_active_slots_axles():
    """A shift slot with front module i (1-based) spans modules i, i+1: axles i-1 .. i+1."""
    @dataclasses.dataclass
    class Slots:
        slot_i: np.ndarray
        slot_phase: np.ndarray

    axles = np.arange(2 * 10 * 3, dtype=float).reshape(2, 10, 3)
    state = Slots(np.array([[1, 4], [1, 4]]), np.array([[2, 0], [3, 1]]))  # phase 0: idle
    strips, counts = connecting_strips(state, axles)
    assert counts == [1, 2]
    for got, want in zip(strips, [axles[0, 0:3], axles[1, 0:3], axles[1, 3:6]]):
        np.testing.assert_array_equal(got, want)
    assert connecting_strips(object(), axles) is None  # FTL: no slots, nothing drawn


def test_spec_rebuilds_the_study():
    study = loads_study(STUDY, "replay.toml")
    again = study_from_spec(study.spec_dict)
    assert again.study_hash == study.study_hash and again.instances == study.instances


def test_mismatch_is_loud_and_names_the_mjx_backend(sweep_out, replayed, tmp_path, capsys):
    row, _ = replayed
    out = tmp_path / "tampered"
    shutil.copytree(sweep_out, out)
    for f in out.glob("chunk-*.parquet"):
        table = pd.read_parquet(f)
        table.loc[table["episode_id"] == row["episode_id"], "outcome"] = "stuck"
        table.to_parquet(f, index=False)
    manifest = out / MANIFEST
    lines = manifest.read_text().splitlines()
    header = json.loads(lines[0])
    header["backend"] = "mjx"
    manifest.write_text("\n".join([json.dumps(header, sort_keys=True), *lines[1:]]) + "\n")
    assert _cli(str(out), "--episode", row["episode_id"], "--rrd", str(tmp_path / "x.rrd")) == 1
    err = capsys.readouterr().err
    assert "MISMATCH" in err and "stored stuck" in err and "mjx" in err


def test_bad_input_exits_2(sweep_out, tmp_path, capsys):
    assert _cli(str(sweep_out), "--episode", "no-such-episode") == 2
    assert "no-such-episode" in capsys.readouterr().err
    assert _cli(str(tmp_path / "missing"), "--episode", "x") == 2
    assert "no such output folder" in capsys.readouterr().err


def test_video_and_picture_render_offscreen(sweep_out, tmp_path):
    """In a fresh process, so that sweep.tools.replay picks the headless GL platform first."""
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    ep = load_results(sweep_out)["episode_id"].iloc[0]
    video = tmp_path / "ep.mp4"
    run = subprocess.run([sys.executable, "-m", "sweep.tools.replay", str(sweep_out), "--episode", ep,
                          "--rrd", str(tmp_path / "v.rrd"), "--video", str(video)],
                         env=env, capture_output=True, text=True, timeout=300)
    if "offscreen rendering unavailable" in run.stderr:
        pytest.skip(run.stderr.strip().splitlines()[-1])
    assert run.returncode == 0, run.stderr
    frames = list(video.with_name("ep_frames").glob("*.png"))
    assert video.exists() or len(frames) > 50  # mp4 with imageio-ffmpeg, else 25 fps PNGs
    pic = tmp_path / "pic.png"
    run = subprocess.run([sys.executable, "-m", "sweep.tools.replay", "--picture", str(pic)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and pic.stat().st_size > 10_000, run.stderr


def test_contact_probe_carries_the_robot_weight_on_flat_ground(sweep_out):
    from sweep.tools.contacts import contact_forces, summary
    row = load_results(sweep_out).query("trial == 0").iloc[0]
    result, forces, ticks = contact_forces(sweep_out, row["episode_id"])
    assert result.match, result.message  # the probe only reads the simulation
    per_tick = forces.groupby(["t", "kind"])["normal"].sum().unstack(fill_value=0.0)
    settled = per_tick[per_tick.index > 0.5]  # past the start's settling bounce
    weight = row["design.total_mass"] * 9.81
    assert settled["floor"].mean() == pytest.approx(weight, rel=0.03)
    assert "wall" not in settled or settled["wall"].abs().max() < 1e-9
    # sphere wheels carry it all: 3 modules, 4 axles, two wheels each; no link touches
    assert set(forces["body"]) == {f"wheel{k}_{side}" for k in range(4) for side in "LR"}
    assert len(ticks) == round(result.t_end / 0.02) and ticks.max() == pytest.approx(result.t_end)
    table = summary(forces, ticks, window=0.5)
    assert table["wall_normal_N"].max() == 0.0 and len(table) == math.ceil(result.t_end / 0.5)
    assert table["floor_normal_N"].iloc[1:].to_numpy() == pytest.approx(weight, rel=0.03)


def test_contacts_command_exit_status(sweep_out, tmp_path, capsys):
    from sweep.tools.contacts import add_contacts_parser
    parser = argparse.ArgumentParser()
    add_contacts_parser(parser.add_subparsers())

    def cli(*argv: str) -> int:
        args = parser.parse_args(["contacts", *argv])
        return args.func(args)

    assert cli(str(sweep_out), "no-such-episode") == 2
    assert cli(str(sweep_out), "x", "--window", "0") == 2
    assert "--window" in capsys.readouterr().err
    broken = tmp_path / "broken"
    shutil.copytree(sweep_out, broken)
    (broken / MANIFEST).write_text("not json\n")
    assert cli(str(broken), "x") == 2  # an unreadable manifest: bad input, as for `sweep replay`
    assert capsys.readouterr().err.startswith("error:")
    episode = load_results(sweep_out)["episode_id"].iloc[0]
    assert cli(str(sweep_out), episode, "--window", "1") == 0
    assert "floor_normal_N" in capsys.readouterr().out
