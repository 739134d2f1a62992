"""Hindsight Experience Replay as an episode-level writer in front of a TorchRL replay buffer.

The collector hands over batches of shape (N, F): F steps of N parallel episodes. Each
env's steps are appended to its own pending episode; when an episode ends (terminated or
truncated) its T transitions are written to the replay buffer together with ``k``
relabelled copies of each (Algorithm 1 of the paper relabels at episode end too). A
relabelled transition at step t gets a goal that is an achieved goal of the *same*
episode, taken after step t' (the ``next`` achieved goal of step t'):

- ``future``: t' uniform in [t, T-1] (the same or a later step),
- ``final``: t' = T-1,
- ``episode``: t' uniform in [0, T-1],

and its reward and termination come from the MDP's own goal test for the new goal
(:func:`mammrl.envs.goal_reached` and :func:`mammrl.envs.goal_reward`, the functions the
environment steps with): reward 0 and terminated when reached, else -1.

Every stored transition carries its provenance: ``episode`` (a running id), ``step`` (t)
and ``goal_step`` (t', or -1 for the original goal). The replay capacity counts stored
transitions, real and relabelled.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler

from mammrl.envs.mammdp import goal_reached, goal_reward

__all__ = ["HERConfig", "HindsightReplay", "STRATEGIES"]

STRATEGIES = ("future", "final", "episode", "none")
_FIELDS = ("observation", "achieved_goal", "desired_goal", "action")
_NEXT_FIELDS = ("observation", "achieved_goal", "reward", "terminated", "truncated")


@dataclass
class HERConfig:
    strategy: str = "future"
    k: int = 4

    def __post_init__(self):
        if self.strategy not in STRATEGIES:
            raise ValueError(f"her.strategy {self.strategy!r} is unknown; expected one of {list(STRATEGIES)}")
        if not (isinstance(self.k, int) and self.k >= 0):
            raise ValueError(f"her.k must be an integer >= 0, got {self.k!r}")


class HindsightReplay:
    """Episode accumulator + relabelling + a flat replay buffer of transitions."""

    def __init__(
        self,
        num_envs: int,
        max_steps: int,
        goal_tolerance: float,
        capacity: int,
        batch_size: int,
        config: HERConfig | None = None,
        device: torch.device | str = "cpu",
        generator: torch.Generator | None = None,
    ):
        self.config = config or HERConfig()
        self.num_envs, self.max_steps, self.tol = num_envs, max_steps, float(goal_tolerance)
        self.device = torch.device(device)
        self.generator = generator
        self.buffer = ReplayBuffer(
            storage=LazyTensorStorage(capacity, device=self.device),
            sampler=RandomSampler(),
            batch_size=batch_size,
        )
        self._pending: TensorDict | None = None
        self._length = torch.zeros(num_envs, dtype=torch.long, device=self.device)
        self.episodes_written = 0
        self.transitions_written = 0

    def __len__(self) -> int:
        return len(self.buffer)

    # ------------------------------------------------------------------ writing

    def _allocate(self, step: TensorDictBase) -> None:
        n, t = self.num_envs, self.max_steps
        self._fields = _FIELDS + (("obstacles",) if "obstacles" in step.keys() else ())
        fields = {
            k: torch.zeros(n, t, *step[k].shape[1:], dtype=step[k].dtype, device=self.device)
            for k in self._fields
        }
        for k in _NEXT_FIELDS:
            v = step["next", k]
            fields[f"next_{k}"] = torch.zeros(n, t, *v.shape[1:], dtype=v.dtype, device=self.device)
        self._pending = TensorDict(fields, batch_size=[n, t], device=self.device)

    def extend(self, batch: TensorDictBase) -> list[dict[str, torch.Tensor]]:
        """Take a collector batch (N, F) in time order; returns per-step stats of the episodes
        that ended in it (success, reward sum, length, path length) as tensors."""
        if batch.batch_size[0] != self.num_envs:
            raise ValueError(f"expected a batch of shape ({self.num_envs}, F), got {tuple(batch.batch_size)}")
        batch = batch.to(self.device)
        finished = []
        rows = torch.arange(self.num_envs, device=self.device)
        for f in range(batch.batch_size[1]):
            step = batch[:, f]
            if self._pending is None:
                self._allocate(step)
            pos = self._length.clamp(max=self.max_steps - 1)
            for k in self._fields:
                self._pending[k][rows, pos] = step[k]
            for k in _NEXT_FIELDS:
                self._pending[f"next_{k}"][rows, pos] = step["next", k]
            self._length += 1
            done = step["next", "done"].reshape(-1) | (self._length >= self.max_steps)
            if done.any():
                ended = torch.nonzero(done).flatten()
                finished.append(
                    {
                        "success": step["next", "terminated"].reshape(-1)[ended].clone(),
                        # the episode's return: pending rows past its length are 0
                        "reward": self._pending["next_reward"][ended].reshape(len(ended), -1).sum(-1),
                        "length": self._length[ended].clone(),
                        "path_length": step["next", "path_length"].reshape(-1)[ended].clone()
                        if ("next", "path_length") in step.keys(True)
                        else torch.zeros(len(ended), device=self.device),
                    }
                )
                self._flush(ended)
        return finished

    def _flush(self, rows: torch.Tensor) -> None:
        """Write the finished episodes of ``rows`` (real and relabelled) and clear them."""
        self.add_episodes(self._pending[rows], self._length[rows])
        self._pending[rows] = 0
        self._length[rows] = 0

    def add_episodes(self, ep: TensorDictBase, length: torch.Tensor) -> None:
        """Write whole episodes, real and relabelled: ``ep`` (E, max_steps) with the flat keys
        of a pending episode (``observation``, ..., ``next_reward``, ...), ``length`` (E,) the
        steps of each that count (e.g. demonstrations from a classical planner)."""
        ep, length = ep.to(self.device), length.to(self.device)
        e, t_max = len(length), self.max_steps
        steps = torch.arange(t_max, device=self.device).expand(e, t_max)
        valid = steps < length.unsqueeze(-1)
        ids = self.episodes_written + torch.arange(e, device=self.device)
        self.episodes_written += e

        parts = [self._transitions(ep, valid, ids, steps, goal_step=None)]
        cfg = self.config
        if cfg.strategy != "none" and cfg.k > 0:
            for _ in range(cfg.k):
                parts.append(
                    self._transitions(ep, valid, ids, steps, goal_step=self._goal_steps(length, steps))
                )
        data = torch.cat(parts)
        self.buffer.extend(data)
        self.transitions_written += len(data)

    def _goal_steps(self, length: torch.Tensor, steps: torch.Tensor) -> torch.Tensor:
        """(E, T) the step t' whose next achieved goal becomes the goal of step t."""
        last = (length - 1).unsqueeze(-1)
        u = torch.rand(steps.shape, generator=self.generator, device=self.device)
        if self.config.strategy == "final":
            return last.expand_as(steps)
        if self.config.strategy == "episode":
            return torch.minimum((u * (last + 1)).long(), last)
        span = (last - steps + 1).clamp(min=1)  # future: t' in [t, T-1]
        return torch.minimum(steps + (u * span).long(), last)

    def _transitions(self, ep, valid, ids, steps, goal_step) -> TensorDict:
        e, t_max = valid.shape
        if goal_step is None:
            goal = ep["desired_goal"]
            reward, terminated = ep["next_reward"], ep["next_terminated"]
            gstep = torch.full((e, t_max), -1, dtype=torch.long, device=self.device)
        else:
            goal = torch.gather(
                ep["next_achieved_goal"], 1, goal_step.unsqueeze(-1).expand_as(ep["next_achieved_goal"])
            )
            terminated = goal_reached(ep["next_achieved_goal"], goal, self.tol).unsqueeze(-1)
            reward = goal_reward(terminated, ep["next_reward"].dtype)
            gstep = goal_step
        truncated = ep["next_truncated"] & ~terminated
        layout = {"obstacles": ep["obstacles"]} if "obstacles" in ep.keys() else {}
        out = TensorDict(
            {
                "observation": ep["observation"],
                "achieved_goal": ep["achieved_goal"],
                "desired_goal": goal,
                "action": ep["action"],
                "episode": ids.unsqueeze(-1).expand(e, t_max),
                "step": steps,
                "goal_step": gstep,
                **layout,  # an episode keeps its layout: the next state's is the same
                "next": {
                    **layout,
                    "observation": ep["next_observation"],
                    "achieved_goal": ep["next_achieved_goal"],
                    "desired_goal": goal,
                    "reward": reward,
                    "terminated": terminated,
                    "truncated": truncated,
                    "done": terminated | truncated,
                },
            },
            batch_size=[e, t_max],
            device=self.device,
        )
        return out[valid]

    # ------------------------------------------------------------------ reading

    def sample(self, batch_size: int | None = None) -> TensorDictBase:
        return self.buffer.sample(batch_size)

    def state_dict(self) -> dict:
        return {
            "buffer": self.buffer.state_dict(),
            "episodes_written": self.episodes_written,
            "transitions_written": self.transitions_written,
        }

    def load_state_dict(self, state: dict) -> None:
        self.buffer.load_state_dict(state["buffer"])
        self.episodes_written = int(state["episodes_written"])
        self.transitions_written = int(state["transitions_written"])
