"""The learned planner: roll out a trained actor's deterministic action (the paper's Fig. 9).

From (q_init, q_goal) the actor outputs its mean action, the environment applies it (with
its noise: the measurement is the next state) and the loop repeats until the goal test
holds (||q - q_goal|| <= eta * alpha) or T steps pass. The exact goal is appended, and
every segment of the path, appended one included, is validated at ``validate_step``
spacing with ``scene.segment_valid``: a path that fails is a failure, never a success.

Options change the procedure; each is off by default (the paper's procedure) and on in
the fast preset (docs/planning.md; ``python -m mammrl.bench planner`` measures each):

- ``attempts=k``: also k - 1 rollouts that may sample the policy; the shortest valid path
  wins. With ``sampling="stuck"`` (the default) such a rollout follows the mean action and
  samples only while it is stuck: its last move was refused, or ``patience`` steps have
  passed without a new closest approach to the goal. The deterministic policy of a state
  it cannot leave repeats forever (a refused move leaves the state, and so the action,
  unchanged); sampling there escapes it while the rest of the path keeps the mean's
  quality. ``sampling="always"`` samples every action. A sampled action is the mean action
  plus Gaussian noise of std ``action_noise``, clipped to the box; with ``action_noise=None``
  (the default) a stochastic actor (SAC's) samples its own distribution instead and a
  deterministic one (TD3's) takes noise of std 0.2. A learned temperature can shrink SAC's
  own distribution until its samples cannot leave an obstacle: a fixed noise escapes.
- ``final_approach``: once the goal is within one action's reach (||q_goal - q|| <= alpha)
  and the straight segment to it is valid, the action is (q_goal - q) / alpha, which lands
  on the goal: the policy was trained to reach a ball of radius eta * alpha, and near the
  goal it circles it with alpha-long steps.
- ``exact_moves``: the planning environment checks each move at ``validate_step`` spacing
  rather than at its ``substeps`` points, so a move that clips an obstacle between two
  points is refused during the rollout (the robot stays) instead of failing validation.
- ``fallback="rrt_connect"`` (or another name of :data:`~mammrl.planners.ompl.OMPL_PLANNERS`):
  a query that no learned rollout solves goes to that OMPL planner (the project's checker,
  certified motion validation at ``validate_step``, OMPL's simplification), in its own layout,
  within ``fallback_time_limit`` seconds; ``PlanResult.planner`` records who answered each
  query. With ``fallback_from="approach"`` (the default) the search starts from every point
  of the learned rollouts' closest approach to the goal (the compiled rollout's path from the
  start to the point nearest the goal, its moves certified), and the path it finds continues
  that approach from the point it starts at; ``"start"``: from the query's start alone. Off
  in the paper's procedure, on by default in :meth:`PolicyPlanner.from_run` (and so
  ``python -m mammrl.plan`` and the evaluation).

Every query draws from its own random stream (:func:`~mammrl.problem.sampling.query_keys`:
the seed and the query's own start, goal and layout), one sub-stream per attempt, for the
transition noise and for the samples, and the network computes every row in blocks of a
fixed size (``ROW_BLOCK``), so that its numbers do not depend on how many rows it is given:
a query gets the same path planned alone, in any batch and in any order, and on every call.
The global random state is left as it was.

By default (``rollout="compiled"``) a query's whole procedure, rollouts, validation and
shortcut, runs in one compiled kernel (:mod:`mammrl.planners.compiled`) where the actor is an
MLP it computes (SAC's or TD3's) and the scene has its compiled checker on a CPU; else, and
with ``rollout="fast"``, rollouts run on plain tensors: the actor's network without
TensorDicts, the MDP's step rules of :class:`~mammrl.envs.MAMEnv` with the same noise
stream, moves checked by the scene's compiled checker, and finished rows left alone.
``rollout="env"`` steps the TorchRL environment itself (the training interface); all three give
the same paths (``tests/planners/test_policy.py``, ``tests/planners/test_compiled.py``: the
compiled network's float32 sums to rounding). Of a query's candidate paths only the
shortest ones are validated, in order of length, until one passes: the same answer as
validating them all.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor, TanhModule, TanhNormal

from mammrl.agents.checkpoint import SceneArg, outside_family, restore_actor
from mammrl.envs import EnvConfig, MAMEnv, goal_reached
from mammrl.envs.transition import keyed_noise, move_valid, propose, segments_valid, settle
from mammrl.planners.compiled import INVALID, SOLVED, CompiledPolicy, compile_policy, plan_compiled
from mammrl.planners.layouts import LayoutScenes
from mammrl.planners.ompl import OMPL_PLANNERS, OMPLPlanner
from mammrl.planners.reference import shortcut as shortcut_path
from mammrl.planners.result import PlanResult, path_cost, path_costs, validate_paths
from mammrl.problem.procedure import (
    DEFAULT_FALLBACK,
    DEFAULT_SHORTCUT,
    FALLBACK_TIME_LIMIT,
    PAPER,
    PAPER_KEYS,
)
from mammrl.problem.queries import check_plan_inputs
from mammrl.problem.sampling import keyed_normal, query_keys, row_keys
from mammrl.scene import Scene

__all__ = ["PAPER_PROCEDURE", "PolicyPlanner"]

SAMPLING = ("stuck", "always")
_INPUTS = (
    ["observation", "desired_goal"],
    ["observation", "desired_goal", "obstacles"],
    ["observation", "desired_goal", "obstacles", "obstacle_velocity"],  # the timed planner's kernel alone
)
ROLLOUTS = ("compiled", "fast", "env")
DETERMINISTIC_NOISE = 0.2  # a deterministic actor's sampling noise by default (TD3's exploration noise)
#: the network sees its rows in blocks of this many (padded): a row's numbers are then the same
#: whatever the batch's size (BLAS picks other kernels for other sizes; measured on CPU)
ROW_BLOCK = 8

#: The paper's procedure: one deterministic rollout of the policy, nothing else
#: (:data:`mammrl.problem.procedure.PAPER`, as keyword arguments).
PAPER_PROCEDURE: dict[str, Any] = PAPER.as_options(PAPER_KEYS)


class PolicyPlanner:
    """Plans with a trained actor. ``attempts=1`` (the default) is the paper's procedure: one
    deterministic rollout. With ``attempts=k`` it also rolls out k - 1 samples of the
    stochastic policy for every query and keeps the shortest path that passes validation.
    ``shortcut=True`` then shortens the chosen path greedily (the reference planner's
    shortcutting; the result is validated like any path). ``final_approach`` and
    ``exact_moves``: see the module's docstring.
    """

    def __init__(
        self,
        actor: TensorDictModuleBase,
        scene: Scene,
        env_config: EnvConfig,
        validate_step: float = 0.01,
        seed: int = 0,
        attempts: int = PAPER.attempts,
        lazy_attempts: bool = PAPER.lazy_attempts,
        give_up: int = PAPER.give_up,
        sample_give_up: int = PAPER.sample_give_up,
        shortcut: bool = PAPER.shortcut,
        final_approach: bool = PAPER.final_approach,
        exact_moves: bool = PAPER.exact_moves,
        sampling: str = "stuck",
        patience: int = 3,
        action_noise: float | None = PAPER.action_noise,
        rollout: str = "compiled",
        fallback: str | None = PAPER.fallback,
        fallback_time_limit: float = FALLBACK_TIME_LIMIT,
        fallback_from: str = "approach",
    ):
        if scene.has_motion:
            raise ValueError(
                f"scene {scene.name!r} has moving obstacles: plan it in time with "
                "mammrl.planners.moving.TimedPolicyPlanner (TimedPolicyPlanner.from_run)"
            )
        if not (isinstance(attempts, int) and attempts >= 1):
            raise ValueError(f"attempts must be an integer >= 1, got {attempts!r}")
        if sampling not in SAMPLING:
            raise ValueError(f"sampling must be one of {SAMPLING}, got {sampling!r}")
        if rollout not in ROLLOUTS:
            raise ValueError(f"rollout must be one of {ROLLOUTS}, got {rollout!r}")
        self.rollout = rollout
        self.fallback, self.fallback_time_limit = _check_fallback(fallback, fallback_time_limit)
        self.fallback_from = _check_fallback_from(fallback_from)
        self._policy = _PlainPolicy(actor)
        if not (isinstance(patience, int) and patience >= 1):
            raise ValueError(f"patience must be an integer >= 1 (steps), got {patience!r}")
        if not (action_noise is None or (isinstance(action_noise, (int, float)) and action_noise > 0)):
            raise ValueError(f"action_noise must be null or a positive number, got {action_noise!r}")
        self.sampling, self.patience = sampling, patience
        self.action_noise = None if action_noise is None else float(action_noise)
        self.actor, self.scene, self.env_config = actor, scene, env_config
        self.validate_step, self.seed, self.attempts = float(validate_step), seed, attempts
        self.shortcut, self.final_approach = bool(shortcut), bool(final_approach)
        if not (isinstance(give_up, int) and give_up >= 0):
            raise ValueError(f"give_up must be an integer >= 0 (steps; 0: off), got {give_up!r}")
        if not (isinstance(sample_give_up, int) and sample_give_up >= 0):
            raise ValueError(
                f"sample_give_up must be an integer >= 0 (steps; 0: off), got {sample_give_up!r}"
            )
        self.lazy_attempts, self.give_up, self.sample_give_up = bool(lazy_attempts), give_up, sample_give_up
        self.exact_moves = bool(exact_moves)
        self._envs: dict[tuple[int, bool], MAMEnv] = {}
        self._fixed: LayoutScenes | None = None  # the fixed scenes of outside layouts
        #: what puts the scene outside the family the weights trained on (``from_run`` with
        #: ``allow_outside`` and another scene): [] for a member; None: not asked, or no family
        self.outside_family: list[str] | None = None
        self._kernel_policy: Any = False  # the compiled rollout's arrays (None: not compilable)

    @property
    def options(self) -> dict[str, Any]:
        """The procedure's settings, as keyword arguments of the constructor."""
        keys = (
            "attempts",
            "lazy_attempts",
            "give_up",
            "sample_give_up",
            "shortcut",
            "final_approach",
            "exact_moves",
            "sampling",
            "patience",
            "action_noise",
            "fallback",
            "fallback_time_limit",
            "fallback_from",
        )
        return {key: getattr(self, key) for key in keys}

    @property
    def follows_paper(self) -> bool:
        """Whether this is the paper's procedure (``sampling`` and the like then do not act)."""
        return all(getattr(self, key) == value for key, value in PAPER_PROCEDURE.items())

    @contextmanager
    def configured(self, **options: Any) -> Iterator[PolicyPlanner]:
        """Temporarily change settings (``with planner.configured(**PAPER_PROCEDURE): ...``)."""
        unknown = set(options) - set(self.options)
        if unknown:
            raise ValueError(
                f"unknown planner options {sorted(unknown)}; expected some of {list(self.options)}"
            )
        saved = self.options
        if "fallback_from" in options:
            _check_fallback_from(options["fallback_from"])
        if "fallback" in options or "fallback_time_limit" in options:
            _check_fallback(
                options.get("fallback", self.fallback),
                options.get("fallback_time_limit", self.fallback_time_limit),
            )
        for key, value in options.items():
            setattr(self, key, value)
        try:
            yield self
        finally:
            for key, value in saved.items():
                setattr(self, key, value)

    def variant(self, scene: Scene | None = None, **options: Any) -> PolicyPlanner:
        """A planner with the same actor, MDP, validation spacing and seed, on ``scene`` (default:
        this one's) and with ``options`` over this one's procedure."""
        return PolicyPlanner(
            self.actor,
            self.scene if scene is None else scene,
            self.env_config,
            self.validate_step,
            self.seed,
            rollout=self.rollout,
            **{**self.options, **options},
        )

    @classmethod
    def from_run(
        cls,
        path: str | Path,
        device: str | torch.device = "cpu",
        scene: SceneArg | None = None,
        **kwargs: Any,
    ) -> PolicyPlanner:
        """Load the actor of a training run (its directory) or of a checkpoint file. The run's
        ``eval`` settings are the default procedure; keyword arguments override. ``scene`` (a
        scene config, a scene's name or file, a ``SceneSpec`` or a built ``Scene``, such as
        ``load_scene(path)``) plans on another scene than the run's: weights of ``network.arch=arms``
        carry over to another number of arms (``restore_actor``). The fallback is on
        (:data:`~mammrl.problem.procedure.DEFAULT_FALLBACK`, or the run's ``eval.fallback``
        where it names one) unless ``fallback=None`` is given: a user's planner is complete as
        far as the fallback is. Its learned paths are shortcut unless ``shortcut=False`` is
        given (:data:`~mammrl.problem.procedure.DEFAULT_SHORTCUT`). A run trained on a family of
        cells refuses a ``scene`` outside it unless ``allow_outside=True``; the planner's
        ``outside_family`` then lists what is out of range (empty for a member)."""
        allow = bool(kwargs.pop("allow_outside", False))
        actor, built, env_config, options = restore_actor(path, device, scene, allow)
        options["fallback"] = options.get("fallback") or DEFAULT_FALLBACK
        options["shortcut"] = DEFAULT_SHORTCUT
        planner = cls(actor, built, env_config, **{**options, **kwargs})
        if allow and scene is not None:
            planner.outside_family = outside_family(path, scene)
        return planner

    def _env(self, n: int) -> MAMEnv:
        key = (n, self.exact_moves)
        if key not in self._envs:
            cfg = self.env_config
            if self.exact_moves:
                cfg = cfg.replace(exact_check_step=self._exact_step)
            self._envs = {key: MAMEnv(self.scene, n, cfg, self.seed)}
        return self._envs[key]

    @property
    def _exact_step(self) -> float | None:
        """With ``exact_moves``, the spacing each move is certified at: the environment's
        ``exact_check_step``, and never coarser than ``validate_step``; else None."""
        if not self.exact_moves:
            return None
        step = self.env_config.exact_check_step
        return self.validate_step if step is None else min(step, self.validate_step)

    def _approach(self, td: TensorDictBase) -> torch.Tensor:
        """Rows whose goal is within one action and visible: their action becomes the exact
        step to the goal. Returns the bool mask of those rows (n,), an array."""
        every = np.ones(td.shape[0], dtype=bool)
        near, td["action"] = self._approach_plain(
            td["observation"], td["desired_goal"], td["action"], every, td.get("obstacles", None)
        )
        return near

    def _sample(self, obs: TensorDictBase, mean: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """Actions drawn from the policy at ``obs`` (``mean``: its mean actions), from the
        rows' standard normal draws ``eps``: SAC's own tanh(loc + eps * scale), or the mean plus
        ``action_noise`` (or TD3's) times eps, clipped to the box."""
        if self.action_noise is None and isinstance(self.actor, ProbabilisticActor):
            dist = _blocked(self.actor.get_dist, obs)
            return _tanh_sample(dist, eps)
        noise = DETERMINISTIC_NOISE if self.action_noise is None else self.action_noise
        return (mean + noise * eps.to(mean.dtype)).clamp(-1.0, 1.0)

    def _rollout(
        self,
        s: torch.Tensor,
        g: torch.Tensor,
        sample: bool,
        keys: np.ndarray | None = None,
        lay: torch.Tensor | None = None,
    ) -> list[np.ndarray | None]:
        """Roll out from s to g (n, dof); the waypoints up to the goal test, None if not reached.
        The reference rollout (``rollout="env"``): it steps the TorchRL environment, the oracle
        that :meth:`_rollout_fast` is tested against.
        ``sample``: sample while stuck (or always, by ``sampling``); else the mean throughout.
        ``keys`` (n,): each row's own random stream (noise: draw 2 t, samples: 2 t + 1); None:
        each query's first (:func:`~mammrl.problem.sampling.query_keys`)."""
        n = s.shape[0]
        if keys is None:
            own = None if lay is None else lay.cpu().numpy()
            keys = self._attempt_keys(s.cpu().double().numpy(), g.cpu().double().numpy(), own, [0])
        env = self._env(n)
        td = env.reset_to(s, g, obstacles=lay, allow_outside=True, noise_keys=keys)
        done = np.zeros(n, dtype=bool)
        steps = np.zeros(n, dtype=int)
        snapped = np.zeros(n, dtype=bool)  # reached by the final approach's exact step
        gave = np.zeros(n, dtype=bool)  # rows that gave up (``give_up``, ``sample_give_up``)
        best = torch.linalg.vector_norm(s - g, dim=-1)  # closest approach to the goal so far
        stall = torch.zeros(n, dtype=torch.long, device=s.device)
        stuck = torch.full((n,), self.sampling == "always", dtype=torch.bool, device=s.device)
        traj = [s.cpu().double().numpy()]
        devices = [s.device] if s.device.type == "cuda" else []
        with torch.random.fork_rng(devices=devices), set_exploration_type(ExplorationType.DETERMINISTIC):
            torch.manual_seed(self.seed)
            for t in range(self.env_config.max_steps):
                obs = td.clone() if sample else None
                td = _blocked(self.actor, td)
                if obs is not None:
                    mean = td["action"]
                    eps = torch.from_numpy(keyed_normal(keys, 2 * t + 1, self.scene.dof)).to(mean.device)
                    td["action"] = torch.where(stuck[:, None], self._sample(obs, mean, eps), mean)
                near = self._approach(td) if self.final_approach else np.zeros(n, bool)
                out = env.step(td)["next"]
                dist = torch.linalg.vector_norm(out["observation"] - g, dim=-1)
                closer = dist < best - 1e-3
                best, stall = torch.minimum(best, dist), torch.where(closer, 0, stall + 1)
                hit = out["terminated"].reshape(-1).cpu().numpy() & ~done
                steps[~done] += 1
                done |= hit
                limit = self.sample_give_up if sample else self.give_up
                if limit:  # a row without progress for that many steps ends unreached
                    quit = (stall >= limit).cpu().numpy() & ~done
                    gave |= quit
                    done |= quit
                if self.sampling == "stuck":
                    stuck = out["blocked"].reshape(-1) | (stall >= self.patience)
                stuck = stuck & torch.as_tensor(~done, device=stuck.device)  # finished rows never sample
                snapped |= hit & near
                q = out["observation"].cpu().double().numpy()
                traj.append(np.where((done & ~hit)[:, None], traj[-1], q))
                if done.all():
                    break
                td = out.select(
                    "observation",
                    "achieved_goal",
                    "desired_goal",
                    *(("obstacles",) if lay is not None else ()),
                )
        return [_points(traj, i, steps, snapped) if done[i] and not gave[i] else None for i in range(n)]

    def _rollout_fast(
        self,
        s: torch.Tensor,
        g: torch.Tensor,
        n_mean: int,
        s64: np.ndarray,
        g64: np.ndarray,
        keys: np.ndarray,
        lay: torch.Tensor | None = None,
    ) -> tuple[list[np.ndarray | None], dict[int, bool]]:
        """:meth:`_rollout` on plain tensors, the mean's rollout and the sampled ones in one
        batch: rows [0, n_mean) follow the mean, the others sample (row r samples for query
        r % n_mean). The same steps, noise and paths as two :meth:`_rollout` calls, without
        TensorDicts: each row draws its noise and its samples from its own stream ``keys``.

        The step is the MDP's, :mod:`mammrl.envs.transition` (the rule
        :class:`~mammrl.envs.MAMEnv` steps): the action projected on the unit ball, q + alpha * a
        + noise, the move refused (the robot stays) unless its points (or, with
        ``exact_moves``, the certified segment alone, at min(validate_step, exact_check_step):
        it proves the points too) are valid. Only running rows are computed.
        When a mean row reaches the goal its path (from exactly s64, to exactly g64) is
        validated; if valid, its query's sampled rows stop, as not reached, once their path so
        far plus the straight distance to the goal exceeds its cost (they could only end
        longer). Returns the waypoints per row (None: not reached) and the validity of each
        mean row's path that was validated (row -> valid). ``lay``: each row's layout (n, K, 9)."""
        cfg, scene = self.env_config, self.scene
        n, dof = s.shape
        dev, dt = s.device, scene.dtype
        sampled = np.arange(n) >= n_mean
        exact = self._exact_step
        q, goal = s.to(dt), g.to(dt)
        running = np.ones(n, dtype=bool)
        steps = np.zeros(n, dtype=int)
        snapped = np.zeros(n, dtype=bool)
        # the bookkeeping in numpy (the same float32 numbers as the environment's torch ops)
        best = torch.linalg.vector_norm(q - goal, dim=-1).cpu().numpy()
        stall = np.zeros(n, dtype=np.int64)
        stuck = np.full(n, self.sampling == "always") & sampled
        traj = [q.cpu().double().numpy()]
        joints = None if lay is None else scene.joint_mask(lay)  # a cell's empty arm slots stay still
        cost = np.full(n, np.inf)  # per sampled row: its query's validated mean cost
        length, last = np.zeros(n), s64.copy()
        pruned = np.zeros(n, dtype=bool)
        known: dict[int, bool] = {}
        devices = [dev] if dev.type == "cuda" else []
        with torch.random.fork_rng(devices=devices), set_exploration_type(ExplorationType.DETERMINISTIC):
            torch.manual_seed(self.seed)
            for t in range(cfg.max_steps):
                # the network sees the running rows only (any actor that is not SAC's or TD3's: all)
                rows = np.nonzero(running)[0] if self._policy.row_wise else np.arange(n)
                idx = torch.from_numpy(rows).to(dev)
                mean, sampler = self._policy.mean(q[idx], goal[idx], None if lay is None else lay[idx])
                srows = np.nonzero(sampled[rows] & stuck[rows])[0]
                if len(srows):  # the stuck sampled rows' draws 2 t + 1 of their own streams
                    at = torch.from_numpy(srows).to(dev)
                    eps = torch.from_numpy(keyed_normal(keys[rows[srows]], 2 * t + 1, dof)).to(dev)
                    mean = mean.clone()
                    mean[at] = self._policy_sample(sampler, mean, eps, at)
                action = torch.zeros((n, dof), dtype=mean.dtype, device=dev)
                action[idx] = mean
                near = np.zeros(n, dtype=bool)
                if self.final_approach:
                    near, action = self._approach_plain(q, goal, action, running, lay)
                rows = np.nonzero(running)[0]
                noise = None
                if cfg.noise_std > 0:  # the running rows' draws 2 t, as MAMEnv draws them
                    noise = torch.zeros(q.shape, dtype=dt, device=dev)
                    noise[torch.from_numpy(rows).to(dev)] = keyed_noise(keys[rows], t, dof, dev, dt)
                q_hat = propose(q, action.to(dt), cfg.alpha, cfg.noise_std, noise, joints)
                ok = np.zeros(n, dtype=bool)
                own = None if lay is None else lay[rows]
                # exact moves: the certified segment alone (it proves the substeps points valid)
                allowed = move_valid(
                    scene, q[rows], q_hat[rows], cfg.substeps, exact, own, points=exact is None, compiled=True
                )
                ok[rows] = allowed.cpu().numpy()
                q = settle(q, q_hat, torch.from_numpy(ok).to(dev))
                dist_goal = torch.linalg.vector_norm(q - goal, dim=-1).cpu().numpy()
                closer = dist_goal < best - 1e-3
                best, stall = np.minimum(best, dist_goal), np.where(closer, 0, stall + 1)
                hit = goal_reached(q, goal, cfg.goal_tolerance).cpu().numpy() & running
                steps[running] += 1
                running &= ~hit
                if self.give_up or self.sample_give_up:  # rows without progress for so long end unreached
                    limit = np.where(sampled, self.sample_give_up, self.give_up)
                    quit = running & (limit > 0) & (stall >= limit)
                    pruned |= quit
                    running &= ~quit
                if self.sampling == "stuck":
                    stuck = (~ok | (stall >= self.patience)) & sampled
                stuck &= running
                snapped |= hit & near
                qn = q.cpu().double().numpy()
                traj.append(np.where((~running & ~hit)[:, None], traj[-1], qn))
                finished = np.nonzero(hit & ~sampled)[0]
                if len(finished) and n > n_mean:  # bound the sampled rows of those queries
                    paths = [_exact_ends(_points(traj, r, steps, snapped), s64[r], g64[r]) for r in finished]
                    own = None if lay is None else lay[torch.from_numpy(finished)]
                    valid = validate_paths(scene, paths, self.validate_step, own)
                    for r, v, path in zip(finished, valid, paths, strict=True):
                        known[int(r)] = bool(v)
                        if v:
                            cost[n_mean + r :: n_mean] = path_cost(path)
                moved = running & ok & sampled  # (hit rows are done: _exact_ends ends them)
                length[moved] += np.linalg.norm(qn[moved] - last[moved], axis=-1)
                last[moved] = qn[moved]
                hopeless = running & (length + np.linalg.norm(g64 - last, axis=-1) > cost + 1e-9)
                pruned |= hopeless
                running &= ~hopeless
                if not running.any():
                    break
        done = ~running & ~pruned
        return [_points(traj, i, steps, snapped) if done[i] else None for i in range(n)], known

    def _policy_sample(
        self, sampler, mean: torch.Tensor, eps: torch.Tensor, at: torch.Tensor
    ) -> torch.Tensor:
        """:meth:`_sample` on plain tensors for the network batch's rows ``at`` (``mean``: the
        batch's mean actions; ``sampler``: draws the policy's own sample, if any) from their
        standard normal draws ``eps``: the numbers the environment's rollout computes."""
        if self.action_noise is None and sampler is not None:
            return sampler(eps, at)
        noise = DETERMINISTIC_NOISE if self.action_noise is None else self.action_noise
        return (mean[at] + noise * eps.to(mean.dtype)).clamp(-1.0, 1.0)

    def _approach_plain(
        self,
        q: torch.Tensor,
        goal: torch.Tensor,
        action: torch.Tensor,
        running: np.ndarray,
        lay: torch.Tensor | None = None,
    ) -> tuple[np.ndarray, torch.Tensor]:
        """The final approach on plain tensors, for the running rows: (the bool mask of the
        rows whose goal is within one action and visible, the actions with theirs the exact
        step to the goal)."""
        alpha = self.env_config.alpha
        near = (torch.linalg.vector_norm(goal - q, dim=-1) <= alpha).cpu().numpy()
        rows = np.nonzero(near & running)[0]
        near[:] = False
        if len(rows):
            own = None if lay is None else lay[torch.from_numpy(rows)]
            free = _segments_valid(self.scene, q[rows], goal[rows], self.validate_step, own)
            rows = rows[free]
            near[rows] = True
            action = action.clone()
            action[rows] = ((goal[rows] - q[rows]) / alpha).to(action.dtype)
        return near, action

    @torch.no_grad()
    def plan(self, start: Any, goal: Any, obstacles: Any = None, allow_outside: bool = False) -> PlanResult:
        """Plan B queries at once: start and goal (B, dof) or (dof,), tensors or arrays; on a
        scene with randomised obstacles, ``obstacles`` is each query's layout, (K, 9) for all or
        (B, K, 9) (None: the nominal layout), and every path is validated in its own layout.

        Raises ``ValueError`` for a start or goal outside the limits or in collision (with its
        layout), and for a layout with a wrong shape, a NaN or, unless ``allow_outside``, a
        value outside the scene's declared ranges; ``allow_outside=True`` plans those too and
        flags them in ``PlanResult.outside``.
        A goal within eta * alpha of its start is solved by the straight segment.
        """
        t0 = time.perf_counter()
        checked = check_plan_inputs(self.scene, start, goal, obstacles, allow_outside)
        s64, g64, lay, outside = checked.start64, checked.goal64, checked.obstacles, checked.outside
        approaches = None  # the compiled rollout's closest approach of each query without a path
        if self._compiled_policy() is not None:
            paths, reason, approaches = self._plan_compiled(s64, g64, lay)
        elif self.lazy_attempts and self.attempts > 1:
            paths, reason = self._plan_lazily(checked.start, checked.goal, s64, g64, lay)
        else:
            paths, reason = self._plan_rollouts(checked.start, checked.goal, s64, g64, lay)
        if outside is not None and outside.any():
            self._validate_outside(paths, reason, lay, outside)
        answered = ["learned" if p is not None else "" for p in paths]
        if self.fallback is not None:
            if self.fallback_from == "start" or (outside is not None and outside.any()):
                approaches = None  # an outside layout's checks are its own scene's, not the kernel's
            self._fall_back(paths, reason, answered, s64, g64, lay, allow_outside, approaches)
        success = np.array([p is not None for p in paths])
        return PlanResult(
            success, paths, path_costs(paths), time.perf_counter() - t0, reason, outside, planner=answered
        )

    def _plan_rollouts(
        self,
        s: torch.Tensor,
        g: torch.Tensor,
        s64: np.ndarray,
        g64: np.ndarray,
        lay: torch.Tensor | None,
        attempts: list[int] | None = None,
    ) -> tuple[list[np.ndarray | None], list[str]]:
        """The procedure by the fast or the env rollout: candidates (of ``attempts``, default
        all), validation, the choice."""
        candidates, known = self._candidates(s, g, s64, g64, lay, attempts)
        return self._select(candidates, self._validate_shortest(candidates, known, lay), lay)

    def _plan_lazily(
        self, s: torch.Tensor, g: torch.Tensor, s64: np.ndarray, g64: np.ndarray, lay: torch.Tensor | None
    ) -> tuple[list[np.ndarray | None], list[str]]:
        """``lazy_attempts`` by the fast or the env rollout: attempt a (the mean's first) only
        for the queries no earlier attempt solved; the first valid path wins."""
        n = s.shape[0]
        paths: list[np.ndarray | None] = [None] * n
        reason = [""] * n
        todo = np.arange(n)
        for a in range(self.attempts):
            idx = torch.from_numpy(todo)
            found, why = self._plan_rollouts(
                s[idx], g[idx], s64[todo], g64[todo], None if lay is None else lay[idx], [a]
            )
            for j, i in enumerate(todo):
                paths[i] = found[j]
                if found[j] is None and reason[i] != self._no_path(reached=True):
                    reason[i] = why[j]  # a path that reached the goal and failed says so
            todo = todo[[p is None for p in found]]
            if not len(todo):
                break
        return paths, reason

    def _compiled_policy(self) -> CompiledPolicy | None:
        """The actor's arrays for the compiled rollout (views of its weights), or None where it
        does not apply: another rollout chosen, a device other than the CPU, a scene without the
        compiled checker, or an actor the kernel does not compute (which then plans by the
        ``fast`` rollout)."""
        if self.rollout != "compiled" or self.scene.device.type != "cpu" or not self.scene.use_compiled:
            return None
        if self._kernel_policy is False:
            self._kernel_policy = compile_policy(self._policy)
        return self._kernel_policy

    def _plan_compiled(
        self, s64: np.ndarray, g64: np.ndarray, lay: torch.Tensor | None
    ) -> tuple[list[np.ndarray | None], list[str], list[np.ndarray | None]]:
        """Every query's procedure in the compiled kernel (:mod:`mammrl.planners.compiled`), a
        goal that already holds at the start included (the straight segment, validated): the
        paths, the reasons and the closest approaches of the queries without a path."""
        cfg = self.env_config
        own_lay = None if lay is None else lay.cpu().double().numpy()
        keys = query_keys(self.seed, s64, g64, own_lay)  # attempt a: sub-stream a
        noise = self.action_noise
        if noise is None and not self._kernel_policy.sac:
            noise = DETERMINISTIC_NOISE
        paths, status, approaches = plan_compiled(
            self._kernel_policy, self.scene.compiled, s64, g64, keys, own_lay,
            alpha=cfg.alpha, noise_std=cfg.noise_std, tolerance=cfg.goal_tolerance,
            max_steps=cfg.max_steps, substeps=cfg.substeps, exact_step=self._exact_step,
            validate_step=self.validate_step, final_approach=self.final_approach,
            sampling_always=self.sampling == "always", patience=self.patience, action_noise=noise,
            give_up=self.give_up, sample_give_up=self.sample_give_up,
            attempts=self.attempts, lazy_attempts=self.lazy_attempts, shortcut=self.shortcut,
        )  # fmt: skip
        reason = ["" if st == SOLVED else self._no_path(reached=st == INVALID) for st in status]
        return paths, reason, approaches

    def _no_path(self, reached: bool) -> str:
        """Why a query has no path: a rollout reached the goal but no path passed validation,
        or none reached it."""
        if reached:
            return f"path failed validation at spacing {self.validate_step} rad"
        return f"goal not reached in {self.env_config.max_steps} steps"

    def _fall_back(
        self,
        paths: list[np.ndarray | None],
        reason: list[str],
        answered: list[str],
        s64: np.ndarray,
        g64: np.ndarray,
        lay: torch.Tensor | None,
        allow_outside: bool,
        approaches: list[np.ndarray | None] | None = None,
    ) -> None:
        """The queries no learned rollout solved, planned by the ``fallback`` OMPL planner, each
        in its own layout, from its closest approach (``approaches``) or its start; where it
        finds none in ``fallback_time_limit`` s the reason says so. Updates the lists in place.
        OMPL's paths need no second check: it checks every state and motion with this scene's
        checker, certified at ``validate_step`` (the check the learned paths pass), and an
        approach's moves were certified so by the kernel, from exactly the query's start to
        exactly its goal."""
        failed = [i for i, p in enumerate(paths) if p is None]
        if not failed:
            return
        ompl = OMPLPlanner(
            self.scene,
            planner=self.fallback,
            time_limit=self.fallback_time_limit,
            validate_step=self.validate_step,
            seed=self.seed,
        )
        idx = torch.as_tensor(failed, dtype=torch.long)
        own = None if lay is None else lay[idx]
        seeds = None if approaches is None else [approaches[i] for i in failed]
        res = ompl.plan(
            s64[failed], g64[failed], own, allow_outside=allow_outside and own is not None, approaches=seeds
        )
        for j, i in enumerate(failed):
            if res.paths[j] is not None:
                paths[i], reason[i], answered[i] = res.paths[j], "", self.fallback
            else:
                reason[i] = (
                    f"no learned rollout valid ({reason[i]}); {self.fallback} found no path "
                    f"in {self.fallback_time_limit:g} s"
                )

    def _validate_outside(
        self, paths: list[np.ndarray | None], reason: list[str], lay: torch.Tensor, outside: np.ndarray
    ) -> None:
        """Paths planned in layouts outside the distribution, validated again in each layout's
        own fixed scene: the batched checks leave out pairs that no layout of the distribution
        can bring into contact, which an outside layout may."""
        for i in np.nonzero(outside)[0]:
            if self._fixed is None:
                self._fixed = LayoutScenes(self.scene)
            own = self._fixed[lay[i]]
            if paths[i] is not None and not validate_paths(own, [paths[i]], self.validate_step)[0]:
                paths[i], reason[i] = None, self._no_path(reached=True)

    def _candidates(
        self,
        s: torch.Tensor,
        g: torch.Tensor,
        s64: np.ndarray,
        g64: np.ndarray,
        lay: torch.Tensor | None = None,
        attempts: list[int] | None = None,
    ) -> tuple[list[list[np.ndarray]], dict[int, bool]]:
        """Per query, the paths to validate: the straight segment where the goal test already
        holds at the start, else every rollout that reached the goal (the mean's first, then
        ``attempts - 1`` sampled ones; ``attempts``: only these, 0 being the mean's), each from
        exactly s64[i] to exactly g64[i]; and the queries whose first candidate is already
        validated (query -> valid).

        The fast rollout runs all of them as one batch and validates each mean path as it
        reaches the goal: a sampled rollout of a query whose mean path is valid stops once it
        cannot end shorter, since the shortest valid candidate wins anyway."""
        trivial = goal_reached(s, g, self.env_config.goal_tolerance).cpu().numpy()
        candidates: list[list[np.ndarray]] = [[] for _ in range(s.shape[0])]
        known: dict[int, bool] = {}
        for i in np.nonzero(trivial)[0]:
            candidates[i].append(np.stack([s64[i], g64[i]]))
        todo = np.nonzero(~trivial)[0]
        if len(todo) == 0:
            return candidates, known
        ids = list(range(self.attempts)) if attempts is None else list(attempts)
        n_mean = len(todo) if 0 in ids else 0
        if n_mean and ids[0] != 0:
            raise ValueError(f"attempts {ids}: the mean's (0) comes first")
        idx = torch.as_tensor(todo, device=s.device)
        rep = idx.repeat(len(ids))  # the mean's rollout, then the sampled ones
        rows = rep.cpu().numpy()
        own_lay = None if lay is None else lay[todo].cpu().numpy()
        keys = self._attempt_keys(s64[todo], g64[todo], own_lay, ids)
        if self.rollout != "env":  # "compiled" where the kernel does not apply: the fast rollout
            own = None if lay is None else lay[rep]
            rollouts, done = self._rollout_fast(s[rep], g[rep], n_mean, s64[rows], g64[rows], keys, own)
            known = {int(todo[r]): v for r, v in done.items()}
        else:
            rollouts = []
            if n_mean:
                first = keys[: len(todo)]
                rollouts = self._rollout(s[idx], g[idx], False, first, None if lay is None else lay[idx])
            if len(ids) > (1 if n_mean else 0):
                more = rep[n_mean:]
                rollouts += self._rollout(
                    s[more], g[more], True, keys[n_mean:], None if lay is None else lay[more]
                )
        for j, pts in enumerate(rollouts):
            if pts is not None:
                i = int(todo[j % len(todo)])
                candidates[i].append(_exact_ends(pts, s64[i], g64[i]))
        return candidates, known

    def _attempt_keys(self, s64: np.ndarray, g64: np.ndarray, lay: np.ndarray | None, ids) -> np.ndarray:
        """uint64 (len(ids) * B,), attempt-major: each query's stream (:func:`query_keys` of its
        start, goal and layout), sub-stream a for attempt a of ``ids``."""
        ids = np.asarray(list(ids))
        keys = query_keys(self.seed, s64, g64, lay)
        return row_keys(np.tile(keys, len(ids)), np.repeat(ids, len(keys)))

    def _validate_shortest(
        self,
        candidates: list[list[np.ndarray]],
        known: dict[int, bool] | None = None,
        lay: torch.Tensor | None = None,
    ) -> list[list[bool]]:
        """Which candidates pass validation at ``validate_step``, as far as choosing needs: each
        query's candidates in order of length (one batched check per round over all queries)
        until one passes; the longer ones stay False, and ``_select`` picks the same path as
        if all had been validated. ``known``: queries whose first candidate's validity is known."""
        known = known or {}
        valid = [[False] * len(c) for c in candidates]
        order = [sorted(range(len(c)), key=lambda j, c=c: path_cost(c[j])) for c in candidates]
        todo = [i for i, o in enumerate(order) if o]
        rank = 0
        while todo:
            ask = [i for i in todo if not (order[i][rank] == 0 and i in known)]
            ok = dict(
                zip(
                    ask,
                    validate_paths(
                        self.scene,
                        [candidates[i][order[i][rank]] for i in ask],
                        self.validate_step,
                        None if lay is None else lay[torch.as_tensor(ask, dtype=torch.long)],
                    ),
                    strict=True,
                )
            )
            for i in todo:
                valid[i][order[i][rank]] = bool(ok[i]) if i in ok else known[i]
            rank += 1
            todo = [i for i in todo if not valid[i][order[i][rank - 1]] and rank < len(order[i])]
        return valid

    def _select(
        self, candidates: list[list[np.ndarray]], valid: list[list[bool]], lay: torch.Tensor | None = None
    ) -> tuple[list[np.ndarray | None], list[str]]:
        """Per query the shortest valid candidate (then shortcut, with ``shortcut``), or None
        and the reason: no rollout reached the goal, or none passed validation."""
        paths: list[np.ndarray | None] = []
        reason: list[str] = []
        for i, (cands, ok) in enumerate(zip(candidates, valid, strict=True)):
            good = [p for p, v in zip(cands, ok, strict=True) if v]
            if good:
                paths.append(self._shorten(min(good, key=path_cost), None if lay is None else lay[i]))
                reason.append("")
            else:
                paths.append(None)
                reason.append(self._no_path(reached=bool(cands)))
        return paths, reason

    def _shorten(self, path: np.ndarray, layout: torch.Tensor | None = None) -> np.ndarray:
        """``path`` shortcut greedily when ``shortcut`` is on and the result passes validation
        (in the query's own layout, if any)."""
        if not self.shortcut:
            return path
        short = shortcut_path(self.scene, path, self.validate_step, obstacles=layout)
        return short if validate_paths(self.scene, [short], self.validate_step, layout)[0] else path


#: where the fallback's search starts (``fallback_from``)
FALLBACK_FROM = ("approach", "start")


def _check_fallback_from(value: Any) -> str:
    if value not in FALLBACK_FROM:
        raise ValueError(f"fallback_from must be one of {FALLBACK_FROM}, got {value!r}")
    return value


def _check_fallback(fallback: Any, time_limit: Any) -> tuple[str | None, float]:
    """(fallback, time limit) checked: None or a name of OMPL's planners, and a positive
    finite number of seconds; else a ``ValueError`` naming the value."""
    if fallback is not None and fallback not in OMPL_PLANNERS:
        raise ValueError(f"fallback must be None (off) or one of {list(OMPL_PLANNERS)}, got {fallback!r}")
    number = isinstance(time_limit, int | float) and not isinstance(time_limit, bool)
    if not (number and np.isfinite(time_limit) and time_limit > 0):
        raise ValueError(f"fallback_time_limit must be a positive number of seconds, got {time_limit!r}")
    return fallback, float(time_limit)


class _PlainPolicy:
    """A trained actor's mean action, and a sampler of its own distribution, on plain tensors.

    SAC's actor (a network giving loc and scale, then a tanh-squashed Gaussian on [-1, 1]) and
    TD3's (a network, then tanh) are called as their networks, without TensorDicts, and an MLP
    network layer by layer, without module calls: the same numbers as the actor's
    deterministic output (``tests/planners/test_policy.py``). Any other actor is called
    through a TensorDict."""

    def __init__(self, actor: TensorDictModuleBase):
        self.actor, self.kind = actor, "module"
        first = actor.module[0] if isinstance(actor, ProbabilisticActor) else None
        self.takes_layout = "obstacles" in actor.in_keys
        if first is not None and list(first.in_keys) in _INPUTS:
            head = actor.module[1]
            kwargs = dict(getattr(head, "distribution_kwargs", {}) or {})
            low, high = kwargs.get("low", -1.0), kwargs.get("high", 1.0)
            ok = bool(torch.all(torch.as_tensor(low) == -1)) and bool(torch.all(torch.as_tensor(high) == 1))
            ok &= set(kwargs) <= {"low", "high"}  # tanh(loc + eps * scale) exactly
            if head.distribution_class is TanhNormal and ok and list(first.out_keys) == ["loc", "scale"]:
                self.kind, self.net, self._kwargs = "sac", first.module, kwargs
        elif isinstance(actor, TensorDictSequential) and len(actor.module) == 2:
            body, squash = actor.module
            if isinstance(squash, TanhModule) and list(body.in_keys) in _INPUTS:
                self.kind, self.net, self._squash = "td3", body.module, squash
        self._layers, self._head = _mlp_layers(self.net) if self.kind != "module" else (None, None)
        self._lim = None
        self.row_wise = self.kind != "module"  # a row's actions do not depend on the other rows

    def _forward(self, q: torch.Tensor, goal: torch.Tensor, lay: torch.Tensor | None):
        """The network's output, layer by layer where it is a goal-conditioned MLP, computed in
        blocks of ``ROW_BLOCK`` rows (:func:`_blocked`)."""
        extra = [lay] if self.takes_layout else []
        if self._layers is None:
            return _blocked(self.net, q, goal, *extra), None
        return None, _blocked(self._mlp, q, goal, *extra)

    def _mlp(self, q: torch.Tensor, goal: torch.Tensor, *extra: torch.Tensor) -> torch.Tensor:
        x = self.net.inputs(q, goal, *extra)
        for weight, bias in self._layers[:-1]:
            x = torch.relu(torch.nn.functional.linear(x, weight, bias))
        weight, bias = self._layers[-1]
        return torch.nn.functional.linear(x, weight, bias)

    def mean(self, q: torch.Tensor, goal: torch.Tensor, lay: torch.Tensor | None = None):
        """(the mean action (n, dof), a callable drawing the policy's own sample, or None);
        ``lay``: the rows' layouts, which a policy that does not read them ignores."""
        if self.kind == "sac":
            params, raw = self._forward(q, goal, lay)
            if params is None:  # the head (loc, scale) is applied only when a sample is drawn
                loc = raw.chunk(2, -1)[0]
                params = (loc, None)
            loc = params[0]
            if self._lim is None:
                self._lim = 1.0 - torch.finfo(loc.dtype).resolution
            mean = loc.tanh().clamp(-self._lim, self._lim)  # torchrl's safetanh_noeps, without autograd

            def sample(eps: torch.Tensor, at: torch.Tensor) -> torch.Tensor:
                """TanhNormal(loc, scale).rsample() of the batch's rows ``at``: tanh(loc +
                eps * scale), from their standard normal draws ``eps``."""
                loc, scale = params if params[1] is not None else self._head(raw)
                return (loc[at] + eps.to(loc.dtype) * scale[at]).tanh().clamp(-self._lim, self._lim)

            return mean, sample
        if self.kind == "td3":
            params, raw = self._forward(q, goal, lay)
            param = raw if params is None else params
            return self._squash(TensorDict({"param": param}, batch_size=q.shape[:1]))["action"], None
        fields = {"observation": q, "achieved_goal": q, "desired_goal": goal}
        if self.takes_layout:
            fields["obstacles"] = lay
        td = TensorDict(fields, batch_size=q.shape[:1])
        mean = _blocked(self.actor, td.clone())["action"]
        if not isinstance(self.actor, ProbabilisticActor):
            return mean, None

        def sample(eps: torch.Tensor, at: torch.Tensor) -> torch.Tensor:
            """The actor's own samples for the batch's rows ``at`` from their draws ``eps``
            (every row is computed: see row_wise), as the environment's rollout draws them."""
            return _tanh_sample(_blocked(self.actor.get_dist, td[at]), eps)

        return mean, sample


def _blocked(fn, *inputs):
    """``fn`` of tensors or TensorDicts whose first dimension is the rows, computed on the rows
    padded (with copies of the last row) to a multiple of ``ROW_BLOCK``, the padding dropped:
    each row's output then does not depend on the number of rows (a distribution's
    parameters are sliced likewise)."""
    n = inputs[0].shape[0]
    pad = (-n) % ROW_BLOCK
    if pad and n:
        inputs = tuple(torch.cat([x, x[-1:].expand(pad, *x.shape[1:])]) for x in inputs)
    out = fn(*inputs)
    if not pad or not n:
        return out
    if isinstance(out, torch.distributions.Distribution):
        _check_tanh_normal(out)
        return TanhNormal(out.loc[:n], out.scale[:n])
    if isinstance(out, tuple):
        return tuple(x[:n] for x in out)
    return out[:n]


def _tanh_sample(dist: Any, eps: torch.Tensor) -> torch.Tensor:
    """A TanhNormal's rsample from the standard normal draws ``eps``: tanh(loc + eps * scale)."""
    _check_tanh_normal(dist)
    lim = 1.0 - torch.finfo(dist.loc.dtype).resolution
    return (dist.loc + eps.to(dist.loc.dtype) * dist.scale).tanh().clamp(-lim, lim)


def _check_tanh_normal(dist: Any) -> None:
    """A ``ValueError`` unless ``dist`` is TanhNormal(loc, scale) on [-1, 1] with loc used as
    given, so that a sample is exactly tanh(loc + eps * scale) from the row's own draws."""
    plain = isinstance(dist, TanhNormal) and not dist.tanh_loc
    if not plain or bool(dist.non_trivial_max) or bool(dist.non_trivial_min):
        raise ValueError(
            f"PolicyPlanner samples a stochastic actor's own TanhNormal on [-1, 1]; its actor "
            f"gives {type(dist).__name__}: set action_noise to sample a fixed noise instead"
        )


def _mlp_layers(net: torch.nn.Module):
    """((weight, bias) per Linear, the head after the MLP or None) for a GoalInput whose body is
    an MLP of Linear and ReLU layers (optionally followed by a head); else (None, None)."""
    from torchrl.modules import MLP

    from mammrl.agents.networks import GoalInput, linear_relu_layers

    if not isinstance(net, GoalInput):
        return None, None
    body, head = net.body, None
    if isinstance(body, torch.nn.Sequential) and not isinstance(body, MLP) and len(body) == 2:
        body, head = body
    linear = linear_relu_layers(body)
    if linear is None:
        return None, None
    return [(m.weight, m.bias) for m in linear], head


def _points(traj: list[np.ndarray], row: int, steps: np.ndarray, snapped: np.ndarray) -> np.ndarray:
    """A finished row's waypoints up to the goal test; a final-approach step was commanded to
    the exact goal, which the path appends (the segment to it was checked before the step),
    so the noisy point it measured is dropped."""
    return np.stack([t[row] for t in traj[: steps[row] + 1 - snapped[row]]])


def _segments_valid(
    scene: Scene, a: torch.Tensor, b: torch.Tensor, step: float, lay: torch.Tensor | None = None
) -> np.ndarray:
    """``scene.segment_valid`` (certified) of finite (n, dof) tensors (in the rows' layouts
    ``lay``, if any), as a bool array, straight to the compiled checker on a CPU."""
    return segments_valid(scene, a, b, step, lay, compiled=True).cpu().numpy()


def _exact_ends(points: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """A rollout's waypoints as a path from exactly ``start`` to exactly ``goal``: the first
    point is the caller's start, repeated points (refused moves) are dropped, the goal is
    appended (the rollout stopped within eta * alpha of it)."""
    points = points.copy()
    points[0] = start
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 0])
    return np.concatenate([points[keep], goal[None]])
