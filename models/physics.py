"""Physics settings shared by both backends (native MuJoCo and MJX)."""
from __future__ import annotations

import dataclasses

import mujoco

from models.errors import require, require_positive


@dataclasses.dataclass(frozen=True)
class PhysicsOptions:
    """Solver and contact settings.

    Elliptic cones: pyramidal ones gave heading-dependent wheel traction (0.72 of mu N r
    at 45 deg). impratio 10 stiffens friction so a braked wheel on a riser creeps 10x less.
    noslip is deliberately absent: MJX ignores it, so the two backends would differ.

    wheel_contact: the tyre's shape against the terrain. "cylinder" is the wheel the
    robot has, a 2 r disc `wheel_width` wide (150 mm overall, Table I); "sphere" is a
    ball of radius r at the wheel's centre, the same contact on ground that is flat
    across the tyre but 2 r wide (230 mm overall), which keeps it out of the 194 mm pipe
    of Fig. 9(e). MJX's JAX collision has no box-cylinder pair: its backend needs "sphere".
    """

    timestep: float = 0.002
    iterations: int = 20
    ls_iterations: int = 20
    solver: str = "newton"
    cone: str = "elliptic"
    impratio: float = 10.0
    integrator: str = "implicitfast"
    wheel_contact: str = "cylinder"

    def __post_init__(self) -> None:
        require_positive(self.timestep, "timestep")
        require(self.timestep <= 0.01, "timestep", f"above 10 ms the wheels tunnel through "
                f"edges, got {self.timestep}")
        for name in ("iterations", "ls_iterations"):
            value = getattr(self, name)
            require(isinstance(value, int) and value >= 1, name,
                    f"must be a positive integer, got {value!r}")
        require(self.solver in _SOLVERS, "solver", f"one of {sorted(_SOLVERS)}, got {self.solver!r}")
        require(self.cone in _CONES, "cone", f"one of {sorted(_CONES)}, got {self.cone!r}")
        require(self.integrator in _INTEGRATORS, "integrator",
                f"one of {sorted(_INTEGRATORS)}, got {self.integrator!r}")
        require_positive(self.impratio, "impratio")
        require(self.wheel_contact in WHEEL_CONTACTS, "wheel_contact",
                f"one of {sorted(WHEEL_CONTACTS)}, got {self.wheel_contact!r}")

    def apply(self, spec: mujoco.MjSpec) -> None:
        opt = spec.option
        opt.timestep = self.timestep
        opt.iterations = self.iterations
        opt.ls_iterations = self.ls_iterations
        opt.solver = _SOLVERS[self.solver]
        opt.cone = _CONES[self.cone]
        opt.impratio = self.impratio
        opt.integrator = _INTEGRATORS[self.integrator]


WHEEL_CONTACTS = {"cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE}
_SOLVERS = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG}
_CONES = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}
_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
