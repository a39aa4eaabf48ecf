"""Run a study: episodes -> chunks -> backend -> per-episode rows -> Parquet (resumable).

Data flows one way: a validated Study is expanded into episodes, episodes are planned into
chunks of one topology group, each chunk is built (compiled models, stacked params), run
on a backend, summarised into rows and stored; finished chunks are skipped on resume.
"""
from __future__ import annotations

import collections
import time
from typing import Callable, Iterable

import jax
import numpy as np
import pandas as pd

from sweep.assemble import build_chunk
from sweep.build import Group
from sweep.instances import Episode
from sweep.metrics import Metrics, summary
from sweep.storage import Chunk, open_store, plan_chunks
from sweep.study import Study

BACKENDS = ("mjx", "mujoco")


def rows(chunk: Chunk, metrics: Metrics) -> pd.DataFrame:
    """One row per episode: ids, every design/terrain/controller value, randomisation, metrics."""
    n = len(chunk.episodes)
    out = {k: v[:n] for k, v in summary(metrics).items()}
    table = collections.defaultdict(list)
    for ep in chunk.episodes:
        table["episode_id"].append(ep.episode_id)
        table["instance_id"].append(ep.instance_id)
        table["trial"].append(ep.trial)
        table["group"].append(ep.group)
        for prefix, values in (("design", ep.instance.design), ("terrain", ep.instance.terrain),
                               ("controller", ep.instance.controller)):
            for k, v in values.items():
                table[f"{prefix}.{k}"].append(str(v) if isinstance(v, (list, tuple)) else v)
        table["predicted_feasible"].append(_predicted(ep))
        table["friction_scale"].append(ep.friction_scale)
        table["sensor_noise"].append(ep.sensor_noise)
        table["start_yaw"].append(ep.start_yaw)
    return pd.DataFrame({**table, **out})


def _predicted(ep: Episode) -> object:
    """Eq. (11) feasibility for staircases (None for other terrains)."""
    if ep.instance.terrain.get("family") != "stairs":
        return None
    from models.robot.design import RobotDesign
    from models.terrain.families import build_terrain
    from sweep.shift_params import predicted_feasible

    return predicted_feasible(RobotDesign(**ep.instance.design), build_terrain(**ep.instance.terrain))


class MjxRunner:
    """Compiles one program per (group, chunk shape) and reuses it across chunks."""

    def __init__(self) -> None:
        self._cache: dict[tuple, Callable] = {}

    def __call__(self, group: Group, key: tuple) -> Metrics:
        from sweep.model_stack import stack_models
        from sweep.mjx_rollout import sharded_rollout

        model, axes = stack_models([s.model for s in group.scenes])
        axes_key = tuple(a is None for a in jax.tree_util.tree_leaves(axes, is_leaf=lambda x: x is None))
        cache_key = key + (axes_key,)
        if cache_key not in self._cache:
            self._cache[cache_key] = sharded_rollout(group.program, group.substeps, axes)
        return jax.tree.map(np.asarray, self._cache[cache_key](model, group.params))


def default_chunk_size(backend: str) -> int:
    if backend == "mujoco":
        return 32
    return 1024 if jax.default_backend() == "gpu" else 8


def device_name(backend: str) -> str:
    if backend == "mujoco":
        import os
        return f"cpu x{os.cpu_count()} (mujoco.batch)"
    devs = jax.local_devices()
    return f"{devs[0].device_kind} x{len(devs)}"


def run_study(study: Study, out_dir: str, backend: str = "mjx", resume: bool = False,
              force: bool = False, limit: int | None = None, chunk_size: int | None = None,
              progress: Callable[[int], None] | None = None,
              episodes: Iterable[Episode] | None = None) -> dict:
    """Run (or resume) a validated study into out_dir; returns a summary dict."""
    from sweep.study import episodes as study_episodes

    eps = list(episodes if episodes is not None else study_episodes(study))
    if limit is not None:
        eps = eps[:limit]
    size = chunk_size or default_chunk_size(backend)
    store = open_store(out_dir, study, backend, device_name(backend), size, resume, force)
    chunks = plan_chunks(eps, size)
    mjx_runner = MjxRunner() if backend == "mjx" else None
    pad = size + (-size) % max(1, jax.local_device_count()) if backend == "mjx" else 0
    start = time.perf_counter()
    ran = 0
    for chunk in chunks:
        if chunk.chunk_id in store.done:
            if progress:
                progress(len(chunk.episodes))
            continue
        group = build_chunk(study, chunk, pad_to=pad)
        if backend == "mujoco":
            from sweep.native_batch import run_group
            metrics = run_group(group)
        else:
            metrics = mjx_runner(group, (chunk.group, pad))
        store.write_chunk(chunk.chunk_id, rows(chunk, metrics))
        ran += len(chunk.episodes)
        if progress:
            progress(len(chunk.episodes))
    results = store.results()
    return {"episodes": len(results), "ran": ran, "wall_s": time.perf_counter() - start,
            "outcomes": results["outcome"].value_counts().to_dict() if len(results) else {},
            "device": device_name(backend), "out": str(out_dir)}
