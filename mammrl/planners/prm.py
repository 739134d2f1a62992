"""PRM, the paper's baseline: a roadmap in Q_free, k nearest neighbours, Dijkstra.

Build (once per scene and parameters, cached on disk): ``n_samples`` valid configurations
(batched rejection sampling), each joined to its ``k`` nearest neighbours (scipy's k-d
tree) by the straight segments that pass ``scene.segment_valid`` (certified) at ``edge_step`` spacing
(all edges in batched calls). Query: start and goal are joined to their k nearest roadmap
nodes the same way, and the shortest path comes from scipy's Dijkstra on the roadmap plus
the query nodes; a valid straight start-goal segment is used directly.

``lazy=True`` is Lazy PRM (Bohlin & Kavraki 2000) on the same roadmap: the build samples the
same nodes and joins the same neighbours without checking any edge, and a query repeats "the
shortest path (A* on the edges not yet refused) -> check its unchecked edges" until a path
passes; a checked edge keeps its answer for later queries. It finds the same shortest valid
path as the checked roadmap (valid edges are never removed, so no valid path is shorter than
the first fully valid one) while checking a small share of the edges: what a roadmap
rebuilt for every new layout can afford (docs/layouts.md).
"""

from __future__ import annotations

import hashlib
import heapq
import json
import math
import time
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np
import torch
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from mammrl.planners.layouts import needs_layouts, plan_in_layouts
from mammrl.planners.result import PlanResult, path_costs
from mammrl.problem.queries import check_plan_inputs
from mammrl.problem.sampling import Stream, sample_valid, stream_generator
from mammrl.scene import Scene

__all__ = ["DEFAULT_CACHE_DIR", "PRMParams", "PRMPlanner", "Roadmap"]

#: Where roadmaps are cached unless a caller says otherwise (``cache_dir=None``: no cache).
DEFAULT_CACHE_DIR = "outputs/prm_cache"
_VERSION = 3  # of the roadmap cache (2: certified edge checks; 3: keyed by every parameter)


@dataclass(frozen=True)
class PRMParams:
    n_samples: int = 35_000
    k: int = 10
    edge_step: float = 0.01  # joint-space spacing of edge checks (rad)
    seed: int = 0
    lazy: bool = False  # Lazy PRM: edges checked only when a shortest path needs them

    def __post_init__(self):
        if not (isinstance(self.n_samples, int) and self.n_samples >= 2):
            raise ValueError(f"n_samples must be an integer >= 2, got {self.n_samples!r}")
        if not (isinstance(self.k, int) and self.k >= 1):
            raise ValueError(f"k must be an integer >= 1, got {self.k!r}")
        if not self.edge_step > 0:
            raise ValueError(f"edge_step must be > 0, got {self.edge_step!r}")
        if not isinstance(self.lazy, bool):
            raise ValueError(f"lazy must be true or false, got {self.lazy!r}")


@dataclass
class Roadmap:
    nodes: np.ndarray  # (N, dof) float64
    graph: csr_matrix  # symmetric (N, N), weights = joint-space lengths
    build_s: float
    key: str
    #: lazy roadmaps: the (E, 2) node pairs, and per pair 0 unchecked, 1 valid, -1 refused
    pairs: np.ndarray | None = None
    status: np.ndarray | None = None

    @property
    def num_edges(self) -> int:
        return self.graph.nnz // 2


def _check_edges(scene: Scene, a: np.ndarray, b: np.ndarray, step: float, chunk: int = 20_000) -> np.ndarray:
    out = np.empty(len(a), dtype=bool)
    for i in range(0, len(a), chunk):
        out[i : i + chunk] = (
            scene.segment_valid(torch.from_numpy(a[i : i + chunk]), torch.from_numpy(b[i : i + chunk]), step)
            .cpu()
            .numpy()
        )
    return out


