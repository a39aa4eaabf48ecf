"""`sweep bench --mix N`: every backend on a fixed, seeded mix of real sweep episodes.

The mix is drawn from the coarse pass of each metric of an envelope file (by default
studies/design_space.toml): the same share of N per metric, each share a random draw
(numpy default_rng, seeded by the seed and the metric's index, so one metric's draw does
not depend on the others) of that metric's (design, swept value) episodes. Episodes end
when their outcome is decided, as in a sweep, so the work per episode varies.

Per backend, every chunk is built (host, `build_s`) and then run through the sweep's own
ChunkRunner (`run_s`, compiles included; `compile_s` is the part of it spent in JAX
tracing, lowering and XLA compiles, and in Warp kernel module loads, per metric: each
design-space metric is one topology group). A JAX
backend runs a metric's chunks at one shape: its largest chunk, rounded up to the device
count (padded lanes repeat the last episode). Reported per backend:

- episodes/s: episodes / (run_s - compile_s);
- physics steps/s: the steps that decided outcomes (ticks until each episode's t_end, times
  substeps) per second of that time; lane steps/s: the steps the batch ran (lanes x the
  chunk's longest episode), what a JAX backend computes;
- occupancy: decided steps / lane steps. Native MuJoCo steps only running episodes, so its
  occupancy is 1 by construction, not measured. With `lanes` (B lanes per device that take
  the next episode of the chunk as theirs end, sweep.sim.backends.queue) the lane steps
  are the queue's own count: lanes x loop iterations;
- peak device memory per episode: jax's `peak_bytes_in_use` / the widest chunk (None where
  the device reports no memory stats, as on a CPU); it is the process's peak, so after an
  earlier JAX backend in the same process it includes that one's;
- outcome agreement with native (% of episodes with the same outcome) and the ratio of
  episodes/s to native: from the native row of this run, else from the latest native row
  of the same episodes in the JSON file (so backends may run as separate commands).
"""
from __future__ import annotations

import contextlib
import dataclasses
import datetime
import functools
import hashlib
import json
import os
import sys
import time
from pathlib import Path
from typing import Callable, Iterator

import jax
import numpy as np

from sweep.analysis.envelope import load_envelopes, metric_study
from sweep.run.assemble import build_chunk, on_host
from sweep.run.runner import (MJX_WHEEL_CONTACT, ChunkRunner, default_chunk_size, device_name,
                              padded)
from sweep.run.storage import Chunk, package_versions, plan_chunks
from sweep.sim.metrics import Outcome
from sweep.study.load import Study, episodes

DESIGN_SPACE = str(Path(__file__).resolve().parents[2] / "studies" / "design_space.toml")
# jax.monitoring events whose time spans are compile work (nested spans are merged)
COMPILE_EVENTS = ("/jax/core/compile/jaxpr_trace_duration",
                  "/jax/core/compile/jaxpr_to_mlir_module_duration",
                  "/jax/core/compile/backend_compile_duration")


@dataclasses.dataclass(frozen=True)
class Part:
    """One metric's share of the mix: its coarse study and the episodes drawn from it."""

    metric: str
    study: Study
    episodes: tuple

    @property
    def key(self) -> str:
        """What was simulated: the episode ids and the duration (a cap changes outcomes)."""
        text = json.dumps([self.study.duration] + [e.episode_id for e in self.episodes])
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=4)
def _coarse(path: str) -> tuple[tuple[str, Study, tuple], ...]:
    _, metrics = load_envelopes(path)
    out = []
    for m in metrics:
        study = metric_study(m, m.coarse, path)
        out.append((m.name, study, tuple(episodes(study))))
    return tuple(out)


