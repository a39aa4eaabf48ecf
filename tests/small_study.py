"""Study text for tests: a 3-module, 3 kg robot driving straight at 0.25 m/s on a grid of
terrain values for 1 s, unless a test says otherwise (what it says is what it tests)."""
from __future__ import annotations

from typing import Any

from sweep.run.runner import MJX_WHEEL_CONTACT
from toml_text import dumps


def small_study(name: str, seed: int, terrain: dict[str, Any], *, trials: int = 1,
                study: dict | None = None, design: dict | None = None,
                controller: dict | None = None, episode: dict | None = None,
                randomize: dict | None = None, physics: dict | None = None) -> str:
    raw = {"study": {"name": name, "seed": seed, "sampling": "grid", "trials": trials,
                     **(study or {})},
           "design": {"n_modules": 3, "total_mass": 3.0, **(design or {})},
           "terrain": terrain,
           "controller": {"kind": "ftl", "operator": "straight", "speed": 0.25,
                          **(controller or {})},
           "episode": {"duration": 1.0, "control_dt": 0.02, **(episode or {})}}
    if randomize:
        raw["randomize"] = randomize
    if physics:
        raw["physics"] = physics
    return dumps(raw)


SPHERES = {"wheel_contact": MJX_WHEEL_CONTACT}  # the wheel contact MJX's JAX collision supports
FRICTION = {"friction_scale": {"distribution": "uniform", "min": 0.8, "max": 1.2}}
