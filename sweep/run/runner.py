"""Run a study: episodes -> chunks -> backend -> per-episode rows -> Parquet (resumable).

Data flows one way: a validated Study is expanded into episodes, episodes are planned into
chunks of one topology group, each chunk is built (compiled models, stacked params), run
on a backend, summarised into rows and stored; finished chunks are skipped on resume.
"""
from __future__ import annotations

import collections
import dataclasses
import functools
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Iterable, Iterator

import jax
import numpy as np
import pandas as pd

from sweep.run.assemble import build_chunk
from sweep.run.storage import Chunk, open_store, plan_chunks
from sweep.sim.build import Group
from sweep.sim.controllers.shift import predicted_feasible
from sweep.sim.metrics import Metrics, summary
from sweep.sim.reasons import reasons
from sweep.study.instances import Episode, terrain_values
from sweep.study.load import Study

BACKENDS = ("mjx", "mujoco", "warp")
GPU_BACKENDS = ("mjx", "warp")  # JAX programs: padded to the device count, sharded


def rows(chunk: Chunk, metrics: Metrics) -> pd.DataFrame:
    """One row per episode: ids, every design/terrain/controller value (sequences as list
    columns), randomisation, outcome, why it ended, metrics."""
    n = len(chunk.episodes)
    out = {k: v[:n] for k, v in summary(metrics).items()}
    out["reason"] = reasons(metrics, chunk.episodes[0].instance.design.n_modules)[:n]
    table = collections.defaultdict(list)
    for ep in chunk.episodes:
        inst = ep.instance
        table["episode_id"].append(ep.episode_id)
        table["instance_id"].append(ep.instance_id)
        table["trial"].append(ep.trial)
        table["group"].append(ep.group)
        for prefix, values in (("design", dataclasses.asdict(inst.design)),
                               ("terrain", terrain_values(inst.terrain)),
                               ("controller", inst.controller)):
            for k, v in values.items():
                table[f"{prefix}.{k}"].append(list(v) if isinstance(v, (list, tuple)) else v)
        table["predicted_feasible"].append(_predicted(ep))
        table["friction_scale"].append(ep.friction_scale)
        table["sensor_noise"].append(ep.sensor_noise)
        table["start_yaw"].append(ep.start_yaw)
    return pd.DataFrame({**table, **out})


def _predicted(ep: Episode) -> object:
    """Eq. (11) feasibility for staircases (None for other terrains)."""
    if ep.instance.terrain.family != "stairs":
        return None
    return predicted_feasible(ep.instance.design, ep.instance.terrain)


class LaneCount:
    """Counts the lane-ticks a JAX runner's queue ran (`lanes` set): `decided` ones
    advanced a running episode, `lane_ticks` is lanes x loop iterations, summed over
    calls and devices."""

    def __init__(self, lanes: int | None) -> None:
        if lanes is not None and lanes < 1:
            raise ValueError(f"lanes must be >= 1, got {lanes}")
        self.lanes, self.decided, self.lane_ticks = lanes, 0, 0

    def metrics(self, out) -> Metrics:
        """A rollout's output as host Metrics; with lanes it is (Metrics, Occupancy), whose
        counts are added here."""
        out = jax.tree.map(np.asarray, out)
        if self.lanes is None:
            return out
        metrics, occ = out
        self.decided += int(np.sum(occ.decided))
        self.lane_ticks += int(np.sum(occ.lane_ticks))
        return metrics


class MjxRunner(LaneCount):
    """Compiles one program per (group, chunk shape) and reuses it across chunks; with
    `lanes`, each device runs its share of a chunk on that many lanes, each taking the
    next pending episode when its own ends (sweep.sim.backends.queue)."""

    def __init__(self, lanes: int | None = None) -> None:
        super().__init__(lanes)
        self._cache: dict[tuple, Callable] = {}

    def __call__(self, group: Group, key: tuple) -> Metrics:
        from sweep.sim.model_stack import stack_models
        from sweep.sim.backends.mjx import sharded_queue, sharded_rollout

        model, axes = stack_models([s.model for s in group.scenes])
        axes_key = tuple(a is None for a in jax.tree_util.tree_leaves(axes, is_leaf=lambda x: x is None))
        cache_key = key + (axes_key,)
        if cache_key not in self._cache:
            self._cache[cache_key] = sharded_rollout(group.program, group.substeps, axes) \
                if self.lanes is None else \
                sharded_queue(group.program, group.substeps, axes, self.lanes)
        return self.metrics(self._cache[cache_key](model, group.params))


