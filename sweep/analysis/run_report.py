"""`sweep report` of a `sweep run` folder: success rate and outcomes per swept value.

A swept parameter is a `design.*`, `terrain.*` or `controller.*` column with more than
one distinct value; list values (`terrain.rises`) count as tuples, whether stored as lists
or as their text ("(0.2, 0.2)"). Writes summary.csv and summary.md (a row for all
episodes, then one per value of each swept parameter: episodes, success rate, the count
of each outcome) and success_rate_vs_<parameter>.png for each swept parameter, into
OUT/_report, so that the run folder stays a Parquet dataset: `pd.read_parquet(OUT)` takes
every file below it for a chunk but those whose names start with '_' or '.'.
"""
from __future__ import annotations

import ast
import math
import os

import numpy as np
import pandas as pd

REPORT_DIR = "_report"
PREFIXES = ("design.", "terrain.", "controller.")
OUTCOMES = ("success", "stuck", "fell", "joint_limit", "torque_saturated", "timeout",
            "diverged")  # the README's order; any other outcome follows, sorted


class ReportError(ValueError):
    """A folder `sweep report` cannot report on; the message is one line saying why."""


def hashable(value):
    """A stored cell as a value that can be grouped: arrays, lists and their text
    ("(0.2, 0.2)", "[0.2]") as tuples, mappings as sorted (key, value) tuples, NaN as
    None, anything else as it is."""
    if isinstance(value, str) and value.startswith(("(", "[")):
        try:
            parsed = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            return value
        return hashable(parsed) if isinstance(parsed, (list, tuple)) else value
    if isinstance(value, (list, tuple, np.ndarray)):
        return tuple(hashable(v) for v in value)
    if isinstance(value, dict):
        return tuple(sorted((k, hashable(v)) for k, v in value.items()))
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    return value


def swept_columns(rows: pd.DataFrame) -> list[str]:
    """The parameter columns whose (hashable) values are not all the same."""
    return [c for c in rows.columns if c.startswith(PREFIXES)
            and rows[c].map(hashable).nunique(dropna=False) > 1]


def label(value) -> str:
    """A value as the tables and plots show it: numbers in %g, tuples as '(0.2, 0.25)'."""
    if isinstance(value, tuple):
        inner = ", ".join(label(v) for v in value)
        return f"({inner},)" if len(value) == 1 else f"({inner})"
    if isinstance(value, float):
        return f"{value:g}"
    return "" if value is None else str(value)


def _sort_key(value) -> tuple:
    """Numbers ascending, then tuples of numbers (element by element), then the rest by
    their label, None last."""
    def number(v):
        return isinstance(v, (int, float))
    if number(value):
        return (0, (value,), "")
    if isinstance(value, tuple) and all(number(v) for v in value):
        return (1, value, "")
    return (3 if value is None else 2, (), label(value))


def outcome_order(outcomes) -> list[str]:
    seen = set(outcomes)
    return [o for o in OUTCOMES if o in seen] + sorted(seen - set(OUTCOMES))


def swept_values(rows: pd.DataFrame) -> dict[str, list]:
    """Each swept column's distinct (hashable) values, ascending."""
    return {c: sorted(set(rows[c].map(hashable)), key=_sort_key) for c in swept_columns(rows)}


def summarize(rows: pd.DataFrame) -> pd.DataFrame:
    """One row for all episodes (parameter '(all)'), then one per value of each swept
    parameter in ascending order: parameter, value, episodes, success_rate and the count
    of each outcome that occurs."""
    outcomes = outcome_order(rows["outcome"])
    lines = [("(all)", None, rows["outcome"])]
    for col, values in swept_values(rows).items():
        cells = rows[col].map(hashable)
        for key in values:
            lines.append((col, key, rows.loc[cells.map(lambda k, key=key: k == key), "outcome"]))
    out = []
    for col, key, part in lines:
        counts = part.value_counts()
        out.append({"parameter": col, "value": label(key), "episodes": len(part),
                    "success_rate": float((part == "success").mean()),
                    **{o: int(counts.get(o, 0)) for o in outcomes}})
    return pd.DataFrame(out)


def _markdown(table: pd.DataFrame, title: str, note: str) -> str:
    outcomes = list(table.columns[4:])
    lines = [f"# {title}", "", note, "",
             "| parameter | value | episodes | success rate | " + " | ".join(outcomes) + " |",
             "| --- | --- | ---: | ---: | " + " | ".join("---:" for _ in outcomes) + " |"]
    for r in table.itertuples(index=False):
        lines.append(f"| {r.parameter} | {r.value} | {r.episodes} | {100 * r.success_rate:.0f} % | "
                     + " | ".join(str(getattr(r, o)) for o in outcomes) + " |")
    return "\n".join(lines) + "\n"


def _plot(part: pd.DataFrame, keys: list, col: str, path: str) -> None:
    """Success rate against the values `keys` of `col` (`part`: their summary rows)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5))
    if all(isinstance(k, (int, float)) and not isinstance(k, bool) for k in keys):
        ax.plot(keys, part["success_rate"], "o-")
    else:  # text or tuples: one bar per value
        ax.bar(range(len(keys)), part["success_rate"])
        ax.set_xticks(range(len(keys)), part["value"], rotation=45, ha="right", fontsize=7)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel(col)
    ax.set_ylabel("success rate")
    ax.set_title(f"{col}: {int(part['episodes'].sum())} episodes", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_run_report(out_dir: str) -> list[str]:
    """summary.csv, summary.md and a success-rate plot per swept parameter of the run
    stored in `out_dir`, written to out_dir/_report; ReportError when it holds no
    episodes."""
    from sweep.run.storage import load_results, read_manifest

    header, _, _ = read_manifest(out_dir)
    rows = load_results(out_dir)
    if rows.empty:
        raise ReportError(f"{out_dir}: no episodes stored yet (finish the run with "
                          f"`sweep run ... --out {out_dir} --resume`)")
    table = summarize(rows)
    dest = os.path.join(out_dir, REPORT_DIR)
    os.makedirs(dest, exist_ok=True)
    path = os.path.join(dest, "summary")
    table.to_csv(path + ".csv", index=False)
    note = (f"{len(rows)} episodes of study {header.get('study_name')!r} "
            f"({header.get('backend')}, {header.get('device')}); success rate: the share of "
            f"episodes whose outcome is success.")
    with open(path + ".md", "w") as f:
        f.write(_markdown(table, f"{header.get('study_name')}: success per swept parameter", note))
    written = [path + ".csv", path + ".md"]
    for col, values in swept_values(rows).items():  # in the order summarize wrote them
        png = os.path.join(dest, f"success_rate_vs_{col.replace('.', '_')}.png")
        _plot(table[table["parameter"] == col], values, col, png)
        written.append(png)
    return written
