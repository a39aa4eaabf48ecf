"""Success envelopes: for each design, the boundary of success on one terrain parameter.

An envelope file (TOML) lists metrics; each is a study of its own (its [metric.*] tables
are a study's tables) plus the terrain parameter to sweep. A metric runs a coarse grid
over the whole range, then, for each group of designs sharing a boundary, a fine grid at
`resolution` between that boundary and the next coarse value; `refine = [step, ...]`
puts passes at falling intermediate steps in between, each over the bracket the pass
before left (fewer episodes when the coarse grid is wide). Each pass is an ordinary
resumable sweep under OUT/<metric>/. Every boundary comes with
its success-rate curve over the randomised trials (rate >= `min_rate` counts as success).
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import tomllib
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd

from sweep.analysis.columns import first
from sweep.run.storage import load_results, manifest_file
from sweep.study.load import Study, StudyError, study_from_tables

# metric -> (unit, kind): kind "max"/"min" is a boundary on the swept parameter, "speed"
# the mean ground speed of the episodes that kept driving (success, or timeout: a slow
# design still on its way when the episode ends is a speed measurement, not a failure).
METRICS = {
    "propulsion_speed": ("m/s", "speed"),
    "max_trench_width": ("m", "max"),
    "max_step_without_riser": ("m", "max"),
    "max_step_with_riser": ("m", "max"),
    "min_l_path_width": ("m", "min"),
    "max_stair_rise": ("m", "max"),
}
_KEYS = {"name", "parameter", "coarse", "refine", "resolution", "min_rate", "study", "design",
         "terrain", "controller", "episode", "physics", "randomize"}
# Design keys whose study unit is SI, so a fine pass can list designs by their stored values.
_SI_DESIGN = {"n_modules", "link_length", "wheel_radius", "track_width", "total_mass",
              "joint_stall_torque", "wheel_stall_torque", "friction", "body_height",
              "body_offset", "supply_voltage", "joint_position_gain"}


@dataclasses.dataclass(frozen=True)
class Metric:
    name: str
    parameter: str  # terrain key swept ("rise" sets every riser of a staircase)
    lo: float
    hi: float
    step: float
    resolution: float
    min_rate: float
    tables: dict[str, dict[str, Any]]  # the study's tables, without the swept parameter
    refine: tuple[float, ...] = ()  # intermediate steps between coarse step and resolution

    @property
    def levels(self) -> tuple[float, ...]:
        """The steps of the passes after the coarse one, the last at `resolution`."""
        return self.refine + (self.resolution,)

    @property
    def coarse(self) -> list[float] | None:
        """The coarse pass's swept values (None: nothing is swept, as for the speed)."""
        return grid(self.lo, self.hi, self.step) if self.step else None

    @property
    def unit(self) -> str:
        return METRICS[self.name][0]

    @property
    def kind(self) -> str:
        return METRICS[self.name][1]


def _err(file: str, key: str, message: str) -> StudyError:
    return StudyError(file, "metric", key, message)


def load_envelopes(path: str | os.PathLike) -> tuple[str, list[Metric]]:
    file = str(path)
    try:
        raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise StudyError(file, None, None, str(e)) from None
    name = raw.get("envelope", {}).get("name", Path(path).stem)
    metrics = []
    for k, m in enumerate(raw.get("metric", [])):
        where = f"metric[{k}]"
        unknown = set(m) - _KEYS
        if unknown:
            raise _err(file, f"{where}.{sorted(unknown)[0]}", f"unknown key; known: {sorted(_KEYS)}")
        if m.get("name") not in METRICS:
            raise _err(file, f"{where}.name", f"one of {sorted(METRICS)}, got {m.get('name')!r}")
        tables = {t: dict(m.get(t, {})) for t in ("study", "design", "terrain", "controller",
                                                   "episode", "physics", "randomize")}
        tables["study"].setdefault("name", f"{name}-{m['name']}")
        lo = hi = step = 0.0
        if METRICS[m["name"]][1] != "speed":
            coarse = m.get("coarse")
            if not isinstance(coarse, dict) or set(coarse) != {"min", "max", "step"}:
                raise _err(file, f"{where}.coarse", "needs { min, max, step }")
            lo, hi, step = (float(coarse[x]) for x in ("min", "max", "step"))
            if not (0 < step and lo < hi):
                raise _err(file, f"{where}.coarse", "needs min < max and step > 0")
        res = float(m.get("resolution", step))
        if step and not 0 < res <= step:
            raise _err(file, f"{where}.resolution", "must lie in (0, coarse step]")
        refine = m.get("refine", [])
        if not isinstance(refine, list) or not all(isinstance(x, (int, float)) for x in refine):
            raise _err(file, f"{where}.refine", "a list of steps [m], e.g. [0.05]")
        refine = tuple(float(x) for x in refine)
        chain = (step,) + refine + (res,)
        if refine and not all(a > b for a, b in zip(chain, chain[1:])):
            raise _err(file, f"{where}.refine", f"steps must fall from the coarse step {step:g} "
                       f"to the resolution {res:g}, got {list(refine)}")
        metric = Metric(m["name"], m.get("parameter", ""), lo, hi, step, res,
                        float(m.get("min_rate", 0.5)), tables, refine)
        metric_study(metric, metric.coarse, file)  # validate before running
        metrics.append(metric)
    if not metrics:
        raise StudyError(file, "metric", None, "an envelope file needs at least one [[metric]]")
    return name, metrics


