"""Hindsight Experience Replay: TorchRL's ``HERReplayBuffer`` with the MDP's goal test.

The replay is a 1-D :class:`~torchrl.data.LazyTensorStorage` of real transitions, and
relabelling happens when a batch is sampled (:class:`~torchrl.data.HERReplayBuffer`): a
fraction ``her_ratio = k / (k + 1)`` of each batch gets a goal that is an achieved goal of
the *same* episode, the ``next`` achieved goal of a step t' of it (Algorithm 1 of the paper
relabels with k goals per transition, the same expected fraction):

- ``future``: t' uniform in [t, T-1] (the same or a later step),
- ``final``: t' = T-1,
- ``episode``: t' uniform in [0, T-1],
- ``none``: no relabelling.

:class:`MDPHERReplayBuffer` makes the relabelled reward *and* termination follow the MDP's
own goal test for the new goal (:func:`mammrl.envs.goal_reached` and
:func:`mammrl.envs.goal_reward`, the functions the environment steps with): TorchRL
recomputes only the reward. It also draws goals with the buffer's generator and finds the
episode of a transition across the storage's wrap-around.

HERReplayBuffer finds episodes from the ``done`` flags of contiguous rows, and the collector
hands over batches (N, F) of N interleaved parallel episodes; :class:`HindsightReplay`
accumulates each env's steps and writes every finished episode contiguously. Every stored
transition keeps its layout (``obstacles``, when the scene draws one per episode: a
relabelled goal keeps its row's layout) and its provenance: ``episode`` (a running id) and
``step`` (t). The replay capacity counts real transitions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import HERReplayBuffer, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.her import HindsightStrategy

from mammrl.envs.transition import goal_reached, goal_reward

__all__ = ["FORMAT", "HERConfig", "HindsightReplay", "MDPHERReplayBuffer", "STRATEGIES"]

STRATEGIES = ("future", "final", "episode", "none")
#: The version of :meth:`HindsightReplay.state_dict`: 2 is TorchRL's HERReplayBuffer of real
#: transitions; the format before it (no ``format`` key) held k relabelled copies of each.
FORMAT = 2
#: The keys of a step that the replay stores, beside the world's (:data:`WORLD_KEYS`).
STEP_KEYS = ("observation", "achieved_goal", "desired_goal", "action")
NEXT_KEYS = ("observation", "achieved_goal", "desired_goal", "reward", "terminated", "truncated", "done")
#: What a step has of the world when the scene has one: the layout, and among moving obstacles
#: their velocities; these and whether the step ended with the arm hit are stored for its next state
WORLD_KEYS = ("obstacles", "obstacle_velocity")
MOVING_NEXT_KEYS = ("obstacles", "obstacle_velocity", "collided")


@dataclass
class HERConfig:
    strategy: str = "future"
    k: int = 4

    def __post_init__(self):
        if self.strategy not in STRATEGIES:
            raise ValueError(f"her.strategy {self.strategy!r} is unknown; expected one of {list(STRATEGIES)}")
        if not (isinstance(self.k, int) and self.k >= 0):
            raise ValueError(f"her.k must be an integer >= 0, got {self.k!r}")

    @property
    def her_ratio(self) -> float:
        """The fraction of a sampled batch that is relabelled: k relabelled per real one."""
        return 0.0 if self.strategy == "none" else self.k / (self.k + 1)


class MDPHERReplayBuffer(HERReplayBuffer):
    """TorchRL's HERReplayBuffer whose relabelled transitions follow the MDP's rules.

    The goal of a relabelled row is the ``("next", "achieved_goal")`` of a step of its
    episode; its reward, ``terminated``, ``truncated`` and ``done`` are the goal test's for
    that goal (reached: reward 0 and terminated; truncated only where the real step hit the
    time limit and the new goal is not reached there). A step that ended with the arm hit by a
    moving obstacle (``("next", "collided")``) keeps its reward and its end for every goal.

    It overrides three private methods of TorchRL 0.15's class (``_sample``,
    ``_get_episode_range``, ``_sample_goal_indices``) because its public arguments cannot
    give what the MDP needs: the goal test's termination and done flags (``reward_fn`` sets
    the reward only), goals drawn with the run's own generator (TorchRL draws from the global
    one), episodes written across the end of a full storage, and reading only the goal column
    of the rows goals come from. ``tests/agents/test_her.py`` pins each of them.
    """

    def __init__(
        self,
        goal_tolerance: float,
        *,
        her_ratio: float,
        strategy: str,
        storage: LazyTensorStorage,
        batch_size: int,
        generator: torch.Generator | None = None,
    ):
        self.goal_tolerance = float(goal_tolerance)
        self._goal_generator = generator
        super().__init__(
            self._reward,
            her_ratio=her_ratio,
            strategy=strategy,
            achieved_goal_key=("next", "achieved_goal"),
            storage=storage,
            batch_size=batch_size,
            generator=generator,
        )

    def _reward(self, td: TensorDictBase) -> torch.Tensor:
        """The reward_fn: the MDP's reward for the goal test on the row's (new) goal."""
        reached = goal_reached(td["next", "achieved_goal"], td["desired_goal"], self.goal_tolerance)
        return goal_reward(reached.unsqueeze(-1), td["next", "reward"].dtype)

    def extend(self, data: TensorDictBase, **kwargs: Any) -> torch.Tensor:
        """Write rows; the episode boundaries are found again at the next sample."""
        index = super().extend(data, **kwargs)
        self._written()
        return index

    def add(self, data: TensorDictBase) -> int:
        """Write one row; the episode boundaries are found again at the next sample."""
        index = super().add(data)
        self._written()
        return index

    def _written(self) -> None:
        """Forget what was read of the storage: TorchRL's key of its episode cache (length,
        cursor, full) is the same again after a whole lap of writes."""
        self._episode_ends_cache, self._last_cache_key = None, (-1, None, False)
        self._goals = None

    def load_state_dict(self, state_dict: dict) -> None:
        super().load_state_dict(state_dict)
        self._goals = None

    def empty(self, empty_write_count: bool = True) -> None:
        super().empty(empty_write_count=empty_write_count)
        self._goals = None

    def _goal_column(self) -> torch.Tensor:
        """The stored achieved goals (a view of the storage), kept until the next write."""
        if getattr(self, "_goals", None) is None:
            self._goals = self._storage[:][self.achieved_goal_key]
        return self._goals

    def _get_episode_range(self, idx: torch.Tensor, episode_ends: torch.Tensor):
        """First and last row of each index's episode, circularly: an episode written across
        the end of a full storage continues at row 0 (its range then leaves [0, n))."""
        n, ends = len(self._storage), episode_ends
        idx = idx.to(ends.device)
        pos = torch.searchsorted(ends, idx)  # the first end at or after idx
        wraps = pos == len(ends)
        end = torch.where(wraps, ends[0] + n, ends[pos.clamp(max=len(ends) - 1)])
        start = torch.where(pos == 0, ends[-1] + 1 - n, ends[(pos - 1).clamp(min=0)] + 1)
        return start, end

    def _sample_goal_indices(self, her_idx, ep_starts, ep_ends, storage_len):
        """The row whose next achieved goal becomes each relabelled row's goal, drawn with the
        buffer's generator (TorchRL's draws from the global one)."""
        her_idx = her_idx.to(ep_starts.device)
        gen = self._goal_generator
        u = torch.rand(len(her_idx), generator=gen, device=gen.device if gen is not None else None)
        u = u.to(ep_starts.device)

        def within(first, last):  # uniform in [first, last]
            return first + torch.minimum((u * (last - first + 1)).long(), last - first)

        if self.strategy == HindsightStrategy.FUTURE:
            goal = within(her_idx, ep_ends)
        elif self.strategy == HindsightStrategy.FINAL:
            goal = ep_ends.clone()
        elif self.strategy == HindsightStrategy.EPISODE:
            goal = within(ep_starts, ep_ends)
        else:
            goal = within(torch.zeros_like(her_idx), torch.full_like(her_idx, storage_len - 1))
        return goal % storage_len

    def _sample(self, batch_size: int) -> tuple[TensorDictBase, dict]:
        """TorchRL's relabelling of the first ``int(n * her_ratio)`` rows, reading only the
        goal key of the rows the goals come from (TorchRL reads whole transitions, 3 times
        the cost of a plain sample), then the goal test's reward and flags for them."""
        self._validate_storage_keys()
        data, info = TensorDictReplayBuffer._sample(self, batch_size)  # the rows, as sampled
        n_her = int(data.shape[0] * self.her_ratio)
        if n_her == 0:
            return data, info
        idx = torch.as_tensor(info["index"], device=self._storage.device)[:n_her]
        starts, ends = self._get_episode_range(idx, self._get_episode_ends(self._storage))
        source = self._sample_goal_indices(idx, starts, ends, len(self._storage))
        goal = self._goal_column()[source.to(self._storage.device)]
        # the sampled rows are copies: the first n_her are rewritten in place, key by key
        nxt = data["next"]
        data["desired_goal"][:n_her] = goal
        nxt["desired_goal"][:n_her] = goal
        reward = self.reward_fn(data[:n_her])
        reached = goal_reached(nxt["achieved_goal"][:n_her], goal, self.goal_tolerance).unsqueeze(-1)
        if "collided" in nxt.keys():  # a hit stays a hit, whatever the goal: its reward, its end
            hit = nxt["collided"][:n_her]
            reward = torch.where(hit, nxt["reward"][:n_her], reward)
            reached = reached & ~hit
        else:
            hit = torch.zeros_like(reached)
        nxt["reward"][:n_her] = reward
        nxt["terminated"][:n_her] = reached | hit
        nxt["truncated"][:n_her] &= ~reached
        nxt["done"][:n_her] = reached | hit | nxt["truncated"][:n_her]
        return data, info


