"""Why an episode ended, in words with the numbers behind it: the results' `reason` column
and what `sweep replay` prints. The verdicts are those of sweep.sim.metrics."""
from __future__ import annotations

import math

import numpy as np

from sweep.sim.metrics import Metrics, Outcome


def joint_name(index: int, n_modules: int) -> str:
    """Joint `index` of the (2n - 1,) torque vector: n yaw joints, then n - 1 pitch joints,
    each numbered from the head (1-based)."""
    if index < n_modules:
        return f"yaw joint {index + 1}"
    return f"pitch joint {index - n_modules + 1}"


def reason(outcome: str, t_end: float, progress: float, window: float | None = None,
           gain: float | None = None, joint: str | None = None,
           joint_time: float | None = None, axle: int | None = None) -> str:
    """A short code (the outcome) and the numbers that decided it. `window`, `gain`: the
    time since the tail last made progress and what it gained then; `joint`, `joint_time`:
    the joint that spent longest saturated (or at its limit) in that window; `axle`: the
    axle that fell (0 = head)."""
    still = ("no progress in the stuck window" if window is None else
             f"the tail gained {gain:.3f} m in the last {window:.1f} s")
    if outcome == "success":
        return f"success: every axle inside the goal at {t_end:.2f} s"
    if outcome == "fell":
        who = "an axle" if axle is None else ("the head axle" if axle == 0 else f"axle {axle}")
        return f"fell: {who} dropped below the fall height at {t_end:.2f} s"
    if outcome == "diverged":
        return f"diverged at {t_end:.2f} s: NaN, |qvel| > 50 or a solver reset"
    if outcome in ("torque_saturated", "joint_limit"):
        what = "above 95 % of stall" if outcome == "torque_saturated" else \
            "within 1 deg of its limit"
        who = f"{joint} {what} for {joint_time:.1f} s" if joint is not None else \
            f"a joint {what} for over half the window"
        return f"{outcome}: {who}; {still}"
    if outcome == "stuck":
        return f"stuck: {still}"
    if outcome == "timeout":
        return f"timeout at {t_end:.2f} s with {progress:.3f} m of progress"
    return outcome


def reasons(m: Metrics, n_modules: int) -> list[str]:
    """One reason per episode of a batched (or single) Metrics."""
    outcome = np.ravel(np.asarray(m.outcome))
    count = outcome.size
    flat = lambda x: np.asarray(x, np.float64).reshape(count, -1)  # noqa: E731
    t_end, progress = flat(m.t_end)[:, 0], flat(m.progress)[:, 0]
    window = t_end - flat(m.t_progress)[:, 0]
    gain = progress - flat(m.progress_mark)[:, 0]
    sat, lim = flat(m.joint_saturated_time), flat(m.joint_limit_time)
    axle = np.asarray(m.fell_axle).reshape(count)
    out = []
    for i in range(count):
        name = Outcome(int(outcome[i])).name.lower()
        per_joint = sat[i] if name == "torque_saturated" else lim[i]
        j = int(np.argmax(per_joint)) if name in ("torque_saturated", "joint_limit") else None
        out.append(reason(
            name, float(t_end[i]), float(progress[i]), float(window[i]), float(gain[i]),
            None if j is None else joint_name(j, n_modules),
            None if j is None else float(per_joint[j]),
            int(axle[i]) if axle[i] >= 0 else None))
    return out


def stored_reason(outcome: str, t_end: float, progress: float) -> str:
    """The reason of a row stored before reasons were recorded: only what its columns hold
    (no joint, window or axle)."""
    if isinstance(progress, float) and math.isnan(progress):
        progress = 0.0
    return reason(outcome, t_end, progress)