def mix(n_episodes: int, seed: int = 0, path: str = DESIGN_SPACE,
        duration: float | None = None, only: list[str] | None = None) -> list[Part]:
    """The seeded mix: n_episodes split evenly over the file's metrics (the first ones get
    the remainder), each share drawn without replacement from that metric's coarse
    episodes and kept in study order. `duration` caps every episode [s]; `only` keeps
    those metrics (their draws are the same as in the whole mix)."""
    coarse = _coarse(str(path))
    if only is not None:
        unknown = set(only) - {name for name, _, _ in coarse}
        if unknown:
            raise ValueError(f"unknown metrics {sorted(unknown)}; the file has "
                             f"{[name for name, _, _ in coarse]}")
    k = len(coarse)
    parts = []
    for i, (name, study, eps) in enumerate(coarse):
        share = n_episodes // k + (i < n_episodes % k)
        if only is not None and name not in only or share == 0:
            continue  # a metric left out does not bound the mix
        if share > len(eps):
            raise ValueError(f"{name}: {share} episodes asked, its coarse pass has {len(eps)}")
        pick = np.sort(np.random.default_rng([seed, i]).choice(len(eps), share, replace=False))
        if duration is not None and duration < study.duration:
            study = dataclasses.replace(study, duration=duration)
        parts.append(Part(name, study, tuple(eps[j] for j in pick)))
    return parts


def chunked(parts: list[Part], chunk_size: int) -> list[tuple[Part, Chunk]]:
    """Every part's episodes as sweep chunks: by topology group, at most chunk_size each."""
    return [(p, c) for p in parts for c in plan_chunks(p.episodes, chunk_size)]


def covered(spans: list[tuple[float, float]], lo: float, hi: float) -> float:
    """Seconds of [lo, hi] inside at least one span (overlaps counted once)."""
    total, end = 0.0, lo
    for a, b in sorted(spans):
        a, b = max(a, end), min(b, hi)
        if b > a:
            total, end = total + b - a, b
    return total


@contextlib.contextmanager
def compile_clock() -> Iterator[list[tuple[float, float]]]:
    """Collects (start, end) time.time() spans of JAX compile work and Warp module loads."""
    spans: list[tuple[float, float]] = []

    def on_span(event: str, start: float, end: float, **_) -> None:
        if event in COMPILE_EVENTS:
            spans.append((start, end))

    jax.monitoring.register_event_time_span_listener(on_span)
    restore: Callable[[], None] = lambda: None  # noqa: E731
    if "warp" in sys.modules:
        try:
            from warp._src.context import Module
        except ImportError:
            pass
        else:
            load = Module.load

            def execs(module) -> dict:
                return {k: id(v) for k, v in getattr(module, "execs", {}).items()}

            def timed(self, *a, **k):  # counted when it made an executable: built or read
                t, before = time.time(), execs(self)
                try:
                    return load(self, *a, **k)
                finally:
                    if execs(self) != before:
                        spans.append((t, time.time()))
            Module.load = timed
            restore = lambda: setattr(Module, "load", load)  # noqa: E731
    try:
        yield spans
    finally:
        jax.monitoring.unregister_event_time_span_listener(on_span)
        restore()


def mjx_study(study):
    """`study` with the wheel contact MJX's JAX collision supports (`MJX_WHEEL_CONTACT`)."""
    return dataclasses.replace(study, physics=dataclasses.replace(
        study.physics, wheel_contact=MJX_WHEEL_CONTACT))


