"""Shared fixtures: compiled scenes are cached per session (compiling is the slow part)."""
from __future__ import annotations

import functools

import pytest

from models.robot.design import RobotDesign
from models.scene import Scene, compile_scene
from models.terrain.families import build_terrain


@functools.lru_cache(maxsize=None)
def scene_for(family: str = "flat", **params) -> Scene:
    return compile_scene(RobotDesign(), build_terrain(family, **params))


@pytest.fixture(scope="session")
def flat_scene() -> Scene:
    return scene_for("flat")


def pytest_configure(config):
    """JAX's persistent compilation cache: MJX programs compile in minutes on a CPU."""
    import os

    import jax

    cache = os.path.join(os.path.expanduser("~"), ".cache", "snakesweep", "jax")
    jax.config.update("jax_compilation_cache_dir", cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 2.0)
