"""The stair-climbing controller (eqs. 6-12) as a study names it: its keys, defaults and
params.

Every constant comes from the design's geometry or the study's controller keys, the same
for every staircase; the terrain only feeds the ``given`` operator (the riser heights, as
the paper's operator set them by eye) and the eq. (11) prediction.
"""
from __future__ import annotations

from typing import Any, Mapping

import jax.numpy as jnp
import numpy as np

from controller_jax import shift
from controller_jax.shift_stairs import climbable, highest_riser
from models.robot.builder import range_at_rest
from models.robot.design import RobotDesign
from models.terrain.base import Terrain
from sweep.sim.build import GROUND_MARGIN
from sweep.sim.controllers.base import Controller, Key, geometry
from sweep.sim.episode import ControllerDef

SHIFT = ControllerDef("shift", shift.init_state, shift.shift_step)
KEYS = {  # study key -> Key
    "operator": Key("operator", "str", options=("given", "sensed")),
    "speed": Key("speed", "float", "positive"),  # propulsion speed command [m/s]
    "t_start": Key("t_start", "float", "nonnegative"),  # time it starts driving [s]
    "t_psi": Key("t_psi", "float", "positive"),  # duration of one connecting-part shift [s]
    # Delta_L's slip allowance (III-D), added to each shift's geometric need [m]
    "delta_L_slip": Key("delta_L_slip", "float", "nonnegative"),
    "trigger_offset": Key("trigger_offset", "float"),  # descent trigger offset [m]
}
# constant defaults; delta_L_slip's follows from the wheel radius
DEFAULTS = {"operator": "given", "speed": 0.1, "t_start": 0.5, "t_psi": 2.0,
            "trigger_offset": 0.0}


def riser_heights(terrain: Terrain, design: RobotDesign) -> tuple[tuple[float, ...], bool]:
    """Riser heights in the order the robot meets them, and whether it goes down.

    A pipe (Fig. 9(e)) is one riser: "the stair climbing method can also be applied to
    allow the robot to enter a horizontal pipe" (V-B). Its wall curves up from the lowest
    line (the paper's 180 mm) to where the wheels meet it, at their outer faces, y = track
    / 2 + wheel width / 2 off the axis: that is the height the head part must reach.
    """
    if terrain.family == "pipe":
        radius = 0.5 * float(terrain.params["inner_diameter"])
        y = min(0.5 * (design.track_width + design.wheel_width), radius)
        wall = radius - float(np.sqrt(radius**2 - y**2))
        return (float(terrain.params["floor_to_inner_wall"]) + wall,), False
    if terrain.family != "stairs":
        return (), False
    rises = tuple(float(h) for h in terrain.params["rises"])
    down = terrain.params["direction"] == "down"
    return (rises[::-1] if down else rises), down


def predicted_feasible(design: RobotDesign, terrain: Terrain) -> bool:
    """Eq. (11) for the stairs family: every tread d_{j-1} >= L + Delta_a for riser j (the
    floor before the first riser is unbounded) and every riser within L <= h <= h_max."""
    if terrain.family != "stairs":
        raise ValueError(f"eq. (11) is for stairs, not {terrain.family!r}")
    rises, treads = terrain.params["rises"], terrain.params["treads"]
    L, r, e = design.module_length, design.wheel_radius, design.body_below
    before = (1e3,) + tuple(treads)  # tread j-1 under riser j, up; descent mirrors it
    return all(bool(climbable(L, r, e, h, d)[0]) for h, d in zip(rises, before))


def _params_from(design: RobotDesign, terrain: Terrain, cfg: Mapping[str, Any],
                 control_dt: float) -> shift.ShiftParams:
    mode = cfg["operator"]
    if mode not in ("given", "sensed"):
        raise ValueError(f"operator must be 'given' or 'sensed', got {mode!r}")
    heights, down = riser_heights(terrain, design)
    if len(heights) > shift.MAX_STAGES:
        raise ValueError(f"at most {shift.MAX_STAGES} risers, got {len(heights)}")
    L, r = design.module_length, design.wheel_radius
    e_body = design.body_below
    f = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    pad = np.zeros(shift.MAX_STAGES, np.float32)
    pad[: len(heights)] = heights
    v = cfg["speed"]
    # The probe: the tallest riser a two-module part spans, less the head clearance.
    h_probe = min(2.0 * L - 0.01, max(float(highest_riser(L, r, e_body)) + 0.01, 1.5 * L))
    return shift.ShiftParams(
        geometry=geometry(design), dt=f(control_dt), v=f(v), t_start=f(cfg["t_start"]),
        t_psi=f(cfg["t_psi"]),
        delta_L_slip=f(cfg.get("delta_L_slip", 0.5 * r)),  # III-D: half a wheel radius
        trigger_offset=f(cfg["trigger_offset"]),
        down=jnp.asarray(down), sensed=jnp.asarray(mode == "sensed"), heights=f(pad),
        n_stages=jnp.asarray(len(heights), jnp.int32), h_probe=f(h_probe),
        head_clearance=f(0.005), sensor_depth=f(r - range_at_rest(design)),
        body_below=f(e_body), ground_margin=f(GROUND_MARGIN),
        debounce=jnp.asarray(3, jnp.int32), est_tol=f(0.01),
        est_ticks=jnp.asarray(10, jnp.int32),
        no_stage_distance=f(4.0 * L), probe_block_time=f(1.0),
        stuck_time=f(30.0), sat_time=f(5.0),
        stall_torque=f(design.joint_stall), roll_limit=f(np.sin(np.radians(60.0))),
        t_max=f(np.inf))  # the episode's duration ends it first


CONTROLLER = Controller(SHIFT, KEYS, DEFAULTS, _params_from)
shift_params = CONTROLLER.params  # (design, terrain, cfg, control_dt), defaults filled in