def run_backend(backend: str, parts: list[Part], chunk_size: int | None = None,
                threads: int | None = None, log: Callable[[str], None] | None = None,
                lanes: int | None = None) -> dict:
    """Every chunk of the mix on one backend; one row (outcomes by metric, in mix order).
    `lanes` applies to the JAX backends only."""
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    size = chunk_size or default_chunk_size(backend)
    threads = threads or os.cpu_count()
    if backend == "warp":
        import warp  # loaded now, so compile_clock times its module loads

        warp.config.quiet, warp.config.log_level = True, 30  # stacking loads kernels, a line each
    lanes = lanes if backend in ("mjx", "warp") else None
    if backend == "mjx":  # its JAX collision has no box-cylinder pair: the wheels as spheres
        parts = [dataclasses.replace(p, study=mjx_study(p.study)) for p in parts]
    plan = chunked(parts, size)
    by = {p.metric: dict(episodes=0, build_s=0.0, run_s=0.0, compile_s=0.0, steps=0,
                         lane_steps=0, chunk_run_s=[], outcome=[], key=p.key) for p in parts}
    runners, widest, split = {}, 0, None
    start = time.perf_counter()
    with compile_clock() as spans:
        for i, (part, chunk) in enumerate(plan):
            m = by[part.metric]
            if part.metric not in runners:
                longest = max(len(c.episodes) for p, c in plan if p is part)
                runners[part.metric] = ChunkRunner(part.study, backend, padded(longest, backend),
                                                   nthread=threads, lanes=lanes)
            runner = runners[part.metric]
            t0 = time.perf_counter()
            built = build_chunk(part.study, chunk, pad_to=runner.pad)
            counted = runner.lanes.lane_ticks if runner.lanes is not None else 0
            t1, w1 = time.perf_counter(), time.time()
            with on_host() if backend == "mujoco" else contextlib.nullcontext():
                metrics = runner(chunk, built)
            t2, w2 = time.perf_counter(), time.time()
            n, width = len(chunk.episodes), max(runner.pad, len(chunk.episodes))
            ticks = np.rint(np.asarray(metrics.t_end)[:width] / built.program.control_dt)
            steps = int(ticks[:n].sum()) * built.substeps
            compile_s = covered(spans, w1, w2)
            spans.clear()
            m["episodes"] += n
            m["build_s"] += t1 - t0
            m["run_s"] += t2 - t1
            m["compile_s"] += compile_s
            m["chunk_run_s"].append(t2 - t1 - compile_s)  # a first call's other costs show here
            m["steps"] += steps
            if runner.lanes is not None:  # the queue's count (the chunk's pieces too, if it was split)
                m["lane_steps"] += (runner.lanes.lane_ticks - counted) * built.substeps
            else:
                m["lane_steps"] += steps if backend == "mujoco" else \
                    width * int(ticks.max()) * built.substeps
            m["outcome"] += np.asarray(metrics.outcome)[:n].astype(int).tolist()
            widest, split = max(widest, width), runner.fits or split
            log(f"{backend}: chunk {i + 1}/{len(plan)} ({part.metric}, {n} episodes, "
                f"{width if lanes is None else f'{lanes} per device of {width}'} "
                f"lanes): build {t1 - t0:.1f} s, run {t2 - t1:.1f} s (compile {compile_s:.1f} s)")
            del built
    wall = time.perf_counter() - start
    stats = jax.local_devices()[0].memory_stats() if backend != "mujoco" else None
    peak = (stats or {}).get("peak_bytes_in_use")
    total = {k: sum(m[k] for m in by.values())
             for k in ("episodes", "build_s", "run_s", "compile_s", "steps", "lane_steps")}
    net = max(total["run_s"] - total["compile_s"], 1e-9)
    for m in by.values():
        m["episodes_per_s"] = m["episodes"] / max(m["run_s"] - m["compile_s"], 1e-9)
        m["occupancy"] = m["steps"] / max(m["lane_steps"], 1)
    return {
        "bench": "mix", "backend": backend, "device": device_name(backend),
        "wheel_contact": parts[0].study.physics.wheel_contact if parts else None,
        "threads": threads if backend == "mujoco" else None,
        "chunk_size": size, "chunks": len(plan), "widest_chunk": widest, "split_to": split,
        "lanes": lanes,
        **total, "wall_s": wall,
        "episodes_per_s": total["episodes"] / net, "steps_per_s": total["steps"] / net,
        "lane_steps_per_s": total["lane_steps"] / net,
        "occupancy": total["steps"] / max(total["lane_steps"], 1),
        "occupancy_measured": backend != "mujoco",
        "compile_s_per_group": {k: m["compile_s"] for k, m in by.items()},
        "peak_bytes_per_episode": None if peak is None else peak / max(widest, 1),
        "outcomes": _counts([o for m in by.values() for o in m["outcome"]]),
        "by_metric": by,
    }


def _counts(outcomes: list[int]) -> dict[str, int]:
    values, counts = np.unique(np.asarray(outcomes, int), return_counts=True)
    return {Outcome(int(v)).name.lower(): int(c) for v, c in zip(values, counts)}


def _reference(rows: list[dict], json_path: str | None) -> tuple[dict | None, str | None]:
    """The native row to compare with: this run's, else the file's latest one."""
    for r in rows:
        if r["backend"] == "mujoco":
            return r, "this run"
    if json_path and os.path.exists(json_path):
        keys = {m["key"] for r in rows for m in r["by_metric"].values()}
        found = None
        for line in Path(json_path).read_text().splitlines():
            r = json.loads(line) if line.strip() else {}
            if r.get("bench") == "mix" and r.get("backend") == "mujoco" and \
                    keys <= {m["key"] for m in r["by_metric"].values()}:
                found = r
        if found is not None:
            return found, json_path
    return None, None


