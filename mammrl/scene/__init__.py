"""Scenes: geometry, kinematics and collision checking of m arms with n joints each."""

from mammrl.scene.scene import Scene, load_scene
from mammrl.scene.spec import (
    SceneError,
    SceneSpec,
    available_arm_types,
    available_scenes,
    load_scene_config,
    load_scene_spec,
    parse_scene_spec,
    scene_differences,
)

__all__ = [
    "Scene",
    "SceneError",
    "SceneSpec",
    "available_arm_types",
    "available_scenes",
    "load_scene",
    "load_scene_config",
    "load_scene_spec",
    "parse_scene_spec",
    "scene_differences",
]