class WarpRunner(LaneCount):
    """Compiles one MuJoCo Warp program per (group, chunk shape, buffer sizes) and reuses
    it. A chunk whose contacts or constraint rows overflow the buffers is run again with
    both doubled (never with contacts dropped), up to `GROWTHS` times, then it fails.
    `lanes` as for MjxRunner (worlds per device)."""

    GROWTHS = 3

    def __init__(self, nconmax: int | None = None, njmax: int | None = None,
                 lanes: int | None = None) -> None:
        super().__init__(lanes)
        self._cache: dict[tuple, Callable] = {}
        self.sizes = (nconmax, njmax)  # per world; None: warp_stack's from the scene

    def __call__(self, group: Group, key: tuple) -> Metrics:
        from sweep.sim.backends.warp import CapacityError, sharded_rollout
        from sweep.sim.warp_stack import stack_models

        models = [s.model for s in group.scenes]
        model, init, layout = stack_models(models, *self.sizes)
        for growth in range(self.GROWTHS + 1):
            cache_key = key + (layout.key(),)
            if cache_key not in self._cache:
                self._cache[cache_key] = sharded_rollout(group.program, group.substeps, layout,
                                                         lanes=self.lanes)
            try:
                out = self._cache[cache_key](model, init, group.params)
            except CapacityError:
                if growth == self.GROWTHS:
                    raise
                model, init, layout = stack_models(models, 2 * layout.nconmax, 2 * layout.njmax)
                continue
            return self.metrics(out)


# MJX's JAX collision has no box-cylinder pair, so on MJX the wheels can only be spheres
MJX_WHEEL_CONTACT = "sphere"


def check_backend(physics, backend: str) -> None:
    """Refuse, before any compile, physics that `backend` cannot simulate."""
    if backend == "mjx" and physics.wheel_contact != MJX_WHEEL_CONTACT:
        raise ValueError(
            f"[physics] wheel_contact = {physics.wheel_contact!r}: MJX's JAX collision has no "
            f"box-cylinder pair; run --backend mujoco or warp, or set "
            f"wheel_contact = \"{MJX_WHEEL_CONTACT}\"")


def machine_backend() -> tuple[str, str]:
    """(the backend for this machine, why): MuJoCo Warp where JAX sees an accelerator (MJX's
    JAX collision has no box-cylinder pair for the disc wheels), native MuJoCo on every core
    otherwise (the JAX backends on a CPU are many times slower than native)."""
    import os

    if jax.default_backend() != "cpu":
        return "warp", f"JAX sees {jax.devices()[0].device_kind}"
    return "mujoco", f"no accelerator: native MuJoCo on {os.cpu_count()} cores"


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


def padded(size: int, backend: str) -> int:
    """The batch a chunk of `size` runs as: on the JAX backends (mjx, warp) a multiple of
    the device count (the sharding splits it evenly; extra rows repeat the last episode),
    on mujoco unpadded (0)."""
    return size + (-size) % max(1, jax.local_device_count()) if backend in GPU_BACKENDS else 0


def out_of_memory(e: BaseException) -> bool:
    """An allocation failure on the device (XLA's RESOURCE_EXHAUSTED) or on the host."""
    return isinstance(e, MemoryError) or (isinstance(e, jax.errors.JaxRuntimeError)
                                          and "RESOURCE_EXHAUSTED" in str(e))


class ChunkRunner:
    """Builds and runs chunks on one backend. A chunk that does not fit the device is run
    as halves (recursively, down to one episode), and the size that fitted is remembered
    for the chunks after it; the chunk ids (and so the stored rows) do not change."""

    def __init__(self, study: Study, backend: str, pad: int,
                 log: Callable[[str], None] | None = None, nthread: int = 0,
                 lanes: int | None = None) -> None:
        self.study, self.backend, self.pad, self.nthread = study, backend, pad, nthread
        self.log = log or (lambda msg: print(msg, file=sys.stderr))
        self.fits: int | None = None  # the largest piece known to fit, once one did not
        if lanes is not None and backend not in GPU_BACKENDS:
            raise ValueError(f"lanes is an option of the {'/'.join(GPU_BACKENDS)} backends "
                             f"(native MuJoCo steps only running episodes)")
        check_backend(study.physics, backend)
        self._jax = MjxRunner(lanes) if backend == "mjx" else \
            WarpRunner(lanes=lanes) if backend == "warp" else None

    @property
    def lanes(self) -> LaneCount | None:
        """The lane-tick counts of a JAX runner with lanes, else None."""
        return self._jax if self._jax is not None and self._jax.lanes is not None else None

    def _run(self, chunk: Chunk, pad: int, group: Group | None = None) -> Metrics:
        if group is None:
            group = build_chunk(self.study, chunk, pad_to=pad)
        if self.backend == "mujoco":
            from sweep.sim.backends.native import run_group
            return run_group(group, nthread=self.nthread)
        return self._jax(group, (chunk.group, pad))

    def __call__(self, chunk: Chunk, built: Group | None = None) -> Metrics:
        """Run a chunk; `built` is the chunk already built at this runner's pad (it is used
        only while no smaller piece size is known)."""
        n = len(chunk.episodes)
        if self.fits is None or n <= self.fits:
            try:
                if self.fits is None:
                    return self._run(chunk, self.pad, built)
                return self._run(chunk, padded(self.fits, self.backend))
            except Exception as e:  # noqa: BLE001 - only allocation failures are handled
                if not out_of_memory(e) or n == 1:
                    raise
                self.fits = (n + 1) // 2
                self.log(f"chunk {chunk.chunk_id}: {n} episodes do not fit the device "
                         f"({type(e).__name__}); running it in pieces of {self.fits}")
        pieces = [dataclasses.replace(chunk, episodes=chunk.episodes[i:i + self.fits])
                  for i in range(0, n, self.fits)]
        parts = [(self(p), len(p.episodes)) for p in pieces]
        return jax.tree.map(lambda *xs: np.concatenate([np.asarray(x)[:k] for x, (_, k)
                                                        in zip(xs, parts)]),
                            *[m for m, _ in parts])


