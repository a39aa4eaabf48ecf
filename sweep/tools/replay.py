"""Replay one episode of a finished sweep in 3D and check it against the stored row.

    sweep replay OUT --episode ID [--rrd FILE] [--video FILE.mp4]
    python -m sweep.tools.replay --picture docs/replay.png      # the README's stairs picture

The study is rebuilt from the manifest header's spec (its hash must match) and the episode
re-simulated as the "mujoco" backend runs it (sweep/sim/backends/recording.py). Exit status: 0 same
outcome as stored, 1 not (or no rendering), 2 bad input. Imports are deferred (the CLI
imports this module for every command).
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path
from typing import Any

if sys.platform == "linux" and not os.environ.get("DISPLAY") and not os.environ.get("MUJOCO_GL"):
    os.environ["MUJOCO_GL"] = "egl"  # headless: GLFW has no display to render on

VIDEO_SIZE, VIDEO_FPS = (480, 640), 25  # (height, width) [px], frames per second


class ReplayError(ValueError):
    """Bad input: no such folder, no study spec, unknown episode (exit status 2)."""


class RenderUnavailable(RuntimeError):
    """MuJoCo's offscreen renderer cannot open a GL context here."""


@dataclasses.dataclass(frozen=True)
class ReplayResult:
    episode_id: str
    outcome: str  # replayed
    stored_outcome: str
    t_end: float  # [s], replayed
    stored_t_end: float
    backend: str  # the sweep's backend (the replay always runs native MuJoCo)
    message: str
    rrd_path: Path | None
    video_path: Path | None
    trace: Any = dataclasses.field(repr=False)  # sweep.sim.backends.recording.Trace

    @property
    def match(self) -> bool:
        return self.outcome == self.stored_outcome


def load_sweep(out_dir: str | os.PathLike) -> tuple[Any, dict]:
    """(Study, manifest header) of a sweep's output folder; ReplayError if unusable."""
    from sweep.run.storage import MANIFEST, StorageError, read_manifest
    from sweep.study.load import StudyError
    out = Path(out_dir)
    if not out.is_dir():
        raise ReplayError(f"{out}: no such output folder")
    try:
        header, _, _ = read_manifest(out)
        if "spec" not in header:
            raise ReplayError(f"{out / MANIFEST}: the header holds no study spec")
        from sweep.study.load import study_from_spec
        study = study_from_spec(header["spec"], f"{out / MANIFEST} (spec)")
    except (StorageError, StudyError) as e:
        raise ReplayError(str(e)) from None
    if study.study_hash != header.get("study_hash"):
        raise ReplayError(f"{out}: the stored spec rebuilds study {study.study_hash[:12]}, "
                          f"not the stored {str(header.get('study_hash'))[:12]}")
    return study, header


def _mismatch_note(header: dict) -> str:
    if header.get("backend") == "mjx":
        return ("the sweep ran on the mjx backend and the replay on native MuJoCo, whose "
                "contacts and solver differ: the two may legitimately disagree")
    from sweep.run.fingerprint import code_fingerprint, same_code
    from sweep.run.storage import package_versions
    then = header.get("versions", {})
    changed = [f"{k} {then.get(k)} -> {v}" for k, v in package_versions().items()
               if then.get(k) != v]
    code = code_fingerprint()
    if not same_code(header.get("code"), code):
        changed.append(f"the code (fingerprint {header.get('code') or 'not recorded'} -> {code})")
    return ("a native replay should reproduce a native run; changed since the sweep: "
            + (", ".join(changed) or "no package version, not the code (the machine?)"))


