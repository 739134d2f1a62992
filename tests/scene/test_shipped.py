"""The scenes the tests run on are the ones the package ships."""

from mammrl.scene import available_scenes
from tests.conftest import SCENES


def test_shipped_scenes_are_listed():
    # equal, not a subset: a newly shipped scene must join the tests parametrised over SCENES
    assert sorted(SCENES) == sorted(available_scenes())
