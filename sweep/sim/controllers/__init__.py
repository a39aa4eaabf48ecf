"""The controllers a study can name, each one module declaring its keys, defaults and
params: `REGISTRY[kind]`."""
from __future__ import annotations

from typing import Any, Mapping

from models.robot.design import RobotDesign
from models.terrain.base import Terrain
from sweep.sim.controllers import ftl, shift
from sweep.sim.controllers.base import Controller, Key
from sweep.sim.episode import ControllerDef

REGISTRY: dict[str, Controller] = {c.name: c for c in (ftl.CONTROLLER, shift.CONTROLLER)}

__all__ = ["REGISTRY", "Controller", "Key", "controller_for"]


def controller_for(kind: str, design: RobotDesign, terrain: Terrain, cfg: Mapping[str, Any],
                   control_dt: float) -> tuple[ControllerDef, Any]:
    """(the controller's pure functions, its params for this instance)."""
    if kind not in REGISTRY:
        raise ValueError(f"unknown controller kind {kind!r}; known {sorted(REGISTRY)}")
    c = REGISTRY[kind]
    return c.definition, c.params(design, terrain, cfg, control_dt)
