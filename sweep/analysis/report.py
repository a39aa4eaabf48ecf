"""`sweep report OUT`: tables II and III against the paper, envelope plots and CSVs.

A `sweep run` folder (a manifest, no envelopes.csv) gets its success per swept parameter
value instead, in OUT/_report (sweep.analysis.run_report). An envelope folder: reads
OUT/envelopes.csv (written by `sweep envelope`) and the paper's hardware figures
(sweep/analysis/paper_figures.toml, a copy of the reference file), and writes into OUT:
table2.md/.csv and table3.md/.csv (metric, paper, simulated, unit, diff_pct) when the
envelopes hold their metrics, envelope plots against every design parameter that varies,
success-rate curves, and a heat map for each pair of design parameters that vary (with three
or more, the others held at the grid value nearest Table I, as on the line plots); for staircase
episodes, eq. (11) against simulation (feasibility.md/.csv/.png) and the risers eq. (11)
accepts per design (eq11_rise_range.csv, also drawn on the max_stair_rise plots).
"""
from __future__ import annotations

import importlib.resources
import itertools
import json
import math
import os
import tomllib

import numpy as np
import pandas as pd

TABLE_II = ("propulsion_speed", "max_trench_width", "max_step_without_riser",
            "max_step_with_riser", "min_l_path_width")
TABLE_III = ("max_step_with_riser", "step_pct_of_length", "max_stair_deg")
DESIGN_DEFAULTS = {"link_length": 0.0905, "wheel_radius": 0.05, "joint_stall_torque": 8.4,
                   "wheel_stall_torque": 2.5}


def paper_figures() -> dict:
    text = importlib.resources.files("sweep.analysis").joinpath("paper_figures.toml").read_text()
    return tomllib.loads(text)


def _nominal(env: pd.DataFrame) -> pd.DataFrame:
    """The envelope rows of the Table I design (or the only design)."""
    rows = env.copy()
    for key, value in DESIGN_DEFAULTS.items():
        col = f"design.{key}"
        if col in rows and rows[col].notna().any():
            rows = rows[(rows[col].isna()) | (np.isclose(rows[col].astype(float), value))]
    return rows


def _row(metric: str, paper: float, sim: float, unit: str, contiguous: float = math.nan) -> dict:
    diff = 100.0 * (sim - paper) / paper if paper and math.isfinite(sim) else math.nan
    return {"metric": metric, "paper": paper, "simulated": sim, "contiguous": contiguous,
            "unit": unit, "diff_pct": diff}