def compare(rows: list[dict], json_path: str | None = None) -> None:
    """Fill each row's agreement with native (% same outcome) and ratio to native ep/s."""
    ref, source = _reference(rows, json_path)
    for r in rows:
        r["native_from"] = source
        r["agree_pct"] = r["x_native"] = None
        if ref is None:
            continue
        by_key = {m["key"]: m for m in ref["by_metric"].values()}
        same = total = 0
        for m in r["by_metric"].values():
            native = by_key[m["key"]]
            hits = np.asarray(m["outcome"]) == np.asarray(native["outcome"])
            m["agree_pct"] = 100.0 * float(hits.mean())
            same, total = same + int(hits.sum()), total + hits.size
        r["agree_pct"] = 100.0 * same / max(total, 1)
        native_s = sum(by_key[m["key"]]["run_s"] - by_key[m["key"]]["compile_s"]
                       for m in r["by_metric"].values())
        native_eps = sum(by_key[m["key"]]["episodes"] for m in r["by_metric"].values())
        r["x_native"] = r["episodes_per_s"] / (native_eps / max(native_s, 1e-9))


def bench_mix(backends: list[str], n_episodes: int, chunk_size: int | None = None,
              seed: int = 0, json_path: str | None = None, path: str = DESIGN_SPACE,
              duration: float | None = None, threads: int | None = None,
              only: list[str] | None = None, lanes: int | None = None) -> list[dict]:
    """Run the mix on each backend (native first, whatever the order given); one row per
    backend, appended as a JSON line to json_path when given. `lanes`: lanes per device
    of the JAX backends' queue (None: one lane per episode, as a sweep runs)."""
    parts = mix(n_episodes, seed, path, duration, only)
    info = {"file": os.path.relpath(path) if os.path.isabs(path) else path, "n": n_episodes,
            "seed": seed, "duration_cap": duration, "metrics": [p.metric for p in parts]}
    rows: list[dict] = []
    for b in sorted(backends, key=lambda b: b != "mujoco"):
        rows.append(run_backend(b, parts, chunk_size, threads, lanes=lanes))
        compare(rows, json_path)  # each line is written as soon as its backend is done
        stamp = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        rows[-1].update(mix=info, versions=package_versions(), time=stamp)
        if json_path:
            os.makedirs(os.path.dirname(json_path) or ".", exist_ok=True)
            with open(json_path, "a") as f:
                f.write(json.dumps(rows[-1]) + "\n")
    return rows


def _f(x, fmt: str, width: int) -> str:
    return f"{'-':>{width}}" if x is None else f"{x:>{width}{fmt}}"


def table(rows: list[dict]) -> str:
    """One aligned text line per backend."""
    head = (f"{'backend':8} {'device':28} {'eps':>6} {'ep/s':>9} {'steps/s':>10} "
            f"{'lane st/s':>10} {'occ %':>6} {'compile s/grp':>13} {'build s':>8} "
            f"{'MB/ep':>7} {'agree %':>7} {'x native':>8}")
    lines = [head, "-" * len(head)]
    for r in rows:
        groups = list(r["compile_s_per_group"].values())
        occ = _f(100 * r["occupancy"], ".1f", 5) + ("*" if not r["occupancy_measured"] else " ")
        mb = None if r["peak_bytes_per_episode"] is None else r["peak_bytes_per_episode"] / 1e6
        name = r["backend"] + (f"/{r['lanes']}" if r.get("lanes") else "")  # mjx/B: B lanes
        lines.append(
            f"{name:8} {r['device'][:28]:28} {r['episodes']:>6} "
            f"{r['episodes_per_s']:>9.2f} {r['steps_per_s']:>10.0f} "
            f"{r['lane_steps_per_s']:>10.0f} {occ} {_f(np.mean(groups), '.1f', 13)} "
            f"{r['build_s']:>8.1f} {_f(mb, '.2f', 7)} {_f(r['agree_pct'], '.1f', 7)} "
            f"{_f(r['x_native'], '.2f', 8)}")
    if any(not r["occupancy_measured"] for r in rows):
        lines.append("* by construction: native MuJoCo steps only running episodes")
    if any(r.get("lanes") for r in rows):
        lines.append("backend/B: B lanes per device, each taking the next episode as its own ends")
    return "\n".join(lines)
