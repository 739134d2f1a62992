"""The torch kernel with each configuration's own arm bases (a batch of cells of one
family) against each of those cells built as a scene of its own."""

import dataclasses

import numpy as np
import pytest
import torch

from mammrl.scene import Scene, load_scene
from tests.scene.test_kinematics import _moved


def _bases(specs, cell):
    """Each row's bases, batch-last: rotations (m, 3, 3, B), positions (m, 3, B)."""
    rot = torch.tensor(np.array([[a.rot for a in s.arms] for s in specs]))[cell]
    pos = torch.tensor(np.array([[a.pos for a in s.arms] for s in specs]))[cell]
    return rot.permute(1, 2, 3, 0), pos.permute(1, 2, 0)


def _closer(spec, factor):
    """The spec with every base pulled towards the origin by ``factor`` (arms that now meet)."""
    arms = [dataclasses.replace(a, pos=(a.pos[0] * factor, a.pos[1] * factor, a.pos[2])) for a in spec.arms]
    return dataclasses.replace(spec, arms=tuple(arms))


@pytest.mark.parametrize("name", ["triple_arm", "dual_arm"])
def test_collision_with_bases_per_row_is_each_cells_own(name):
    """Moved, turned and crowded bases (arms closer than the scene's culling assumed): the
    kernel given each row's bases decides every configuration as its own cell does, inside
    and outside the limits."""
    template = load_scene(name, dtype=torch.float64)
    g = torch.Generator().manual_seed(5)
    specs = [template.spec, _moved(template.spec, g), _moved(_closer(template.spec, 0.7), g)]
    cells = [Scene(s, dtype=torch.float64) for s in specs]
    n = 3000
    q = template.sample_uniform(n, g)
    q[:50] += 0.3  # some outside the limits: those rows test every pair
    cell = torch.arange(n) % 3
    kernel = template._kernel
    lay = kernel.layout_geometry(None, _bases(specs, cell))
    assert not lay.blocked.any()
    got = kernel.collide(q, lay=lay)
    for i, own in enumerate(cells):
        rows = cell == i
        assert torch.equal(got[rows], own.in_collision(q[rows])), i
    crowded = cell == 2
    assert got[crowded].float().mean() > cells[0].in_collision(q[crowded]).float().mean() + 0.02
    assert torch.equal(kernel.all_pairs(q, lay).any(0), got)
    # inflated moving boxes (a certified check) too
    margin = 0.02 * torch.rand(kernel.num_moving, n, generator=g, dtype=torch.float64)
    inflated = kernel.collide(q, margin=margin, lay=lay)
    assert inflated.sum() > got.sum()
    for i, own in enumerate(cells):
        rows = cell == i
        assert torch.equal(inflated[rows], own._kernel.collide(q[rows], margin=margin[:, rows])), i


def test_a_base_moved_into_an_obstacle_blocks_its_row():
    """A row whose base stands on the post collides for every configuration, as its cell is
    refused on its own; the other rows are unaffected."""
    template = load_scene("triple_arm", dtype=torch.float64)
    post = next(o for o in template.spec.obstacles if o.name != "floor")
    arms = list(template.spec.arms)
    arms[0] = dataclasses.replace(arms[0], pos=(post.center[0] + 0.02, post.center[1], 0.0))
    on_post = dataclasses.replace(template.spec, arms=tuple(arms))
    with pytest.raises(Exception, match="in collision for every q"):
        Scene(on_post)
    q = template.sample_uniform(10, torch.Generator().manual_seed(0))
    cell = torch.tensor([0, 1] * 5)
    lay = template._kernel.layout_geometry(None, _bases([template.spec, on_post], cell))
    assert lay.blocked.tolist() == [False, True] * 5
    got = template._kernel.collide(q, lay=lay)
    assert got[1::2].all() and torch.equal(got[::2], template.in_collision(q[::2]))


def test_bases_and_a_layout_in_one_row():
    """A layout scene: each row its own obstacles and its own bases, against the fixed cell of
    that layout with those bases."""
    template = load_scene("dual_arm_layouts", dtype=torch.float64)
    g = torch.Generator().manual_seed(2)
    layouts = template.sample_layouts(4, generator=g)
    specs = [_moved(template.spec, g) for _ in range(4)]
    n = 2000
    q = template.sample_uniform(n, g)
    cell = torch.arange(n) % 4
    lay = template._kernel.layout_geometry(torch.tensor(layouts)[cell], _bases(specs, cell))
    got = template._kernel.collide(q, lay=lay)
    for i in range(4):
        own = Scene(specs[i], dtype=torch.float64).with_obstacles(layouts[i])
        rows = cell == i
        assert torch.equal(got[rows], own.in_collision(q[rows])), i
