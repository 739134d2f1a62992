"""Scenes: geometry, kinematics and collision checking of m arms with n joints each."""

from mammrl.scene.cells import CellScene, CellSpace, load_cell_scene, scene_from_config
from mammrl.scene.layouts import LayoutError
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
from mammrl.scene.workcells import WorkcellError, WorkcellFamily, load_family, sample_workcells

__all__ = [
    "CellScene",
    "CellSpace",
    "LayoutError",
    "Scene",
    "SceneError",
    "WorkcellError",
    "WorkcellFamily",
    "SceneSpec",
    "available_arm_types",
    "available_scenes",
    "load_cell_scene",
    "load_family",
    "load_scene",
    "load_scene_config",
    "load_scene_spec",
    "parse_scene_spec",
    "sample_workcells",
    "scene_from_config",
    "scene_differences",
]