def replay(out_dir: str | os.PathLike, episode_id: str, rrd_path: str | os.PathLike | None = None,
           video_path: str | os.PathLike | None = None, on_tick: Any = None) -> ReplayResult:
    """Re-simulate one stored episode; `result.match` says whether its outcome is the stored
    one (`result.message` says it loudly when not). `on_tick(model, data)`: a probe called
    after each tick's physics (`sweep.sim.backends.recording.record_episode`)."""
    study, header = load_sweep(out_dir)
    from sweep.study.load import episodes
    ep = next((e for e in episodes(study) if e.episode_id == episode_id), None)
    if ep is None:
        raise ReplayError(f"{out_dir}: study {study.name!r} has no episode {episode_id!r}")
    from sweep.run.storage import load_results
    rows = load_results(out_dir)
    row = rows[rows["episode_id"] == episode_id] if len(rows) else rows
    if not len(row):
        raise ReplayError(f"{out_dir}: episode {episode_id!r} is not stored yet")
    if video_path is not None:
        _renderer(None)  # fail before simulating
    from sweep.run.assemble import episode_spec
    from sweep.sim.build import build_group
    from sweep.sim.backends.recording import record_episode
    from sweep.tools.rerun_log import write_rrd
    from sweep.sim.metrics import Outcome
    from sweep.sim.reasons import reasons
    spec, controller = episode_spec(study, ep)
    group = build_group([spec], controller, study.duration, study.control_dt)
    trace = record_episode(group, on_tick)
    outcome = Outcome(int(trace.metrics.outcome)).name.lower()
    t_end = float(trace.metrics.t_end)
    stored, stored_t = str(row["outcome"].iloc[0]), float(row["t_end"].iloc[0])
    reason = reasons(trace.metrics, spec.design.n_modules)[0]  # the rows' `reason` text
    text = f"episode {episode_id}: replayed {outcome} at {t_end:.2f} s ({reason})"
    message = f"{text}, as stored (at {stored_t:.2f} s)" if outcome == stored else (
        f"MISMATCH {text}, but the sweep stored {stored} at {stored_t:.2f} s; "
        + _mismatch_note(header))
    rrd = None if rrd_path is None else write_rrd(
        trace, group.scenes[0], rrd_path, recording_id=episode_id, texts=[
            (t_end, "outcome", reason),
            (t_end, "replay", message)])
    video = write_video(group.scenes[0], trace, video_path) if video_path is not None else None
    return ReplayResult(episode_id, outcome, stored, t_end, stored_t, str(header.get("backend")),
                        message, rrd, video, trace)


def _renderer(model: Any, size: tuple[int, int] = VIDEO_SIZE) -> Any:
    import mujoco
    if model is None:  # just probe the GL context
        model = mujoco.MjModel.from_xml_string("<mujoco/>")
    # The offscreen buffer must hold the frame (a rendering setting, no physics).
    model.vis.global_.offheight = max(model.vis.global_.offheight, size[0])
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, size[1])
    try:
        return mujoco.Renderer(model, *size)
    except Exception as e:  # GL platforms fail with many exception types
        raise RenderUnavailable(f"offscreen rendering unavailable: MUJOCO_GL="
                                f"{os.environ.get('MUJOCO_GL', '')!r}: {type(e).__name__}: {e}; "
                                f"set MUJOCO_GL=egl or osmesa before Python starts") from None


def _frames(scene: Any, qpos: Any, size: tuple[int, int], azimuth: float, elevation: float,
            distance: float, lookat: Any = None) -> Any:
    """Rendered RGB frames, one per qpos row; the camera follows the robot's mean axle."""
    import mujoco
    import numpy as np
    renderer, data = _renderer(scene.model, size), mujoco.MjData(scene.model)
    light = scene.model.vis.headlight  # the scene's one overhead light is dim
    light.ambient[:], light.diffuse[:] = 0.35, 0.5
    cam = mujoco.MjvCamera()
    cam.azimuth, cam.elevation, cam.distance = azimuth, elevation, distance
    try:
        for q in qpos:
            data.qpos[:] = q
            mujoco.mj_forward(scene.model, data)
            cam.lookat[:] = (np.mean(data.site_xpos[scene.layout.site_axle], axis=0)
                             if lookat is None else lookat)
            renderer.update_scene(data, cam)
            yield renderer.render()
    finally:
        renderer.close()


