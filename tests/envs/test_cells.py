"""The MDP on a family's template: a cell per episode, the empty arm slots' joints still, and
every move decided as in that cell's own scene."""

import numpy as np
import pytest
import torch

from mammrl.envs import EnvConfig, MAMEnv
from mammrl.envs.transition import move_valid, project
from mammrl.scene.cells import load_cell_scene


@pytest.fixture(scope="module")
def template():
    return load_cell_scene("workcells")


def test_each_episode_draws_a_member_cell_and_a_query_valid_in_it(template):
    env = MAMEnv(template, 12, EnvConfig.from_file(), seed=0)
    td = env.reset()
    rows = td["obstacles"].double()
    _, outside = template.cells.check(rows)
    assert not outside.any()
    mask = template.cells.joint_mask(rows)
    mid = (template.joint_low + template.joint_high) / 2
    start, goal = td["observation"], td["desired_goal"]
    for i in range(12):
        own = template.cell_scene(rows[i])
        assert bool(own.is_valid(start[i][mask[i]]).all()) and bool(own.is_valid(goal[i][mask[i]]).all())
        torch.testing.assert_close(start[i][~mask[i]], mid[~mask[i]])
        torch.testing.assert_close(goal[i][~mask[i]], mid[~mask[i]])
    assert len({int(m.sum()) for m in mask}) > 1  # cells of several arm counts


def test_a_step_moves_the_cells_arms_only_by_the_mdps_rule(template):
    """q' = q + alpha * project(a on the cell's joints) where the move is valid in the cell's own
    scene, else q; the empty slots' joints never move, whatever their actions."""
    cfg = EnvConfig.from_file().replace(noise_std=0.0)
    env = MAMEnv(template, 12, cfg, seed=1)
    td = env.reset()
    g = torch.Generator().manual_seed(0)
    moved = 0
    for _ in range(4):
        q, rows = td["observation"].clone(), td["obstacles"].double()
        a = torch.rand(q.shape, generator=g) * 4 - 2
        td["action"] = a
        nxt = env.step(td)["next"]
        mask = template.cells.joint_mask(rows)
        for i in range(12):
            own = template.cell_scene(rows[i])
            qi = q[i][mask[i]][None]
            q_hat = qi + cfg.alpha * project(a[i][mask[i]][None])
            ok = bool(move_valid(own, qi, q_hat, cfg.substeps, cfg.exact_check_step)[0])
            expected = q_hat[0] if ok else qi[0]
            torch.testing.assert_close(nxt["observation"][i][mask[i]], expected)
            assert torch.equal(nxt["observation"][i][~mask[i]], q[i][~mask[i]])
            assert bool(nxt["blocked"][i]) == (not ok)
            moved += ok
        td = nxt
    assert 0 < moved < 48
    np.testing.assert_array_equal(td["obstacles"].numpy(), rows.float().numpy())  # a cell per episode