def grid(lo: float, hi: float, step: float) -> list[float]:
    n = int(math.floor((hi - lo) / step + 1e-9))
    return [round(lo + i * step, 6) for i in range(n + 1)]


@dataclasses.dataclass(frozen=True)
class Swept:
    """A metric's swept terrain parameter: how its values enter the [terrain] table and
    which column gives a row's value back."""

    parameter: str

    @property
    def column(self) -> str:
        return f"terrain.{self.parameter}"

    def set(self, terrain: dict[str, Any], values: list[float]) -> None:
        terrain[self.parameter] = values

    def values(self, col: pd.Series) -> pd.Series:
        return col.astype(float)


class EveryRiser(Swept):
    """`parameter = "rise"`: every riser of the staircase at the value, treads unchanged."""

    @property
    def column(self) -> str:
        return "terrain.rises"

    def set(self, terrain: dict[str, Any], values: list[float]) -> None:
        n = len(terrain.pop("rises", [0.0]))
        terrain["cases"] = [{"rises": [v] * n} for v in values]

    def values(self, col: pd.Series) -> pd.Series:
        return col.map(first)


def swept(metric: Metric) -> Swept:
    return EveryRiser("rise") if metric.parameter == "rise" else Swept(metric.parameter)


def metric_study(metric: Metric, values: list[float] | None, file: str,
                 designs: list[dict] | None = None, tag: str = "coarse") -> Study:
    tables = {t: dict(v) for t, v in metric.tables.items()}
    tables["study"]["name"] = f"{tables['study']['name']}-{tag}"
    if values is not None:
        swept(metric).set(tables["terrain"], values)
    if designs is not None:
        for key in designs[0]:
            tables["design"].pop(key, None)
        tables["design"]["cases"] = designs
    return study_from_tables({t: v for t, v in tables.items() if v},
                             f"{file} [{metric.name}, {tag}]")


def _design_keys(df: pd.DataFrame, metric: Metric) -> list[str]:
    swept = [k for k in metric.tables["design"] if k != "cases" and not _fixed(metric, k)]
    return [f"design.{k}" for k in swept]


def _fixed(metric: Metric, key: str) -> bool:
    return not isinstance(metric.tables["design"][key], (list, dict))


def _param_values(df: pd.DataFrame, metric: Metric) -> pd.Series:
    sw = swept(metric)
    return sw.values(df[sw.column])


# Metrics whose range has a floor the method itself sets: a staircase lower than one module
# (L = 2 * link_length) is outside the shift's range (eqs. 6-10 assume L <= h), not an
# easier case that failed.
_FLOORED = {"max_stair_rise"}


def _floor(link_length: float | None, metric: Metric) -> float:
    """The floor of a _FLOORED metric for a design of this link length (None: the default)."""
    if metric.name not in _FLOORED:
        return -math.inf
    if link_length is not None:
        return 2.0 * float(link_length)
    from models.robot.design import RobotDesign

    return RobotDesign().module_length


def _contiguous(rates: list[tuple[float, float]], metric: Metric,
                floor: float = -math.inf) -> float:
    """The boundary with every easier value tested also at >= min_rate: where success
    rates are not monotone (one lucky climb above a failed height) this is the
    conservative reading, `value` the optimistic one. Failures below `floor` do not
    end the run (_FLOORED)."""
    value = math.nan
    for v, r in (rates if metric.kind == "max" else reversed(rates)):  # (value, rate), rising
        if r < metric.min_rate:
            if v < floor - 1e-9 and math.isnan(value):
                continue
            break
        value = float(v)
    return value