Execute = Callable[..., Iterator[tuple[Chunk, pd.DataFrame]]]


def execute_local(study: Study, chunks: list[Chunk], backend: str, pad: int,
                  log: Callable[[str], None] | None = None,
                  lanes: int | None = None) -> Iterator[tuple[Chunk, pd.DataFrame]]:
    """Run chunks one after the other in this process, yielding each one's rows. On the
    native backend the next chunk is built on a second thread while this one steps
    (mujoco.batch steps without the GIL, so the build hides behind the physics).
    `lanes`: see ChunkRunner."""
    runner = ChunkRunner(study, backend, pad, log, lanes=lanes)
    if backend != "mujoco" or len(chunks) < 2:
        for chunk in chunks:
            yield chunk, rows(chunk, runner(chunk))
        return
    with ThreadPoolExecutor(max_workers=1) as pool:
        following = pool.submit(build_chunk, study, chunks[0], pad)
        for i, chunk in enumerate(chunks):
            try:
                built = following.result() if following else None
            except Exception as e:  # noqa: BLE001 - the runner rebuilds it, in pieces if need be
                if not out_of_memory(e):
                    raise
                built = None
            # Once a chunk had to be split, whole chunks are no longer built ahead.
            following = pool.submit(build_chunk, study, chunks[i + 1], pad) \
                if i + 1 < len(chunks) and runner.fits is None else None
            metrics = runner(chunk, built)
            del built  # one built chunk alive at a time, besides the one being built
            yield chunk, rows(chunk, metrics)


def _first(whole: list[Chunk], eps: list[Episode]) -> list[Chunk]:
    """The whole plan's chunks cut to `eps` (a prefix of the episodes): the same chunks, ids
    and order as planning the prefix alone, since each group keeps its episode order."""
    keep = {ep.episode_id for ep in eps}
    cut = [dataclasses.replace(c, episodes=tuple(e for e in c.episodes if e.episode_id in keep))
           for c in whole]
    return [c for c in cut if c.episodes]


def _warn(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def run_study(study: Study, out_dir: str, backend: str = "mjx", resume: bool = False,
              force: bool = False, limit: int | None = None, chunk_size: int | None = None,
              progress: Callable[[int], None] | None = None,
              episodes: Iterable[Episode] | None = None,
              log: Callable[[str], None] | None = None,
              execute: Execute | None = None, device: str | None = None,
              lanes: int | None = None) -> dict:
    """Run (or resume) a validated study into out_dir; returns a summary dict.

    `execute(study, chunks, backend, pad)` runs the chunks still to do and yields
    (chunk, rows) in any order (default: here, in order; sweep.run.cluster: on Ray); the
    rows are stored here as they arrive, so every executor resumes the same way.
    `lanes` (mjx, warp; local runs): lanes per device that work through each chunk as a
    queue, the same metrics to float rounding (sweep.sim.backends.queue)."""
    from sweep.study.load import episodes as study_episodes

    if lanes is not None and execute is not None:
        raise ValueError("lanes is an option of local runs only")

    eps = list(episodes if episodes is not None else study_episodes(study))
    size = chunk_size or default_chunk_size(backend)
    device = device or device_name(backend)
    whole = plan_chunks(eps, size)
    chunks = whole if limit is None else _first(whole, eps[:limit])
    store = open_store(out_dir, study, backend, device, size, resume, force, plan=chunks)
    if store.code_changed:
        stored, now = store.code_changed
        (log or _warn)(f"warning: {out_dir} was stored by other code (fingerprint "
                       f"{stored or 'not recorded'}, now "
                       f"{now}: controller_jax, models or sweep/sim changed); its chunks and "
                       f"the new ones may disagree; --force reruns all of it")
    store.check_plan(whole)
    pad = padded(size, backend)
    short = {c.chunk_id for c in chunks if c.chunk_id in store.done and store.short(c)}
    todo = [c for c in chunks if c.chunk_id not in store.done or c.chunk_id in short]
    if progress:
        progress(sum(len(c.episodes) for c in chunks) - sum(len(c.episodes) for c in todo))
    start = time.perf_counter()
    ran = 0
    if todo:
        stream = (execute or functools.partial(execute_local, lanes=lanes))(
            study, todo, backend, pad, log=log)
        for chunk, frame in stream:
            store.write_chunk(chunk.chunk_id, frame, replace=chunk.chunk_id in short)
            ran += len(chunk.episodes)
            if progress:
                progress(len(chunk.episodes))
    results = store.results()
    return {"episodes": len(results), "ran": ran, "wall_s": time.perf_counter() - start,
            "outcomes": results["outcome"].value_counts().to_dict() if len(results) else {},
            "device": device, "out": str(out_dir)}
