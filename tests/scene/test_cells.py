"""A family's cells as rows of one template scene, against each cell built as a scene of its own."""

import numpy as np
import pytest
import torch

from mammrl.scene import LayoutError, Scene, load_family, parse_scene_spec
from mammrl.scene.cells import CellScene


@pytest.fixture(scope="module")
def family():
    return load_family("workcells")


@pytest.fixture(scope="module")
def template(family):
    return CellScene(family, dtype=torch.float64)


@pytest.fixture(scope="module")
def cells(family):
    """Drawn cells of every arm count, as parsed scene specs."""
    drawn = family.sample(40, seed=1)
    return [parse_scene_spec(c, c["name"]) for c in drawn]


def test_a_cells_rows_decode_to_the_same_cell(template, cells):
    """Encode then decode: the same arms and boxes, moved so that the bases' mean is the origin,
    and the same collisions for every configuration of its own joints."""
    counts = sorted({len(c.arms) for c in cells})
    assert counts == [2, 3, 4, 5, 6]
    g = torch.Generator().manual_seed(0)
    for spec in cells[:8]:
        rows = template.cells.encode(spec)
        back = template.cells.decode(rows)
        assert len(back.arms) == len(spec.arms)
        shift = np.mean([a.pos for a in spec.arms], axis=0) * [1, 1, 0]
        for a, b in zip(spec.arms, back.arms, strict=True):
            np.testing.assert_allclose(np.asarray(b.pos), np.asarray(a.pos) - shift, atol=1e-12)
            np.testing.assert_allclose(np.asarray(b.rot), np.asarray(a.rot), atol=1e-12)
        own, again = Scene(spec, dtype=torch.float64), Scene(back, dtype=torch.float64)
        q = own.sample_uniform(500, g)
        assert torch.equal(own.in_collision(q), again.in_collision(q)), spec.name


def test_the_template_decides_each_row_in_its_cell(template, cells):
    """Configurations of the template's 18 joints, each in one of 40 cells of 2 to 6 arms: the
    template's check equals the cell's own scene on the joints of the arms that are there,
    whatever the empty slots' joints."""
    g = torch.Generator().manual_seed(1)
    n = 4000
    rows = torch.tensor(np.stack([template.cells.encode(c) for c in cells]))
    which = torch.arange(n) % len(cells)
    q = template.sample_uniform(n, g)
    got = template.in_collision(q, obstacles=rows[which])
    mask = template.cells.joint_mask(rows)
    for i, spec in enumerate(cells):
        own = template.cell_scene(rows[i])
        mine = which == i
        expected = own.in_collision(q[mine][:, mask[i]])
        assert torch.equal(got[mine], expected), spec.name
        assert torch.equal(expected, Scene(spec, dtype=torch.float64).in_collision(q[mine][:, mask[i]]))
    assert 0.05 < got.float().mean() < 0.95
    valid = template.is_valid(q, obstacles=rows[which])
    assert torch.equal(valid, ~got & template.within_limits(q))


def test_the_joint_mask_holds_the_arms_that_are_there(template, cells):
    rows = torch.tensor(np.stack([template.cells.encode(c) for c in cells]))
    mask = template.cells.joint_mask(rows)
    assert mask.shape == (len(cells), 18)
    assert mask.sum(-1).tolist() == [3 * len(c.arms) for c in cells]
    assert all(bool(m[: 3 * len(c.arms)].all()) for m, c in zip(mask, cells, strict=True))


@pytest.mark.parametrize(
    "change,message",
    [
        (lambda r: r[:, :4], r"must have shape \(10, 9\)"),
        (lambda r: r.__setitem__((0, 7, 2), float("nan")) or r, "cells \\[0\\] contain NaN"),
        (lambda r: r.__setitem__((0, 0, 4), 0.5) or r, "cells \\[0\\] are malformed"),
        (lambda r: r.__setitem__((0, slice(0, 6), slice(3, 6)), 0.0) or r, "at least one arm"),
        (lambda r: r.__setitem__((0, 6, 3), -0.1) or r, "box slot has sizes > 0"),
    ],
)
def test_malformed_cells_are_refused_naming_the_format(template, cells, change, message):
    rows = torch.tensor(template.cells.encode(cells[0]))[None].clone()
    with pytest.raises(LayoutError, match=message):
        template.in_collision(template.sample_uniform(1), obstacles=change(rows))


def test_a_cell_of_another_arm_type_or_too_many_boxes_is_refused(template):
    from mammrl.scene import load_scene

    with pytest.raises(LayoutError, match=r"not of the family's arm type 'omx3'"):
        template.cells.encode(load_scene("dual_ur5e").spec)
    with pytest.raises(LayoutError, match="randomised|fixed"):
        template.cells.encode(load_scene("dual_arm_layouts").spec)
    assert template.cells.encode(load_scene("hex_arm").spec)[:6, 3].tolist() == [1.0] * 6


def test_a_narrowed_family_keeps_its_own_nominal_cell_only_while_it_is_a_member():
    """A curriculum stage of 2 or 3 arms: the file's five-arm cell does not fit its template,
    so a reset without cells uses the family's first drawn cell."""
    from mammrl.scene import load_scene_config, scene_from_config

    data = load_scene_config("workcells")
    full = scene_from_config(data)
    assert full.cells.nominal[: full.cells.num_arms, 3].sum() == 5
    data["cell"]["arms"] = [2, 3]
    narrow = scene_from_config(data)
    assert narrow.cells.num_arms == 3 and 2 <= narrow.cells.nominal[:3, 3].sum() <= 3
    assert not narrow.cells.check(narrow.cells.nominal)[1].any()
