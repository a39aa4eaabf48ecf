"""What an envelope file costs before it runs, and how far a sweep of it has come.

Read-only: it counts the coarse and refine episodes the passes of sweep.analysis.envelope plan,
and the episodes stored under an output folder; nothing is run or created.
"""
from __future__ import annotations

import os

import pandas as pd

from sweep.analysis.envelope import (Incomplete, Metric, grid, load_envelopes, metric_passes,
                            metric_study, stored_ids, stored_only)


def plan(path: str, only: list[str] | None = None, out_dir: str | None = None,
         metrics: list[Metric] | None = None) -> pd.DataFrame:
    """What running an envelope file costs, before running it: per metric, the designs,
    the coarse pass's episodes and the most the refine passes can add (one bracket per
    design and level, the optimistic boundary only), and the simulated time that is
    at most [s] (episodes end early on success or failure). With `out_dir`, also how far
    a sweep into it has come: the coarse episodes stored, the refine episodes stored,
    and whether every pass is in (read from the folders; nothing is run or created).
    `metrics`: the file's, when the caller has loaded it already."""
    from sweep.study.load import episodes

    rows = []
    for m in metrics if metrics is not None else load_envelopes(path)[1]:
        if only and m.name not in only:
            continue
        values = m.coarse
        study = metric_study(m, values, path)
        planned = episodes(study)
        coarse = len(planned)
        trials = study.trials
        designs = coarse // (trials * (len(values) if values else 1))
        refine, prev = 0, m.step
        if m.kind in ("max", "min") and m.resolution < m.step:
            for level in m.levels:  # _refine's grid over a bracket prev wide, less its
                ends = (0.0, prev)  # ends: the boundary and the far end were already run
                fresh = [v for v in grid(*ends, level) if min(abs(v - e) for e in ends) > 1e-9]
                refine += designs * trials * len(fresh)
                prev = level
        row = {"metric": m.name, "designs": designs, "trials": trials,
               "coarse_episodes": coarse, "refine_episodes_max": refine,
               "sim_s_max": (coarse + refine) * study.duration}
        if out_dir is not None:
            row.update(_progress(m, path, out_dir, {ep.episode_id for ep in planned}))
        rows.append(row)
    return pd.DataFrame(rows)


def _progress(metric: Metric, path: str, out_dir: str, coarse_ids: set[str]) -> dict:
    """Stored episodes of one metric under out_dir: its coarse pass's (only those this
    file plans) and its refine passes', and whether the metric is complete."""
    base = os.path.join(out_dir, metric.name)
    ids = {f: stored_ids(os.path.join(base, f))
           for f in (sorted(os.listdir(base)) if os.path.isdir(base) else [])}
    stored_coarse = len(ids.pop("coarse", set()) & coarse_ids)
    complete = False
    if stored_coarse == len(coarse_ids):
        try:
            metric_passes(metric, path, out_dir, stored_only)
            complete = True
        except Incomplete:
            pass
    return {"stored_coarse": stored_coarse,
            "stored_refine": sum(len(v) for v in ids.values()), "complete": complete}
