"""Run a study's chunks as Ray tasks: the same rows as a local run, from many machines.

The driver (`sweep run --cluster ray`) validates the study, opens the output folder and
plans the chunks exactly as a local run does; only the execution moves: each chunk still
to do becomes one Ray task that builds, simulates and summarises it and returns its rows.
The driver stores the rows as tasks finish, so the Parquet dataset and manifest are those
of a local run, and resuming after the driver dies skips the stored chunks as usual.

A task whose worker dies (killed, out of host memory, node lost) is retried by Ray
(`max_retries`); a chunk is stored once, when its first successful result arrives, and a
retried chunk recomputes the same rows because every episode carries its own seed.
Application errors (a bad model, a bug) are not retried: they end the sweep loudly.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable, Iterator

import pandas as pd

from sweep.run.storage import Chunk

MAX_RETRIES = 3


@dataclasses.dataclass(frozen=True)
class Cluster:
    """What the tasks ask of the cluster."""

    address: str | None = None  # None: RAY_ADDRESS if set, else start a local Ray instance
    gpus_per_task: float | None = None  # None: 1 if the cluster has GPUs, else 0
    cpus_per_task: float = 1.0
    max_retries: int = MAX_RETRIES


def connect(cluster: Cluster) -> dict[str, float]:
    """ray.init (once) and the cluster's total resources. Ray starts before JAX is used."""
    import ray

    if not ray.is_initialized():
        ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False,
                 configure_logging=False)
    return dict(ray.cluster_resources())


def resolve(cluster: Cluster, backend: str | None) -> tuple[Cluster, str, str]:
    """(cluster with gpus_per_task decided, backend, device description)."""
    resources = connect(cluster)
    gpus = resources.get("GPU", 0.0)
    per_task = cluster.gpus_per_task if cluster.gpus_per_task is not None else (1.0 if gpus else 0.0)
    if per_task > gpus:
        raise ValueError(f"--gpus-per-task {per_task:g}: the cluster has {gpus:g} GPUs")
    backend = backend or ("warp" if per_task else "mujoco")
    device = (f"ray: {resources.get('CPU', 0):g} CPUs, {gpus:g} GPUs, "
              f"{per_task:g} GPU / {cluster.cpus_per_task:g} CPU per task")
    return dataclasses.replace(cluster, gpus_per_task=per_task), backend, device


_RUNNERS: dict[tuple, Any] = {}  # per worker process: compiled programs outlive one task


def _run_chunk(study: Any, chunk: Chunk, backend: str, pad: int, nthread: int) -> pd.DataFrame:
    from sweep.run.runner import ChunkRunner, rows

    key = (study.study_hash, backend, pad, nthread)
    if key not in _RUNNERS:
        _RUNNERS[key] = ChunkRunner(study, backend, pad, nthread=nthread)
    return rows(chunk, _RUNNERS[key](chunk))


def executor(cluster: Cluster) -> Callable[..., Iterator[tuple[Chunk, pd.DataFrame]]]:
    """An `execute` for sweep.runner.run_study that runs every chunk as a Ray task."""
    import ray

    def execute(study: Any, chunks: list[Chunk], backend: str, pad: int,
                log: Callable[[str], None] | None = None) -> Iterator[tuple[Chunk, pd.DataFrame]]:
        gpus = cluster.gpus_per_task or 0.0
        env = {"XLA_PYTHON_CLIENT_PREALLOCATE": "false"}  # several workers may share a GPU
        if not gpus:
            env["JAX_PLATFORMS"] = "cpu"  # a CPU task must not grab a GPU it did not reserve
        task = ray.remote(_run_chunk).options(
            num_cpus=cluster.cpus_per_task, num_gpus=gpus, max_retries=cluster.max_retries,
            retry_exceptions=False, runtime_env={"env_vars": env})
        study_ref = ray.put(study)
        nthread = max(1, int(cluster.cpus_per_task))
        pending = {task.remote(study_ref, c, backend, pad, nthread): c for c in chunks}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    yield pending.pop(ref), ray.get(ref)
        finally:
            for ref in pending:  # the driver is stopping: do not leave work behind
                ray.cancel(ref, force=True)

    return execute
