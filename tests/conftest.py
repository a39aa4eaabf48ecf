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