def write_video(scene: Any, trace: Any, path: str | os.PathLike) -> Path:
    """An mp4 (needs imageio with ffmpeg), a .gif (Pillow), or else PNG frames in a folder
    `<path stem>_frames/` next to `path`, which is returned instead."""
    from PIL import Image
    path = Path(path)
    dt = float(trace.t[1] - trace.t[0]) if len(trace.t) > 1 else 1.0
    frames = _frames(scene, trace.qpos[::max(1, round(1.0 / (VIDEO_FPS * dt)))], VIDEO_SIZE,
                     70.0, -20.0, 1.8)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=1000 // VIDEO_FPS)
        return path
    try:
        import imageio.v2 as imageio
        writer = imageio.get_writer(path, fps=VIDEO_FPS)
    except (ImportError, ValueError, RuntimeError):  # no mp4 encoder: PNGs, no new dependency
        folder = path.with_name(path.stem + "_frames")
        folder.mkdir(exist_ok=True)
        for i, f in enumerate(frames):
            Image.fromarray(f).save(folder / f"frame_{i:05d}.png")
        return folder
    with writer:
        for f in frames:
            writer.append_data(f)
    return path


# Fig. 9(c) steep stairs and a hand-set pose: head module on the first tread, modules 2-4
# down the 0.35 m riser, the rest on the floor (pitches from a clearance search).
PICTURE_STAIRS = dict(rises=(0.35, 0.35, 0.35), treads=(0.25, 0.25))
PICTURE_HEAD = (0.19, 0.0, 0.4)  # head axle [m]
PICTURE_PITCH = (-0.2, -0.9, 0.096, 1.004, 0.0, 0.0, 0.0, 0.0)  # pitch1..8 [rad]


def picture(path: str | os.PathLike, size: tuple[int, int] = (720, 1280)) -> Path:
    """The README picture: the robot on the steep stairs, rendered offscreen by MuJoCo."""
    import mujoco
    import numpy as np
    from models.robot.design import RobotDesign
    from models.scene import compile_scene
    from models.terrain.families import stairs
    scene = compile_scene(RobotDesign(), stairs(**PICTURE_STAIRS))
    data = mujoco.MjData(scene.model)
    data.qpos[:3] = PICTURE_HEAD
    data.qpos[scene.layout.qpos_pitch] = PICTURE_PITCH
    frame = next(_frames(scene, [data.qpos.copy()], size, 70.0, -20.0, 2.3,
                         lookat=np.array([-0.35, 0.0, 0.3])))
    from PIL import Image
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(frame).save(path)
    return Path(path)


def bad_input_errors() -> tuple[type[Exception], ...]:
    """What `replay` raises for bad input (exit status 2): no folder or episode, an
    unreadable manifest, a study spec that no longer parses. For the replaying commands,
    which also set JAX_PLATFORMS=cpu first (native backend: JAX only runs the tick)."""
    from sweep.run.storage import StorageError
    from sweep.study.load import StudyError
    return ReplayError, StorageError, StudyError


def run_replay_command(args: argparse.Namespace) -> int:
    os.environ.setdefault("JAX_PLATFORMS", "cpu")  # native backend: JAX only runs the tick
    try:
        rrd = args.rrd or Path(args.out) / "_replays" / f"{args.episode}.rrd"
        result = replay(args.out, args.episode, rrd_path=rrd, video_path=args.video)
    except (*bad_input_errors(), RenderUnavailable) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1 if isinstance(e, RenderUnavailable) else 2
    print(result.message, file=sys.stdout if result.match else sys.stderr)
    print(f"recording: {result.rrd_path}" + (f", video: {result.video_path}"
                                             if result.video_path else ""))
    return 0 if result.match else 1


def add_replay_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register `sweep replay OUT --episode ID [--rrd FILE] [--video FILE.mp4]`."""
    p = subparsers.add_parser("replay", help="re-simulate one stored episode in 3D (rerun)")
    p.add_argument("out", help="the sweep's output folder")
    p.add_argument("--episode", required=True, help="its episode_id in the results")
    p.add_argument("--rrd", help="recording to write (default: OUT/_replays/ID.rrd, hidden from Parquet readers)")
    p.add_argument("--video", help="also render it: .mp4 (imageio-ffmpeg), .gif, else PNG frames")
    p.set_defaults(func=run_replay_command)
    return p


def main(argv: list[str] | None = None) -> int:
    """`python -m sweep.tools.replay OUT --episode ID ...`, or `--picture FILE.png`."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--picture"] and len(argv) == 2:
        try:
            print(picture(argv[1]))
            return 0
        except RenderUnavailable as e:
            print(f"error: {e}", file=sys.stderr)
            return 1
    parser = argparse.ArgumentParser(prog="python -m sweep.tools.replay")
    args = add_replay_parser(parser.add_subparsers()).parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
