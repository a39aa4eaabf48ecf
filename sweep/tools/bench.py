"""`sweep bench`: episodes/s of the MJX backend at several batch sizes against native
MuJoCo on every host core, for the same episodes, in one table.

The benchmark study's episodes are replicated to each batch size (trial seeds differ, so
sensor noise, when enabled, differs). Every episode runs its full duration: the bench
episodes do not end early, so the work per episode is fixed. Printed columns:
episodes/s, physics steps/s, compile time, peak device memory per episode, the
controller's share of a control tick, and the outcome agreement with native MuJoCo; the
JSON lines (--json) add the host-side model build time (build_s). Each MJX batch runs
twice, a warm-up call and the timed one (results/bench/NOTES.md says why).

With --mix N it runs instead a seeded mix of N real sweep episodes from every metric of
studies/design_space.toml on each of --backends (sweep.tools.bench_mix says what it
measures), one row per backend.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import jax
import numpy as np

from sweep.run.assemble import episode_spec, on_host
from sweep.sim.build import build_group
from sweep.study.load import episodes, load_study
from sweep.tools.bench_mix import mjx_study


def _group(study, n: int):
    """n copies of the study's episodes (seeds 0..n-1), built as the runner builds a chunk:
    with JAX on the CPU (assemble.on_host)."""
    base = episodes(study)
    with on_host():
        specs = []
        for k in range(n):
            spec, controller = episode_spec(study, base[k % len(base)])
            specs.append(dataclasses.replace(spec, seed=k))
        return build_group(specs, controller, study.duration, study.control_dt)


def bench_native(study, n: int, threads: int) -> dict:
    from sweep.sim.backends.native import run_group

    group = _group(study, n)
    # Compile the jitted controller tick first (one tick), so the timed run is the run alone.
    run_group(dataclasses.replace(group, program=dataclasses.replace(group.program, n_ticks=1)),
              nthread=threads)
    start = time.perf_counter()
    metrics = run_group(group, nthread=threads)
    wall = time.perf_counter() - start
    steps = n * group.program.n_ticks * group.substeps
    return {"backend": "mujoco", "batch": n, "threads": threads, "wall_s": wall,
            "episodes_per_s": n / wall, "steps_per_s": steps / wall,
            "outcome": np.asarray(metrics.outcome).tolist()}


def bench_mjx(study, n: int) -> dict:
    from mujoco import mjx

    from sweep.sim.episode import batched
    from sweep.sim.model_stack import stack_models
    from sweep.sim.backends.mjx import batch_rollout, readout, shard

    start = time.perf_counter()
    group = _group(study, n)
    model, axes = stack_models([s.model for s in group.scenes])
    model, params = shard(model, axes, group.params)
    build_s = time.perf_counter() - start  # host: build (a compile a scene), stack, place
    print(f"mjx {n}: models built and placed in {build_s:.1f} s", file=sys.stderr, flush=True)
    start = time.perf_counter()  # compile ahead of time, so the timed run is the run alone
    run = batch_rollout(group.program, group.substeps, axes).lower(model, params).compile()
    compile_s = time.perf_counter() - start
    print(f"mjx {n}: compiled in {compile_s:.1f} s", file=sys.stderr, flush=True)
    # The first call carries a large fixed cost on GPU (NOTES.md); time a second,
    # identical call, as bench_physics does.
    jax.block_until_ready(run(model, params))
    start = time.perf_counter()
    metrics = jax.block_until_ready(run(model, params))
    wall = time.perf_counter() - start
    steps = n * group.program.n_ticks * group.substeps
    stats = jax.local_devices()[0].memory_stats() or {}
    # The controller + metrics share of a tick: the same vmapped tick alone, on real readouts.
    data = jax.jit(jax.vmap(lambda m: mjx.forward(m, mjx.make_data(m)), in_axes=(axes,),
                            axis_size=n))(model)
    r = jax.vmap(readout)(data)
    begin_fn, tick_fn = batched(group.program)
    carry = begin_fn(params, r)
    jax.block_until_ready(tick_fn(params, carry, r, False))
    t0 = time.perf_counter()
    for _ in range(20):
        out = tick_fn(params, carry, r, False)
    jax.block_until_ready(out)
    tick_s = (time.perf_counter() - t0) / 20
    return {"backend": "mjx", "batch": n, "wall_s": wall, "build_s": build_s, "compile_s": compile_s,
            "episodes_per_s": n / wall, "steps_per_s": steps / wall,
            "peak_bytes_per_episode": stats.get("peak_bytes_in_use", 0) / n,
            "controller_share": tick_s / (wall / group.program.n_ticks),
            "outcome": np.asarray(metrics.outcome).tolist(), "device": jax.devices()[0].device_kind}


def bench_physics(study, n: int, steps: int = 200, settle: int = 0) -> dict:
    """Physics alone: `steps` vmapped mjx.step calls in a fori_loop, compile timed apart.
    With `settle`, they start after that many steps (zero controls) from the episode's
    initial state, so the robot rests on the terrain and its contacts are in the solve:
    from the initial state none is active and the solver does no iteration (NOTES.md)."""
    from mujoco import mjx

    from sweep.sim.model_stack import stack_models

    group = _group(study, n)
    model, axes = stack_models([s.model for s in group.scenes])

    def start(m):
        d = mjx.forward(m, mjx.make_data(m))
        return jax.lax.fori_loop(0, settle, lambda _, x: mjx.step(m, x), d)

    def run(m, d):
        d = jax.lax.fori_loop(0, steps, lambda _, x: mjx.step(m, x), d)
        return d.qpos, d._impl.solver_niter

    d0 = jax.block_until_ready(jax.jit(jax.vmap(start, in_axes=(axes,), axis_size=n))(model))
    fn = jax.jit(jax.vmap(run, in_axes=(axes, 0), axis_size=n))
    start_s = time.perf_counter()
    compiled = fn.lower(model, d0).compile()
    compile_s = time.perf_counter() - start_s
    jax.block_until_ready(compiled(model, d0))
    start_s = time.perf_counter()
    _, niter = jax.block_until_ready(compiled(model, d0))
    wall = time.perf_counter() - start_s
    niter = np.asarray(niter)  # of the last step, per episode
    ncon = mjx.make_data(mjx.put_model(group.scenes[0].model))._impl.contact.dist.shape[0]
    return {"backend": "mjx-physics", "batch": n, "steps": steps, "settle": settle,
            "compile_s": compile_s, "wall_s": wall, "steps_per_s": n * steps / wall,
            "step_ms": 1e3 * wall / steps, "contacts": ncon,
            "solver_niter_mean": float(niter.mean()), "solver_niter_max": int(niter.max()),
            "episodes_per_s": float("nan"), "outcome": []}


def table(rows: list[dict]) -> str:
    native = [r for r in rows if r["backend"] == "mujoco"]
    base = native[0]["episodes_per_s"] if native else float("nan")
    ref = native[0]["outcome"] if native else None
    head = (f"{'backend':8} {'batch':>6} {'ep/s':>9} {'steps/s':>11} {'compile s':>9} "
            f"{'MB/ep':>7} {'ctrl %':>6} {'x native':>8} {'agree %':>7}")
    lines = [head, "-" * len(head)]
    for r in rows:
        if r["backend"] == "mjx-physics":
            lines.append(f"{r['backend']:8} {r['batch']:>6} {'':>9} {r['steps_per_s']:>11.0f} "
                         f"{r['compile_s']:>9.1f}   ({r['step_ms']:.2f} ms a step, "
                         f"{r['contacts']} contact slots, {r['settle']} steps settled, "
                         f"solver iterations {r['solver_niter_mean']:.1f} mean, "
                         f"{r['solver_niter_max']} max)")
            continue
        agree = "" if ref is None else \
            f"{100 * np.mean(np.array(r['outcome'][:len(ref)]) == np.array(ref[:len(r['outcome'])])):.0f}"
        lines.append(
            f"{r['backend']:8} {r['batch']:>6} {r['episodes_per_s']:>9.2f} {r['steps_per_s']:>11.0f} "
            f"{r.get('compile_s', float('nan')):>9.1f} "
            f"{r.get('peak_bytes_per_episode', float('nan')) / 1e6:>7.2f} "
            f"{100 * r.get('controller_share', float('nan')):>6.1f} "
            f"{r['episodes_per_s'] / base:>8.1f} {agree:>7}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="sweep bench", description=__doc__)
    p.add_argument("study", nargs="?", default="studies/bench.toml")
    p.add_argument("--mjx-batches", default="1024,4096,16384",
                   help="MJX batch sizes; each runs twice (warm-up, then timed)")
    p.add_argument("--native-batch", type=int, default=64)
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--json", nargs="?", const="",
                   help="append each row as a JSON line to this file (no PATH: "
                        "results/bench/mix.jsonl with --mix, else results/bench/bench.jsonl)")
    p.add_argument("--physics-batches", default="", help="time bare mjx.step at these batches")
    p.add_argument("--physics-steps", type=int, default=200, help="steps of the bare-step timing")
    p.add_argument("--physics-settle", type=int, default=0,
                   help="untimed steps before the bare-step timing (contacts then active)")
    p.add_argument("--duration", type=float,
                   help="override the study's episode duration [s] (--mix: cap every episode)")
    p.add_argument("--iterations", type=int, help="override the solver (and line search) iterations")
    mix = p.add_argument_group("the mix (--mix)")
    mix.add_argument("--mix", type=int, metavar="N",
                     help="bench N episodes drawn from every design-space metric instead")
    mix.add_argument("--backends", default="mujoco,mjx,warp",
                     help="backends the mix runs on (mujoco runs first, on --threads cores)")
    mix.add_argument("--chunk-size", type=int, help="episodes per chunk (default: by backend)")
    mix.add_argument("--seed", type=int, default=0, help="the mix's draw")
    mix.add_argument("--mix-file", help="envelope file to draw from (default: "
                     "studies/design_space.toml)")
    mix.add_argument("--only", help="comma-separated metrics: just their share of the mix")
    mix.add_argument("--lanes", type=int, metavar="B",
                     help="the JAX backends run each chunk on B lanes per device that take "
                          "the next episode as theirs end (default: one lane per episode)")
    args = p.parse_args(argv)
    if args.mix is not None:
        return _mix(args)
    if args.json == "":
        args.json = os.path.join("results", "bench", "bench.jsonl")
    study = load_study(args.study)
    if args.duration:
        study = dataclasses.replace(study, duration=args.duration)
    if args.iterations:
        study = dataclasses.replace(study, physics=dataclasses.replace(
            study.physics, iterations=args.iterations, ls_iterations=args.iterations))
    rows = []

    def emit(row):
        rows.append(row)
        print(json.dumps({k: v for k, v in row.items() if k != "outcome"}), file=sys.stderr)
        if args.json:
            with open(args.json, "a") as f:
                f.write(json.dumps(row) + "\n")

    on_mjx = mjx_study(study)  # MJX's JAX collision has no box-cylinder pair
    for n in [int(x) for x in args.physics_batches.split(",") if x and int(x) > 0]:
        emit(bench_physics(on_mjx, n, args.physics_steps, args.physics_settle))
    if args.native_batch:
        emit(bench_native(study, args.native_batch, args.threads))
    for n in [int(x) for x in args.mjx_batches.split(",") if x and int(x) > 0]:
        emit(bench_mjx(on_mjx, n))
    print(table(rows))
    return 0


def _mix(args: argparse.Namespace) -> int:
    from sweep.run.runner import BACKENDS
    from sweep.tools.bench_mix import DESIGN_SPACE, bench_mix, mix, table as mix_table

    backends = [b for b in args.backends.split(",") if b]
    unknown = set(backends) - set(BACKENDS)
    if unknown or not backends or args.mix < 1:
        print(f"error: --mix needs N >= 1 and --backends from {','.join(BACKENDS)}",
              file=sys.stderr)
        return 2
    if args.iterations:
        print("error: --iterations is not an option of --mix", file=sys.stderr)
        return 2
    if args.lanes is not None and args.lanes < 1:
        print("error: --lanes needs B >= 1", file=sys.stderr)
        return 2
    json_path = os.path.join("results", "bench", "mix.jsonl") if args.json == "" else args.json
    source, only = args.mix_file or DESIGN_SPACE, args.only.split(",") if args.only else None
    try:  # the draw alone first (its studies are cached for the run)
        mix(args.mix, args.seed, source, args.duration, only)
    except ValueError as e:  # more episodes than a metric has, or an unknown metric
        print(f"error: {e}", file=sys.stderr)
        return 2
    rows = bench_mix(backends, args.mix, args.chunk_size, args.seed, json_path, source,
                     args.duration, args.threads, only, args.lanes)
    print(mix_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
