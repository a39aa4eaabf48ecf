"""What a controller a study can name declares: its study keys, their defaults, and how an
instance (design, terrain, the study's [controller] table) becomes its params."""
from __future__ import annotations

import dataclasses
from typing import Any, Callable, Mapping

import jax.numpy as jnp

from controller_jax.types import Geometry
from models.robot.design import RobotDesign
from models.terrain.base import Terrain
from sweep.sim.episode import ControllerDef


@dataclasses.dataclass(frozen=True)
class Key:
    """One study key: the name it has inside (SI), its value type, its limit and options."""

    name: str  # SI name (RobotDesign field, family parameter, controller field)
    vtype: str  # float | int | bool | str | tuple
    limit: str = "any"  # any | positive | nonnegative | fraction
    options: tuple[str, ...] | None = None
    sweep: bool = True  # may take lists, ranges and distributions
    dist: bool = True  # may take a distribution (randomize: the only non-scalar form)


ParamsFrom = Callable[[RobotDesign, Terrain, Mapping[str, Any], float], Any]


@dataclasses.dataclass(frozen=True)
class Controller:
    """A controller as a study names it. `keys`: study key -> Key (the only declaration of
    what the [controller] table may set); `defaults`: SI name -> value for the keys whose
    default is a constant (the others are derived from the design or terrain in
    `params_from`)."""

    definition: ControllerDef
    keys: Mapping[str, Key]
    defaults: Mapping[str, Any]
    params_from: ParamsFrom  # (design, terrain, cfg with defaults filled, control_dt)

    def __post_init__(self) -> None:
        names = {k.name for k in self.keys.values()}
        stray = set(self.defaults) - names
        if stray:
            raise ValueError(f"{self.name}: defaults for undeclared keys {sorted(stray)}")

    @property
    def name(self) -> str:
        return self.definition.name

    def params(self, design: RobotDesign, terrain: Terrain, cfg: Mapping[str, Any],
               control_dt: float) -> Any:
        """The params pytree for one instance; `cfg` holds SI names (the study's keys)."""
        names = {k.name for k in self.keys.values()}
        unknown = set(cfg) - names - {"kind"}
        if unknown:
            raise ValueError(f"unknown {self.name} controller keys {sorted(unknown)}; "
                             f"known {sorted(names)}")
        given = {k: v for k, v in cfg.items() if k != "kind"}
        return self.params_from(design, terrain, {**self.defaults, **given}, control_dt)


def geometry(design: RobotDesign) -> Geometry:
    f = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    return Geometry(link_length=f(design.link_length), wheel_radius=f(design.wheel_radius),
                    wheel_offset=f(design.track_width / 2), yaw_limit=f(design.yaw_limit),
                    pitch_limit=f(design.pitch_limit), n_modules=design.n_modules)
