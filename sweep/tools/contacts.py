"""Robot-terrain contact forces through a replayed episode: which bodies press on the floor
and which on walls, and how hard (causes that a stored outcome does not record).

    sweep contacts OUT EPISODE [EPISODE ...] [--window 5]

A contact counts as "wall" when its normal is within 45 deg of horizontal (corridor walls,
risers, rims), else "floor". Forces are MuJoCo's (mj_contactForce) in the contact frame:
normal, and the tangential (friction) magnitude. Imports are deferred (the CLI imports
this module for every command).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Any

WALL_NORMAL_Z = math.cos(math.radians(45.0))  # |n_z| below this: a wall contact
COLUMNS = ["t", "body", "kind", "normal", "friction"]


def probe() -> tuple[list[tuple], list[float], Any]:
    """(rows, ticks, on_tick): an `on_tick` for `sweep.replay.replay` that appends one row
    (t, body name, kind, normal [N], friction [N]) per robot-terrain contact and tick, and
    every tick's time (a tick without contacts has no row but still counts in a mean)."""
    import mujoco
    import numpy as np
    rows: list[tuple] = []
    ticks: list[float] = []
    f6 = np.zeros(6)
    names: list[str | None] = []  # per body id, robot bodies only; filled on the first tick

    def on_tick(model: mujoco.MjModel, data: mujoco.MjData) -> None:
        if not names:  # the robot is every body from link0 on (as RobotLayout.from_model)
            first_robot = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "link0")
            names.extend(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
                         if b >= first_robot else None for b in range(model.nbody))
        ticks.append(float(data.time))
        for i in range(data.ncon):
            c = data.contact[i]
            n1, n2 = names[model.geom_bodyid[c.geom1]], names[model.geom_bodyid[c.geom2]]
            if (n1 is None) == (n2 is None):
                continue  # robot-robot (or terrain-terrain): not a terrain load
            mujoco.mj_contactForce(model, data, i, f6)
            kind = "floor" if abs(c.frame[2]) >= WALL_NORMAL_Z else "wall"
            rows.append((float(data.time), n1 or n2, kind, float(f6[0]),
                         float(math.hypot(f6[1], f6[2]))))

    return rows, ticks, on_tick


def contact_forces(out_dir: str | os.PathLike, episode_id: str) -> tuple[Any, Any, Any]:
    """(ReplayResult, DataFrame of COLUMNS with one row per tick, body and kind, summed
    over that body's contacts of that kind, every tick's time (array)) for one stored
    episode."""
    import numpy as np
    import pandas as pd
    from sweep.tools.replay import replay
    rows, ticks, on_tick = probe()
    result = replay(out_dir, episode_id, on_tick=on_tick)
    df = pd.DataFrame(rows, columns=COLUMNS)
    forces = df.groupby(["t", "body", "kind"], as_index=False)[["normal", "friction"]].sum()
    return result, forces, np.asarray(ticks)


def summary(forces: Any, ticks: Any, window: float = 5.0) -> Any:
    """Per time window: mean wall and floor normal force and wall friction over the
    window's ticks [N], and the three bodies with the highest mean wall normal force."""
    import numpy as np
    import pandas as pd
    t_end = float(np.max(ticks)) if len(ticks) else 0.0
    out = []
    for a in np.arange(0.0, t_end, window):  # (a, a + window]: ticks end at 0 < t <= t_end
        n = max(int(((ticks > a) & (ticks <= a + window)).sum()), 1)
        part = forces[(forces["t"] > a) & (forces["t"] <= a + window)]
        wall, floor = part[part["kind"] == "wall"], part[part["kind"] == "floor"]
        top = (wall.groupby("body")["normal"].sum() / n).sort_values(ascending=False).head(3)
        out.append({"from_s": a, "to_s": min(a + window, t_end),
                    "wall_normal_N": wall["normal"].sum() / n,
                    "wall_friction_N": wall["friction"].sum() / n,
                    "floor_normal_N": floor["normal"].sum() / n,
                    "top_wall_bodies": ", ".join(f"{b} {v:.0f}" for b, v in top.items())})
    return pd.DataFrame(out)


def add_contacts_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register `sweep contacts OUT EPISODE [EPISODE ...] [--window S]`."""
    p = subparsers.add_parser("contacts", help="replay episodes with their robot-terrain "
                                               "contact forces (floor, walls) per time window")
    p.add_argument("out", help="the sweep's output folder")
    p.add_argument("episodes", nargs="+", metavar="EPISODE", help="stored episode ids")
    p.add_argument("--window", type=float, default=5.0, help="seconds per row (default 5)")
    p.set_defaults(func=run_contacts_command)
    return p


def run_contacts_command(args: argparse.Namespace) -> int:
    """Exit status as `sweep replay`: 0 every outcome as stored, 1 not, 2 bad input."""
    os.environ.setdefault("JAX_PLATFORMS", "cpu")  # as `sweep replay`
    from sweep.tools.replay import bad_input_errors
    if args.window <= 0:
        print(f"error: --window must be positive, got {args.window}", file=sys.stderr)
        return 2
    status = 0
    for episode_id in args.episodes:
        try:
            result, forces, ticks = contact_forces(args.out, episode_id)
        except bad_input_errors() as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        print(result.message)
        print(summary(forces, ticks, args.window).round(1).to_string(index=False))
        status = status or int(not result.match)
    return status
