"""The `sweep` command line."""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def _demo(args: argparse.Namespace) -> int:
    """Native MuJoCo: the Table I robot, head pitched up, drives onto a low step."""
    from models.robot.design import RobotDesign
    from models.scene import compile_scene
    from models.terrain.base import success
    from models.terrain.families import build_terrain
    from sweep.native import constant_control, simulate

    design = RobotDesign()
    terrain = build_terrain("step", height=args.height, top_length=2.5)
    scene = compile_scene(design, terrain)
    start = time.perf_counter()
    psi = np.zeros(design.n_pitch)
    psi[0] = np.radians(30.0)  # lift the passive dummy wheels over the riser
    traj = simulate(scene, lambda obs: constant_control(design.n_modules, speed=0.25, psi=psi),
                    args.duration)
    wall = time.perf_counter() - start
    passed = bool(success(terrain, traj.axle_pos[-1]))
    travelled = traj.axle_pos[-1, -1, 0] - traj.axle_pos[0, -1, 0]
    print(f"step {args.height:.3f} m with riser, {args.duration:.0f} s simulated in {wall:.1f} s: "
          f"{'success' if passed else 'not on top'}; tail travelled {travelled:.2f} m; "
          f"peak wheel torque {np.abs(traj.torque_wheel).max():.2f} N m "
          f"(stall {design.wheel_stall_torque} N m); MuJoCo warnings: {traj.warnings or 'none'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sweep", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help=_demo.__doc__)
    demo.add_argument("--height", type=float, default=0.08)
    demo.add_argument("--duration", type=float, default=11.0)
    demo.set_defaults(func=_demo)
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
