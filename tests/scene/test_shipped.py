"""The scenes the tests run on are the ones the package ships."""

from mammrl.scene import available_scenes
from tests.conftest import SCENES


def test_shipped_scenes_are_listed():
    assert set(SCENES) <= set(available_scenes()), f"shipped: {available_scenes()}"