class HindsightReplay:
    """Episode accumulator in front of :class:`MDPHERReplayBuffer`: collector batches in,
    whole episodes written contiguously, relabelled batches out."""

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
        self.buffer = MDPHERReplayBuffer(
            goal_tolerance,
            her_ratio=self.config.her_ratio,
            strategy="future" if self.config.strategy == "none" else self.config.strategy,
            storage=LazyTensorStorage(capacity, device=self.device),
            batch_size=batch_size,
            generator=generator,
        )
        self._pending: TensorDict | None = None
        self._length = torch.zeros(num_envs, dtype=torch.long, device=self.device)
        self.episodes_written = 0
        self.transitions_written = 0

    def __len__(self) -> int:
        return len(self.buffer)

    # ------------------------------------------------------------------ writing

    @staticmethod
    def _keys(step: TensorDictBase) -> list:
        world = [k for k in WORLD_KEYS if k in step.keys()]
        moving = [("next", k) for k in MOVING_NEXT_KEYS] if "obstacle_velocity" in world else []
        return [*STEP_KEYS, *world, *(("next", k) for k in NEXT_KEYS), *moving]

    def _transitions(self, steps: TensorDictBase) -> TensorDict:
        """The stored keys of env steps (any batch shape): a fixed layout is its next state's
        too (moving obstacles have their own next poses), and the next goal is the step's goal."""
        out = steps.select(*self._keys(steps), strict=False)
        if "obstacles" in out.keys() and ("next", "obstacles") not in out.keys(True):
            out["next", "obstacles"] = out["obstacles"]
        if ("next", "desired_goal") not in out.keys(True):
            out["next", "desired_goal"] = out["desired_goal"]
        missing = [k for k in self._keys(steps) if k not in out.keys(True)]
        if missing:
            raise KeyError(f"a replay transition needs the keys {missing}, which the steps lack")
        return out

    def extend(self, batch: TensorDictBase) -> list[dict[str, torch.Tensor]]:
        """Take a collector batch (N, F) in time order; returns per-step stats of the episodes
        that ended in it (success, reward sum, length, path length) as tensors."""
        if batch.batch_size[0] != self.num_envs:
            raise ValueError(f"expected a batch of shape ({self.num_envs}, F), got {tuple(batch.batch_size)}")
        batch = batch.to(self.device)
        finished = []
        rows = torch.arange(self.num_envs, device=self.device)
        for f in range(batch.batch_size[1]):
            step = self._transitions(batch[:, f])
            if self._pending is None:
                self._pending = step.unsqueeze(1).expand(self.num_envs, self.max_steps).clone().zero_()
            pos = self._length.clamp(max=self.max_steps - 1)
            self._pending[rows, pos] = step
            self._length += 1
            done = step["next", "done"].reshape(-1) | (self._length >= self.max_steps)
            if done.any():
                ended = torch.nonzero(done).flatten()
                raw = batch[:, f]
                finished.append(
                    {
                        # reached the goal: among moving obstacles a hit also terminates
                        "success": (
                            raw["next", "success"]
                            if ("next", "success") in raw.keys(True)
                            else step["next", "terminated"]
                        )
                        .reshape(-1)[ended]
                        .clone(),
                        # the episode's return: pending rows past its length are 0
                        "reward": self._pending["next", "reward"][ended].reshape(len(ended), -1).sum(-1),
                        "length": self._length[ended].clone(),
                        "path_length": raw["next", "path_length"].reshape(-1)[ended].clone()
                        if ("next", "path_length") in raw.keys(True)
                        else torch.zeros(len(ended), device=self.device),
                    }
                )
                self.add_episodes(self._pending[ended], self._length[ended])
                self._pending[ended] = 0
                self._length[ended] = 0
        return finished

    def add_episodes(self, episodes: TensorDictBase, length: torch.Tensor) -> None:
        """Write whole episodes, each contiguously: ``episodes`` (E, T) env steps in the
        collector's layout (``observation``, ..., ``("next", "reward")``, ...), ``length``
        (E,) the steps of each that count (e.g. demonstrations from a classical planner); the
        last of each must be ``done``, which is where HERReplayBuffer finds the episode's end."""
        episodes, length = self._transitions(episodes.to(self.device)), length.to(self.device)
        e, t_max = episodes.shape[:2]
        if e == 0:
            return
        if not ((length >= 1) & (length <= t_max)).all():
            raise ValueError(f"episode lengths must be in [1, {t_max}], got {length.tolist()}")
        rows = torch.arange(e, device=self.device)
        if not episodes["next", "done"].reshape(e, t_max)[rows, length - 1].all():
            raise ValueError("the last step of every episode written to the replay must be done")
        steps = torch.arange(t_max, device=self.device).expand(e, t_max)
        episodes["episode"] = (self.episodes_written + rows).unsqueeze(-1).expand(e, t_max)
        episodes["step"] = steps
        data = episodes[steps < length.unsqueeze(-1)]  # row-major: episode after episode
        self.buffer.extend(data)
        self.episodes_written += e
        self.transitions_written += len(data)

    # ------------------------------------------------------------------ reading

    def sample(self, batch_size: int | None = None) -> TensorDictBase:
        return self.buffer.sample(batch_size)

    def state_dict(self) -> dict:
        buffer = self.buffer.state_dict()
        buffer["_rng"] = None  # the generator is the run's HER stream, saved with its other streams
        return {
            "format": FORMAT,
            "buffer": buffer,
            "episodes_written": self.episodes_written,
            "transitions_written": self.transitions_written,
        }

    def load_state_dict(self, state: dict) -> None:
        if state.get("format") != FORMAT:
            raise ValueError(f"replay state format {state.get('format')!r}, expected {FORMAT}")
        self.buffer.load_state_dict(dict(state["buffer"]))
        self.episodes_written = int(state["episodes_written"])
        self.transitions_written = int(state["transitions_written"])