class PRMPlanner:
    """``PRMPlanner(scene, n_samples=..., k=..., seed=...).plan(start, goal)``."""

    def __init__(self, scene: Scene, cache_dir: str | Path | None = DEFAULT_CACHE_DIR, **params: Any):
        self.scene = scene
        self.params = PRMParams(**params)
        self.cache_dir = None if cache_dir is None else Path(cache_dir)
        self._roadmap: Roadmap | None = None
        self._tree: cKDTree | None = None

    # ------------------------------------------------------------------ roadmap

    @property
    def key(self) -> str:
        """What the roadmap depends on: the scene's geometry and every build parameter."""
        spec = {"version": _VERSION, "scene": self.scene.spec.fingerprint(), **asdict(self.params)}
        return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:20]

    @property
    def roadmap(self) -> Roadmap:
        if self._roadmap is None:
            self._roadmap = self._load() or self.build()
            self._tree = cKDTree(self._roadmap.nodes)
        return self._roadmap

    def _cache_file(self) -> Path | None:
        if self.cache_dir is None or self.params.lazy:  # a lazy roadmap is cheap to build
            return None
        return self.cache_dir / f"{self.scene.name}-{self.key}.npz"

    def _load(self) -> Roadmap | None:
        path = self._cache_file()
        if path is None or not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as d:
                if str(d["key"]) != self.key:
                    return None
                n = len(d["nodes"])
                graph = coo_matrix((d["w"], (d["i"], d["j"])), shape=(n, n)).tocsr()
                return Roadmap(d["nodes"], graph + graph.T, float(d["build_s"]), self.key)
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return None  # a damaged cache file is rebuilt, never trusted

    def build(self) -> Roadmap:
        """Sample the roadmap and check its edges (and cache it when a cache_dir is set)."""
        t0 = time.perf_counter()
        p = self.params
        gen = stream_generator(p.seed, Stream.PRM, self.scene.device)
        nodes = sample_valid(self.scene, p.n_samples, gen).cpu().double().numpy()
        tree = cKDTree(nodes)
        k = min(p.k, p.n_samples - 1)
        dist, nbr = tree.query(nodes, k=k + 1)
        i = np.repeat(np.arange(len(nodes)), k)
        j = nbr[:, 1:].reshape(-1)
        lo, hi = np.minimum(i, j), np.maximum(i, j)
        pairs = np.unique(np.stack([lo, hi], 1), axis=0)
        n = len(nodes)
        if p.lazy:  # every pair, unchecked; the graph's entries are pair ids + 1
            ids = np.arange(1, len(pairs) + 1, dtype=np.float64)
            half = coo_matrix((ids, (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
            status = np.zeros(len(pairs), dtype=np.int8)
            return Roadmap(nodes, half + half.T, time.perf_counter() - t0, self.key, pairs, status)
        ok = _check_edges(self.scene, nodes[pairs[:, 0]], nodes[pairs[:, 1]], p.edge_step)
        pairs = pairs[ok]
        w = np.linalg.norm(nodes[pairs[:, 0]] - nodes[pairs[:, 1]], axis=1)
        half = coo_matrix((w, (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
        roadmap = Roadmap(nodes, half + half.T, time.perf_counter() - t0, self.key)
        path = self._cache_file()
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(path.stem + ".tmp.npz")
            np.savez(
                tmp, nodes=nodes, i=pairs[:, 0], j=pairs[:, 1], w=w, key=self.key, build_s=roadmap.build_s
            )
            tmp.replace(path)
        return roadmap

    # ------------------------------------------------------------------ queries

    def _on(self, scene: Scene) -> PRMPlanner:
        """This planner's parameters on another (fixed) scene."""
        return PRMPlanner(scene, self.cache_dir, **asdict(self.params))

    def plan(self, start: Any, goal: Any, obstacles: Any = None, allow_outside: bool = False) -> PlanResult:
        """Plan B queries; the same result type as :class:`PolicyPlanner`. A start or goal
        outside the limits or in collision is a ``ValueError``. ``obstacles`` (a scene with
        randomised obstacles): each query's layout, a roadmap built per layout
        (:func:`~mammrl.planners.layouts.plan_in_layouts`); None: the scene as it is."""
        if needs_layouts(self.scene, obstacles, allow_outside):
            return plan_in_layouts(self.scene, self._on, start, goal, obstacles, allow_outside)
        checked = check_plan_inputs(self.scene, start, goal, layouts=False)
        s, g = checked.start64, checked.goal64
        rm = self.roadmap
        if self.params.lazy:
            return self._plan_lazy(s, g)
        t0 = time.perf_counter()
        b, n, step = len(s), len(rm.nodes), self.params.edge_step
        k = min(self.params.k, n)
        direct = _check_edges(self.scene, s, g, step)
        # join every start and goal to its k nearest roadmap nodes (one batched edge check)
        ends = np.concatenate([s, g])  # query node q_i gets graph index n + i
        _, nbr = self._tree.query(ends, k=k)
        nbr = nbr.reshape(len(ends), k)
        a = np.repeat(np.arange(len(ends)), k)
        c = nbr.reshape(-1)
        ok = _check_edges(self.scene, ends[a], rm.nodes[c], step)
        a, c = a[ok], c[ok]
        w = np.linalg.norm(ends[a] - rm.nodes[c], axis=1)
        m = n + len(ends)
        # directed: a start only leaves, a goal is only entered, so no query's path runs
        # through another query's start or goal (a batch plans as each query alone would)
        out = a < b
        rows = np.where(out, n + a, c)
        cols = np.where(out, c, n + a)
        extra = coo_matrix((w, (rows, cols)), shape=(m, m)).tocsr()
        base = coo_matrix(rm.graph).tocsr()
        base.resize((m, m))
        graph = base + extra
        paths: list[np.ndarray | None] = [None] * b
        reason = ["" for _ in range(b)]
        for i in range(b):
            if direct[i]:
                paths[i] = np.stack([s[i], g[i]])
        todo = [i for i in range(b) if not direct[i]]
        for lo in range(0, len(todo), 64):
            idx = todo[lo : lo + 64]
            dist, pred = dijkstra(
                graph, directed=True, indices=[n + i for i in idx], return_predecessors=True
            )
            for row, i in enumerate(idx):
                target = n + b + i
                if not np.isfinite(dist[row, target]):
                    reason[i] = "start and goal are not connected by the roadmap"
                    continue
                chain = [target]
                while chain[-1] != n + i:
                    chain.append(pred[row, chain[-1]])
                pts = [ends[v - n] if v >= n else rm.nodes[v] for v in reversed(chain)]
                paths[i] = np.stack(pts)
        success = np.array([p is not None for p in paths])
        return PlanResult(success, paths, path_costs(paths), time.perf_counter() - t0, reason)

    # ------------------------------------------------------------------ lazy queries

    def _plan_lazy(self, s: np.ndarray, g: np.ndarray) -> PlanResult:
        """Lazy PRM, query by query: the straight segment if valid, else A* on the edges not
        refused (the start and goal joined to their k nearest nodes), the path's unchecked
        edges checked in one batch, until a path has no unchecked edge or none is left."""
        t0 = time.perf_counter()
        rm, step = self.roadmap, self.params.edge_step
        k = min(self.params.k, len(rm.nodes))
        graph = rm.graph
        indptr, indices = graph.indptr.astype(np.int64), graph.indices.astype(np.int64)
        eid = graph.data.astype(np.int64) - 1
        direct = _check_edges(self.scene, s, g, step)
        paths: list[np.ndarray | None] = [None] * len(s)
        reason = ["" for _ in range(len(s))]
        for i in range(len(s)):
            if direct[i]:
                paths[i] = np.stack([s[i], g[i]])
                continue
            _, near = self._tree.query(np.stack([s[i], g[i]]), k=k)
            near = near.reshape(2, k)
            ends = [np.zeros(k, dtype=np.int8), np.zeros(k, dtype=np.int8)]  # the start's and goal's edges
            weights = [np.linalg.norm(rm.nodes[near[j]] - (s[i], g[i])[j], axis=1) for j in range(2)]
            while True:
                goal_w = np.full(len(rm.nodes), np.inf)
                ok_goal = ends[1] >= 0
                goal_w[near[1][ok_goal]] = weights[1][ok_goal]
                ok_start = ends[0] >= 0
                chain, edges = _astar(
                    indptr, indices, eid, rm.status, rm.nodes, g[i],
                    near[0][ok_start], weights[0][ok_start], goal_w,
                )  # fmt: skip
                if len(chain) == 0:
                    reason[i] = "start and goal are not connected by the roadmap"
                    break
                first = int(np.nonzero(near[0] == chain[0])[0][0])
                last = int(np.nonzero(near[1] == chain[-1])[0][0])
                todo = [e for e in edges if rm.status[e] == 0]
                ask_start, ask_goal = ends[0][first] == 0, ends[1][last] == 0
                if not todo and not ask_start and not ask_goal:
                    paths[i] = np.concatenate([s[i][None], rm.nodes[chain], g[i][None]])
                    break
                a = [rm.nodes[rm.pairs[e, 0]] for e in todo]
                b = [rm.nodes[rm.pairs[e, 1]] for e in todo]
                if ask_start:
                    a.append(s[i])
                    b.append(rm.nodes[chain[0]])
                if ask_goal:  # checked from the goal, as the checked roadmap's query joins it
                    a.append(g[i])
                    b.append(rm.nodes[chain[-1]])
                ok = _check_edges(self.scene, np.stack(a), np.stack(b), step)
                rm.status[todo] = np.where(ok[: len(todo)], 1, -1)
                if ask_start:
                    ends[0][first] = 1 if ok[len(todo)] else -1
                if ask_goal:
                    ends[1][last] = 1 if ok[-1] else -1
        success = np.array([p is not None for p in paths])
        return PlanResult(success, paths, path_costs(paths), time.perf_counter() - t0, reason)


@numba.njit(cache=True)
def _astar(indptr, indices, eid, status, nodes, goal, start_nodes, start_w, goal_w):
    """A* from a virtual start (joined to ``start_nodes`` at ``start_w``) to a virtual goal
    (joined to node v at ``goal_w[v]``, inf: not joined) over the edges not refused
    (``status[eid] >= 0``), weights the nodes' Euclidean distances, the heuristic the
    distance to the goal (consistent: the shortest path is exact). Returns (the roadmap
    nodes of the path, the pair ids of its roadmap edges); empty arrays when none is left."""
    n = nodes.shape[0]
    dist = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    parent_edge = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    h = np.empty(n)
    for v in range(n):
        d = 0.0
        for j in range(nodes.shape[1]):
            d += (nodes[v, j] - goal[j]) ** 2
        h[v] = math.sqrt(d)
    heap = [(np.inf, np.int64(-1))]
    heap.pop()
    for j in range(start_nodes.shape[0]):
        v = start_nodes[j]
        if start_w[j] < dist[v]:
            dist[v] = start_w[j]
            parent[v] = -2
            heapq.heappush(heap, (dist[v] + h[v], v))
    best, best_node = np.inf, np.int64(-1)
    while heap:
        f, v = heapq.heappop(heap)
        if f >= best:
            break
        if closed[v]:
            continue
        closed[v] = True
        if goal_w[v] < np.inf and dist[v] + goal_w[v] < best:
            best, best_node = dist[v] + goal_w[v], v
        for p in range(indptr[v], indptr[v + 1]):
            e = eid[p]
            if status[e] < 0:
                continue
            u = indices[p]
            if closed[u]:
                continue
            d = 0.0
            for j in range(nodes.shape[1]):
                d += (nodes[v, j] - nodes[u, j]) ** 2
            nd = dist[v] + math.sqrt(d)
            if nd < dist[u]:
                dist[u] = nd
                parent[u] = v
                parent_edge[u] = e
                heapq.heappush(heap, (nd + h[u], u))
    if best_node < 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    chain, edges = [best_node], [np.int64(0) for _ in range(0)]
    v = best_node
    while parent[v] != -2:
        edges.append(parent_edge[v])
        v = parent[v]
        chain.append(v)
    chain.reverse()
    edges.reverse()
    return np.array(chain), np.array(edges, dtype=np.int64)