def tables(env: pd.DataFrame, robot_length: float = 1.729,
           stair_tread: float | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Tables II and III; the stair slope is atan(rise / tread) on the tread the stair
    episodes ran on (`stair_tread`; the paper's 0.25 m when not given)."""
    fig = paper_figures()
    by_metric = _nominal(env).groupby("metric")
    nominal = by_metric["value"].first()
    contiguous = by_metric["contiguous"].first() if "contiguous" in env.columns else nominal
    t2 = pd.DataFrame([_row(m, fig["table_ii_mobility"][m], float(nominal.get(m, math.nan)),
                            "m/s" if m == "propulsion_speed" else "m",
                            float(contiguous.get(m, math.nan)))
                       for m in TABLE_II if m in nominal])
    paper3 = fig["table_iii_comparison"]["t2_snake_3"]
    step = float(nominal.get("max_step_with_riser", math.nan))
    rise = float(nominal.get("max_stair_rise", math.nan))
    tread = paper3[5] if stair_tread is None else stair_tread
    rows3 = []
    if "max_step_with_riser" in nominal:
        rows3 += [_row("max_step_with_riser", paper3[1], step, "m",
                       float(contiguous.get("max_step_with_riser", math.nan))),
                  _row("step_pct_of_length", paper3[2], 100.0 * step / robot_length, "%")]
    if "max_stair_rise" in nominal:
        rows3.append(_row("max_stair_deg", paper3[3], math.degrees(math.atan2(rise, tread)), "deg"))
    return t2, pd.DataFrame(rows3)


def _markdown(df: pd.DataFrame, title: str, note: str) -> str:
    lines = [f"# {title}", "", note, "", "| metric | paper | simulated | contiguous | unit | diff % |",
             "| --- | ---: | ---: | ---: | --- | ---: |"]
    for r in df.itertuples():
        cont = "" if math.isnan(r.contiguous) else f"{r.contiguous:.3g}"
        lines.append(f"| {r.metric} | {r.paper:.3g} | {r.simulated:.3g} | {cont} | {r.unit} | "
                     f"{r.diff_pct:+.1f} |")
    lines += ["", "simulated: the hardest value climbed in at least half of the randomised "
              "trials; contiguous: the hardest value with every easier value tested also "
              "climbed in at least half (they differ where success is not monotone); "
              "diff %: simulated against the paper."]
    return "\n".join(lines) + "\n"


def _others_markdown() -> str:
    fig = paper_figures()["table_iii_comparison"]
    lines = ["", "Other robots (paper Table III, for context):", "",
             "| robot | length [m] | max step with riser [m] | % of length | max stair [deg] |",
             "| --- | ---: | ---: | ---: | ---: |"]
    for name, v in fig.items():
        if name != "t2_snake_3":
            lines.append(f"| {name} | {v[0]:.3f} | {v[1]:.3f} | {v[2]:.0f} | "
                         f"{'–' if math.isnan(v[3]) else f'{v[3]:.0f}'} |")
    return "\n".join(lines) + "\n"


def on_grid(part: pd.DataFrame, cols: list[str]) -> bool:
    """Whether the rows are one per point of the full grid over `cols` (a grid study,
    not a random or sobol one), with no value missing."""
    return (bool(cols) and not part[cols].isna().any().any()
            and len(part) == int(np.prod([part[c].nunique() for c in cols]))
            and not part.duplicated(cols).any())


def through_hardware(part: pd.DataFrame, design_cols: list[str],
                     keep: tuple[str, ...]) -> tuple[pd.DataFrame, dict[str, float]]:
    """The rows of `part` whose design columns other than `keep` are held at the grid
    value nearest the Table I design (the grid's median for a key Table I lacks), and
    those held values: a slice of a design space through the paper's robot. Rows that
    are not a full grid (see on_grid) are returned whole, with nothing held."""
    if not on_grid(part, design_cols):
        return part, {}
    mask = np.ones(len(part), bool)
    held = {}
    for c in design_cols:
        if c in keep:
            continue
        grid = np.sort(part[c].unique())
        target = DESIGN_DEFAULTS.get(c.split(".", 1)[1], float(np.median(grid)))
        held[c] = float(grid[np.abs(grid - target).argmin()])
        mask &= np.isclose(part[c].to_numpy(float), held[c])
    return part[mask], held


RATE_CURVES = 8  # a success-rate plot shows at most this many designs' curves


def _rate_curves(ax, part: pd.DataFrame, cols: list[str], metric: str) -> None:
    """Success rate against the swept value, one curve per design, labelled by the design
    values that vary; of more designs than RATE_CURVES, evenly spaced ones in file order."""
    shown = min(len(part), RATE_CURVES)
    pick = np.unique(np.linspace(0, len(part) - 1, shown).round().astype(int))
    for _, r in part.iloc[pick].iterrows():
        rates = json.loads(r["rates"])
        xs = sorted(float(x) for x in rates)
        label = ", ".join(f"{c.split('.', 1)[1]} = {r[c]:g}" for c in cols) or "the one design"
        ax.plot(xs, [rates[f"{x:.4f}"] for x in xs], ".-", alpha=0.7, label=label)
    parameter = part["parameter"].iloc[0] if "parameter" in part else ""
    # envelopes.csv files written before the `parameter` column name no terrain key
    ax.set_xlabel(f"terrain {parameter} [{part['unit'].iloc[0]}]"
                  if isinstance(parameter, str) and parameter else "swept terrain parameter")
    ax.set_ylabel("success rate")
    some = f" ({len(pick)} of {len(part)} designs)" if len(pick) < len(part) else ""
    ax.set_title(metric + some)
    ax.legend(fontsize=6)


def _held_title(held: dict[str, float]) -> str:
    return "others held nearest Table I: " + ", ".join(f"{c.split('.', 1)[1]} = {v:g}" for c, v in held.items())


def plots(env: pd.DataFrame, out_dir: str, eq11: pd.DataFrame | None = None) -> list[str]:
    """PNGs of every envelope; `eq11` (feasibility.predicted_rise_range) adds the riser
    range eq. (11) accepts to the max_stair_rise plots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    written = []
    hardware = paper_figures()["table_ii_mobility"]  # Table II, measured on the Table I design
    design_cols = [c for c in env.columns if c.startswith("design.") and env[c].nunique() > 1]
    for metric, part in env.groupby("metric"):
        cols = [c for c in design_cols if part[c].nunique() > 1]  # this metric's own
        for col in cols:
            key = col.split(".", 1)[1]
            fig, ax = plt.subplots(figsize=(5, 3.5))
            line, held = through_hardware(part, cols, (col,))
            series = line.groupby(col)["value"].mean().sort_index()
            if held:  # a design space: the line through Table I, the band over the rest
                spread = part.groupby(col)["value"].agg(["min", "max"]).sort_index()
                ax.fill_between(spread.index, spread["min"], spread["max"], color="C0",
                                alpha=0.2, label="range over the other parameters")
                ax.set_title(_held_title(held), fontsize=8)
            ax.plot(series.index, series.values, "o-",
                    label="simulated, the others held" if held else
                    "simulated" if len(cols) == 1 else "simulated, mean over the others")
            if metric == "max_stair_rise" and eq11 is not None and col in eq11:
                for tread, t_part in eq11.groupby("tread"):  # one pair of lines per tread
                    band = t_part.groupby(col)[["eq11_min_rise", "eq11_max_rise"]].mean().sort_index()
                    on = f" ({tread:g} m tread)" if eq11["tread"].nunique() > 1 else ""
                    ax.plot(band.index, band["eq11_max_rise"], "k--", label=f"eq. (11) highest riser{on}")
                    ax.plot(band.index, band["eq11_min_rise"], "k:", label=f"eq. (11) lowest riser{on}")
            if key in DESIGN_DEFAULTS:
                ax.axvline(DESIGN_DEFAULTS[key], color="grey", ls="--", label="T2 Snake-3 (Table I)")
                if metric in hardware:
                    ax.plot([DESIGN_DEFAULTS[key]], [hardware[metric]], "r*", ms=11,
                            label="paper (hardware)")
            ax.set_xlabel(key)
            ax.set_ylabel(f"{metric} [{part['unit'].iloc[0]}]")
            ax.legend(fontsize=7)
            fig.tight_layout()
            path = os.path.join(out_dir, f"{metric}_vs_{key}.png")
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path)
        fig, ax = plt.subplots(figsize=(5, 3.5))
        _rate_curves(ax, part, cols, metric)
        fig.tight_layout()
        path = os.path.join(out_dir, f"{metric}_success_rate.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
        pairs = itertools.combinations(cols, 2) if len(cols) == 2 or on_grid(part, cols) else ()
        for a, b in pairs:
            cut, held = through_hardware(part, cols, (a, b))
            grid = cut.pivot_table(index=a, columns=b, values="value", dropna=False)
            fig, ax = plt.subplots(figsize=(5, 4))
            im = ax.imshow(grid.values, origin="lower", aspect="auto")
            ax.set_xticks(range(len(grid.columns)), [f"{c:.3g}" for c in grid.columns],
                          rotation=45)
            ax.set_yticks(range(len(grid.index)), [f"{c:.3g}" for c in grid.index])
            ka, kb = a.split(".", 1)[1], b.split(".", 1)[1]
            handles = []
            if ka in DESIGN_DEFAULTS and kb in DESIGN_DEFAULTS:  # the grid cell nearest it
                handles += ax.plot([np.abs(grid.columns - DESIGN_DEFAULTS[kb]).argmin()],
                                   [np.abs(grid.index - DESIGN_DEFAULTS[ka]).argmin()], "r*",
                                   ms=12, label="T2 Snake-3 (Table I)")
            if np.isnan(grid.values).any():  # imshow leaves NaN cells blank
                handles.append(Patch(facecolor="white", edgecolor="0.6",
                                     label="blank: no value succeeded"))
            if handles:  # below the axes: inside them it hid cells
                ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.3),
                          ncol=2, fontsize=7)
            ax.set_xlabel(kb)
            ax.set_ylabel(ka)
            if held:
                ax.set_title(_held_title(held), fontsize=8)
            fig.colorbar(im, label=f"{metric} [{part['unit'].iloc[0]}]")
            fig.tight_layout()
            name = f"{metric}_heatmap.png" if len(cols) == 2 else \
                f"{metric}_heatmap_{ka}_{kb}.png"
            path = os.path.join(out_dir, name)
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path)
    return written


def stair_tread(env: pd.DataFrame, stairs: pd.DataFrame) -> float | None:
    """The one tread the envelope's max_stair_rise ran on, which the Table III slope
    atan(rise / tread) needs; None (the paper's tread) without that metric or without
    stored staircase episodes."""
    if "max_stair_rise" not in set(env["metric"]) or not len(stairs):
        return None
    treads = sorted(float(t) for t in stairs["tread"].unique())
    if len(treads) != 1:
        raise ValueError(f"max_stair_rise needs staircases of one tread to give a slope; "
                         f"the stored staircases have treads {treads}")
    return treads[0]


DEFAULT_NOTE = "Simulated with snakesweep; paper values from Tanaka et al. (hardware)."


def kept_note(md_path: str) -> str:
    """The provenance line (line 3) of a table this module wrote earlier, else ''."""
    try:
        with open(md_path) as f:
            lines = f.read().splitlines()
    except OSError:
        return ""
    if len(lines) > 2 and lines[0].startswith("# ") and not lines[1] and lines[2] \
            and not lines[2].startswith("|"):
        return lines[2]
    return ""


def write_report(out_dir: str, provenance: str = "") -> list[str]:
    """The tables and plots of an envelope folder (OUT/envelopes.csv) and, for every
    staircase episode stored under OUT, eq. (11) against simulation (feasibility.*) and
    the risers eq. (11) accepts per design and tread (eq11_rise_range.csv). Without a
    `provenance` line each table keeps the one it had (a regenerated table would
    otherwise lose how its numbers were made). A run folder (a manifest, no
    envelopes.csv) gets write_run_report's summary, and all it writes goes to
    OUT/_report, where Parquet readers of OUT do not look. Anything else: ReportError."""
    from sweep.analysis.feasibility import predicted_rise_range, stair_rows, write_feasibility
    from sweep.analysis.run_report import REPORT_DIR, ReportError, write_run_report
    from sweep.run.storage import MANIFEST, load_tree, manifest_file

    if not os.path.isdir(out_dir):
        raise ReportError(f"{out_dir}: " + ("not a folder" if os.path.exists(out_dir)
                                            else "no such folder"))
    path = os.path.join(out_dir, "envelopes.csv")
    env = pd.read_csv(path) if os.path.exists(path) else None
    run_folder = env is None and manifest_file(out_dir) is not None
    dest = os.path.join(out_dir, REPORT_DIR) if run_folder else out_dir
    notes = {name: provenance or kept_note(os.path.join(dest, f"{name}.md"))
             for name in ("table2", "table3", "feasibility")}  # read before any is rewritten
    runs = load_tree(out_dir)
    stairs = stair_rows(runs)
    tread = stair_tread(env, stairs) if env is not None else None  # checked before any write
    written = write_run_report(out_dir) if run_folder else []
    written += write_feasibility(runs, dest, notes["feasibility"])
    eq11 = predicted_rise_range(stairs) if len(stairs) else None
    if eq11 is not None:
        keep = [c for c in eq11.columns if not c.startswith("design.") or eq11[c].nunique() > 1]
        eq11[keep].round(4).to_csv(os.path.join(dest, "eq11_rise_range.csv"), index=False)
        written.append(os.path.join(dest, "eq11_rise_range.csv"))
    if env is None:
        if not written:
            raise ReportError(f"{out_dir}: not a sweep folder: neither envelopes.csv (sweep "
                              f"envelope) nor {MANIFEST} (sweep run)")
        return written
    written += plots(env, out_dir, eq11)
    t2, t3 = tables(env, stair_tread=tread)
    for name, df, title, extra in (("table2", t2, "Table II: basic mobility", ""),
                                   ("table3", t3, "Table III: step climbing", _others_markdown())):
        if len(df):
            df.to_csv(os.path.join(out_dir, f"{name}.csv"), index=False)
            with open(os.path.join(out_dir, f"{name}.md"), "w") as f:
                f.write(_markdown(df, title, notes[name] or DEFAULT_NOTE) + extra)
            written += [os.path.join(out_dir, f"{name}.csv"), os.path.join(out_dir, f"{name}.md")]
    return written