def boundaries(df: pd.DataFrame, metric: Metric) -> pd.DataFrame:
    """One row per design: the boundary value, and the success-rate curve behind it
    (`rates`, against the swept terrain key named in `parameter`; none for a speed)."""
    keys = _design_keys(df, metric)
    frame = df.assign(_v=_param_values(df, metric) if metric.kind != "speed" else 0.0,
                      _ok=(df["outcome"] == "success").astype(float), _d=0)
    # One groupby per table, not one per design: the design loop below sees plain arrays.
    keys_or_one = keys or ["_d"]
    per_design = frame.groupby(keys_or_one).agg(
        trials=("trial", "nunique"), episodes=("outcome", "size"), values=("_v", "nunique"),
        **({"floor_l": ("design.link_length", "first")} if "design.link_length" in frame else {}))
    if metric.kind == "speed":  # steady speed: progress over time, on runs that kept going
        t = frame["time_to_success"].where(frame["outcome"] == "success",
                                           frame.get("t_end", math.nan))
        ok = frame["outcome"].isin(["success", "timeout"])
        # Series.mean per design (pairwise sums), not groupby's compensated mean: the
        # same bits as envelopes.csv files written before
        speeds = frame.assign(_speed=frame["progress"] / t)[ok].groupby(keys_or_one)["_speed"]
        per_design["speed"] = speeds.agg(lambda s: s.mean())
    curves = frame.groupby(keys_or_one + ["_v"])["_ok"].mean()
    v_all, r_all = curves.index.get_level_values("_v").to_numpy(), curves.to_numpy()
    ends = np.cumsum(per_design["values"].to_numpy())  # both sorted by design: one slice each
    starts = ends - per_design["values"].to_numpy()
    out = []
    for i, (design, row) in enumerate(per_design.iterrows()):
        design = design if isinstance(design, tuple) else (design,)
        rates = list(zip(v_all[starts[i]:ends[i]], r_all[starts[i]:ends[i]]))
        if metric.kind == "speed":
            value = float(row["speed"])
            contiguous = value
        else:
            good = [v for v, r in rates if r >= metric.min_rate]
            value = float(max(good) if metric.kind == "max" else min(good)) if good else math.nan
            contiguous = _contiguous(rates, metric, _floor(row.get("floor_l"), metric))
        out.append({**(dict(zip(keys, design)) if keys else {}), "metric": metric.name,
                    "value": value, "contiguous": contiguous, "unit": metric.unit,
                    "parameter": metric.parameter or "", "trials": int(row["trials"]),
                    "episodes": int(row["episodes"]),
                    "rates": json.dumps({f"{v:.4f}": round(r, 3) for v, r in rates})})
    return pd.DataFrame(out)


RunFn = Callable[[Study, str], None]


def run_envelopes(path: str, out_dir: str, run: RunFn, only: list[str] | None = None,
                  metrics: list[Metric] | None = None) -> pd.DataFrame:
    """Run every metric of an envelope file (or those named in `only`; coarse, then fine
    passes) into out_dir and write out_dir/envelopes.csv, which also keeps the boundaries
    of the file's other metrics whose every pass is stored there (a metric stopped part
    way has none). `run(study, folder)` runs one study (resumably). `metrics`: the
    file's, when the caller has loaded it already."""
    metrics = metrics if metrics is not None else load_envelopes(path)[1]
    all_metrics = list(metrics)
    if only:
        unknown = sorted(set(only) - {m.name for m in metrics})
        if unknown:
            raise StudyError(path, None, None, f"--only: no metric {unknown} in this file "
                             f"(it has {[m.name for m in metrics]})")
        metrics = [m for m in metrics if m.name in only]
    os.makedirs(out_dir, exist_ok=True)  # only once the request is known to be good
    results = {}
    for m in all_metrics:
        # Metrics left out by `only` are recomputed from what is stored: the same passes,
        # replayed against the stored runs, with nothing run.
        if m not in metrics:
            try:
                results[m.name] = metric_passes(m, path, out_dir, stored_only)
            except Incomplete:
                pass
    for metric in metrics:
        results[metric.name] = metric_passes(metric, path, out_dir, run)
    table = pd.concat([results[m.name] for m in all_metrics if m.name in results],
                      ignore_index=True)
    table.to_csv(os.path.join(out_dir, "envelopes.csv"), index=False)
    return table


class Incomplete(Exception):
    """A pass of a metric is not (wholly) stored."""


def stored_only(study: Study, folder: str) -> None:
    """A `run` that runs nothing: it checks that the folder holds every episode of study."""
    from sweep.study.load import episodes

    stored = stored_ids(folder)
    if not stored or not {ep.episode_id for ep in episodes(study)} <= stored:
        raise Incomplete(folder)


def stored_ids(folder: str) -> set[str]:
    """The episode ids stored in a pass folder (none if it holds no sweep)."""
    if manifest_file(folder) is None:
        return set()
    return set(load_results(folder, columns=["episode_id"])["episode_id"])


def metric_passes(metric: Metric, path: str, out_dir: str, run: RunFn) -> pd.DataFrame:
    """One metric's boundaries: the coarse pass, then the refine passes it calls for."""
    base = os.path.join(out_dir, metric.name)
    run(metric_study(metric, metric.coarse, path), os.path.join(base, "coarse"))
    frames = [load_results(os.path.join(base, "coarse"))]
    if metric.kind in ("max", "min") and metric.resolution < metric.step:
        keys = _design_keys(frames[0], metric)
        # One pass per level: each refines the bracket the last one left (its step
        # wide) above the optimistic boundary (folders fine{k}) and, where the success
        # rates are not monotone, above the contiguous one too (fine-c{k}). Intermediate
        # levels are tagged by their number (fine1.{k}), the last keeps plain fine{k}.
        prev = metric.step
        for n, level in enumerate(metric.levels):
            last = n == len(metric.levels) - 1
            prefix = "" if last else f"{n + 1}."
            sofar = pd.concat(frames, ignore_index=True)
            bounds = boundaries(sofar, metric)
            runs = _runs(sofar, metric, keys)  # once a level: parsing rises is the cost
            for column, tag in (("value", "fine"), ("contiguous", "fine-c")):
                for k, (b, part) in enumerate(bounds.groupby(column, dropna=False)):
                    if math.isnan(b):
                        continue
                    if column == "contiguous":
                        part = part[part["contiguous"] != part["value"]]
                        if part.empty:
                            continue
                    tested = _tested(runs, keys, part)
                    frames += _refine(metric, path, base, tested, keys, b, part,
                                      f"{tag}{prefix}{k}", run, prev, level)
            prev = level
    return boundaries(pd.concat(frames, ignore_index=True), metric)


def _runs(df: pd.DataFrame, metric: Metric, keys: list[str]) -> pd.DataFrame:
    """Each (design, swept value) pair run so far, once."""
    return df[keys].assign(_v=_param_values(df, metric).round(6)).drop_duplicates()


def _tested(runs: pd.DataFrame, keys: list[str], part: pd.DataFrame) -> set[float]:
    """The swept values already run (`runs`, from _runs) for every design of `part`
    (a group of boundaries)."""
    if not keys:
        return set(runs["_v"])
    designs = part[keys].drop_duplicates()
    per_value = runs.merge(designs, on=keys).groupby("_v").size()  # part's designs per value
    return set(per_value.index[per_value == len(designs)]) if len(designs) else set()


def _refine(metric: Metric, path: str, base: str, values: set[float], keys: list[str],
            b: float, part: pd.DataFrame, tag: str, run: RunFn, width: float,
            step: float) -> list[pd.DataFrame]:
    """Run the values between boundary b and b +- width (the last pass's step) at `step`,
    leaving out those already run (`values`)."""
    edge = b + width if metric.kind == "max" else b - width
    lo, hi = sorted((b, edge))
    fine = [v for v in grid(lo, hi, step) if metric.lo <= v <= metric.hi
            and not any(abs(v - c) < 1e-9 for c in values)]
    if not fine:
        return []
    designs = [{c.split(".", 1)[1]: _plain(r[c]) for c in keys} for _, r in part.iterrows()]
    if any(k_ not in _SI_DESIGN for d in designs for k_ in d):
        raise ValueError(f"{metric.name}: fine passes need SI design keys ({sorted(_SI_DESIGN)})")
    folder = os.path.join(base, tag)
    run(metric_study(metric, fine, path, designs if keys else None, tag=tag), folder)
    return [load_results(folder)]


def _plain(x: Any) -> Any:
    return x.item() if isinstance(x, np.generic) else x
