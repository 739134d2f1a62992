"""The learned planner's whole query compiled: rollouts, validation and shortcut in one loop.

:class:`~mammrl.planners.policy.PolicyPlanner` with ``rollout="compiled"`` hands each query to
:func:`_plan_queries`, a numba kernel that runs the procedure without returning to Python:

0. a goal that holds at the start (the goal test, within eta * alpha) is the straight segment,
   validated; no rollout runs;
1. the mean's rollout: the actor's MLP (float32, as the torch network computes it), the
   MDP's step (:mod:`mammrl.envs.transition`: the action on the unit ball, q + alpha * a +
   noise from the row's own stream, the move refused unless its points, or with
   ``exact_moves`` its certified segment, are valid), the final approach, the goal test;
2. then ``attempts - 1`` rollouts that sample while stuck (or always), each stopped once its
   length so far plus the straight distance to the goal exceeds the shortest valid path yet
   (it could only end longer: the shortest valid candidate wins, as in the other rollouts);
3. each candidate validated as ``validate_paths`` validates it, skipping the segments the
   rollout already certified at the same spacing with the same checker (exact moves, the
   final approach), then the shortest valid one shortcut greedily (the reference planner's
   rule: from each kept waypoint the farthest valid later one).

The kernel runs without the GIL: a batch is split over torch's number of threads. The checks are the scene's
compiled checker's (:mod:`mammrl.scene.compiled`), the random draws the planning stream's
(:func:`mammrl.problem.sampling.keyed_draw`), so a query's path does not depend on its batch.
The network's float32 sums run in another order than torch's BLAS, so paths agree with the
TorchRL environment's rollout to float32 rounding (``tests/planners/test_compiled.py``).

Supported actors: SAC's (tanh-squashed Gaussian) and TD3's (tanh) over a goal-conditioned MLP
with ReLU (:class:`~mammrl.agents.networks.GoalInput`), the network's layout input included, or
over the arm-attention network with ReLU (:class:`~mammrl.agents.arm_attention.ArmAttentionNet`:
the encoder per arm, the attention blocks, the per-arm head, and on a fixed cell the box
tokens of a network that reads obstacles, encoded once); :func:`compile_policy` returns None
for any other (a layout's or a family template's boxes change per query), which then plans by
``rollout="fast"``.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
import torch

from mammrl.problem.sampling import keyed_draw, row_key
from mammrl.scene.compiled import (
    kernel_own_geometry,
    kernel_segment,
    kernel_valid,
    kernel_workspace,
    set_layout,
)

__all__ = ["CompiledPolicy", "compile_policy", "plan_compiled"]

#: the status of a query in the kernel's output
SOLVED, NOT_REACHED, INVALID = 0, 1, 2
_FEATURES = {"q": 0, "goal": 1, "delta": 2}
#: a batch is split over threads (as many as torch's) only with at least this many queries each
_MIN_PER_THREAD = 4


@dataclass(frozen=True)
class CompiledPolicy:
    """An actor's MLP for the kernel. ``weights`` (out, in) and ``biases`` are float32 views of
    the network's own parameters, not copies: a training run's in-place updates between its
    evaluations are what the next plan computes with."""

    weights: Any  # numba typed Lists: one kernel type for any number of layers or blocks
    biases: Any
    features: np.ndarray  # int64 codes of GoalInput.features (q 0, goal 1, delta 2)
    centre: np.ndarray
    radius: np.ndarray
    alpha: np.float32  # the network's delta feature divides by it
    sac: bool  # SAC's loc/scale head (else TD3's tanh)
    clamp: float  # |mean| is clamped to this (SAC: safe tanh; TD3: its TanhModule's clamp)
    softplus_bias: np.float32  # SAC's scale = softplus(x + bias) + min, clamped to >= lb
    softplus_min: np.float32
    scale_lb: np.float32
    layout: Any  # (layout_index, centre, radius) of the network's layout input, or None
    #: the arm-attention body's other arrays (``weights`` and ``biases`` are then its encoder's):
    #: (arms, heads, LayerNorm eps, base features (arms, 9), then per block lists of norm1
    #: weight and bias, qkv weight and bias, out weight and bias, norm2 weight and bias, the
    #: feed-forward layers' weights and biases, then the head's weight and bias, then the fixed
    #: boxes' tokens as the box encoder writes them (F, embed): a cell's boxes do not move, so
    #: their encoding is computed once); arms 0: an MLP
    arms: tuple
    #: the network's obstacle-velocity input among moving obstacles: (velocity_index, its
    #: scale), or None
    velocity: Any = None
    #: the arm network that reads a fixed cell's boxes (else None): its box tokens are encoded
    #: again (:meth:`refresh`) whenever its box encoder's weights have changed in place
    box_body: Any = None
    #: the box encoder's update counters its tokens were last encoded at
    _seen: list = field(default_factory=list, repr=False, compare=False)

    def refresh(self) -> None:
        """Re-encode the fixed boxes' tokens if the box encoder was updated since (a training
        run's evaluations plan with the learner's current weights, as the views give the rest)."""
        if self.box_body is None:
            return
        version = _versions(self.box_body.box_encoder)
        if self._seen != [version]:
            self.arms[-1][:] = _fixed_box_tokens(self.box_body)
            self._seen[:] = [version]


def _versions(module: torch.nn.Module) -> tuple[int, ...]:
    """The in-place update counters of a module's parameters."""
    return tuple(p._version for p in module.parameters())


def _arrays(arrays) -> Any:
    """The arrays (float32, C-contiguous, all of one rank, at least one) as a numba typed List
    holding the arrays themselves, not copies. A list's kernel type does not depend on its
    length, so one compiled kernel serves networks of any depth (a tuple's type would: one
    compile each)."""
    arrays = tuple(arrays)
    if not arrays or any(a.dtype != np.float32 or not a.flags.c_contiguous for a in arrays):
        raise ValueError("the kernel reads one or more C-contiguous float32 arrays")
    return _typed_list(arrays)


@numba.njit(cache=True)
def _typed_list(arrays):
    """A typed List of a tuple's arrays, built in compiled code: the List's own functions then
    come from numba's cache, where a List built in Python compiles them in every process."""
    out = numba.typed.List()
    for a in arrays:
        out.append(a)
    return out


def _no_arms() -> tuple:
    """The ``arms`` arrays of an MLP actor: no arms, empty arrays of the same types."""
    v, w = np.zeros(0, dtype=np.float32), np.zeros((0, 0), dtype=np.float32)
    vs, ws = _arrays([v]), _arrays([w])
    block = (vs, vs, ws, vs)  # the types of a norm's weight and bias, then a layer's
    return (0, 1, np.float32(0.0), w, *block, ws, vs, *block, ws, vs, w, v, w)


def _arms_arrays(body: Any) -> tuple | None:
    """The ``arms`` arrays (views) of an ArmAttentionNet actor body with ReLU and a per-arm
    head, with its encoder's (weights, biases); None for any other network. A body that reads
    obstacles is computed on a fixed cell only (its boxes the scene's, not a layout's or a
    family's rows): its box tokens are then encoded here, and again when the box encoder
    changes (:meth:`CompiledPolicy.refresh`)."""
    from mammrl.agents.arm_attention import ArmAttentionNet
    from mammrl.agents.networks import linear_relu_layers

    if not (isinstance(body, ArmAttentionNet) and body.per_arm and isinstance(body.head, torch.nn.Linear)):
        return None
    if body.takes_layout or body.reads_cells:  # boxes that change per query: not in the kernel
        return None
    linear, blocks = linear_relu_layers(body.encoder), list(body.blocks)
    if linear is None or not blocks:
        return None
    eps = blocks[0].norm1.eps  # one eps for every LayerNorm
    for b in blocks:
        ff = list(b.ff)
        if not (len(ff) == 3 and isinstance(ff[1], torch.nn.ReLU) and b.norm1.eps == b.norm2.eps == eps):
            return None

    def view(t):
        return t.detach().numpy()

    def each(get):
        return _arrays(view(get(b)) for b in blocks)

    arms = (
        int(body.arms),
        int(blocks[0].heads),
        np.float32(eps),
        np.ascontiguousarray(body.base.detach().cpu().numpy(), dtype=np.float32),
        each(lambda b: b.norm1.weight), each(lambda b: b.norm1.bias),
        each(lambda b: b.qkv.weight), each(lambda b: b.qkv.bias),
        each(lambda b: b.out.weight), each(lambda b: b.out.bias),
        each(lambda b: b.norm2.weight), each(lambda b: b.norm2.bias),
        each(lambda b: b.ff[0].weight), each(lambda b: b.ff[0].bias),
        each(lambda b: b.ff[2].weight), each(lambda b: b.ff[2].bias),
        view(body.head.weight), view(body.head.bias),
        _fixed_box_tokens(body),
    )  # fmt: skip
    return arms, [(m.weight, m.bias) for m in linear]


def _fixed_box_tokens(body: Any) -> np.ndarray:
    """(F, embed) float32: the box encoder's output for a fixed cell's boxes (no rows when the
    body reads no obstacles or the cell has no boxes)."""
    embed = body.blocks[0].qkv.weight.shape[1]
    if not body.obstacles or len(body.fixed_boxes) == 0:
        return np.zeros((0, embed), dtype=np.float32)
    with torch.no_grad():
        return np.ascontiguousarray(body.box_encoder(body.fixed_boxes).cpu().numpy(), dtype=np.float32)


def compile_policy(plain: Any) -> CompiledPolicy | None:
    """The :class:`CompiledPolicy` of a ``_PlainPolicy`` whose actor the kernel computes (SAC or
    TD3 over a GoalInput MLP of Linear and ReLU, or over an ArmAttentionNet); else None."""
    from tensordict.nn.utils import biased_softplus

    if plain.kind not in ("sac", "td3"):
        return None
    net, f32 = plain.net, np.float32
    tensors = list(net.parameters())  # every weight the kernel reads, the encoder's or the MLP's included
    if any(t.dtype != torch.float32 or t.device.type != "cpu" or not t.is_contiguous() for t in tensors):
        return None  # the kernel reads float32 CPU memory in place
    layers, head = plain._layers, plain._head
    if layers is None:  # an arm-attention body (SAC's with its head after it)
        body = getattr(net, "body", net) if plain.kind == "sac" else net
        head = getattr(net, "head", None) if plain.kind == "sac" else None
        found = _arms_arrays(body)
        if found is None:
            return None
        arms, layers = found
        net = body
    else:
        arms = _no_arms()
    sp_bias = sp_min = lb = f32(0.0)
    if plain.kind == "sac":
        mapping = getattr(head, "scale_mapping", None)
        if not isinstance(mapping, biased_softplus):
            return None
        sp_bias, sp_min, lb = f32(mapping.bias), f32(mapping.min_val), f32(head.scale_lb)
        clamp = 1.0 - float(torch.finfo(torch.float32).resolution)
    else:
        squash = plain._squash
        trivial = squash.non_trivial
        if any(bool(v) for v in trivial.values()) if isinstance(trivial, dict) else bool(trivial):
            return None  # an action box other than [-1, 1]
        clamp = 1.0 - float(torch.finfo(torch.float32).resolution) if squash.clamp else 1.0

    def arr(x):
        return np.ascontiguousarray(x.detach().cpu().numpy(), dtype=np.float32)

    layout = None
    if getattr(net, "takes_layout", False):
        layout = (net.layout_index.cpu().numpy(), arr(net.layout_centre), arr(net.layout_radius))
    velocity = None
    if getattr(net, "takes_velocity", False):
        velocity = (net.velocity_index.cpu().numpy(), arr(net.velocity_scale))
    box_body = net if getattr(net, "obstacles", False) and arms[0] > 0 and len(arms[-1]) else None
    return CompiledPolicy(
        weights=_arrays(w.detach().numpy() for w, _ in layers),  # views: no copy
        biases=_arrays(b.detach().numpy() for _, b in layers),
        features=np.array([_FEATURES[f] for f in net.features], dtype=np.int64),
        centre=arr(net.centre),
        radius=arr(net.radius),
        alpha=f32(net.alpha),
        sac=plain.kind == "sac",
        clamp=clamp,
        softplus_bias=sp_bias,
        softplus_min=sp_min,
        scale_lb=lb,
        layout=layout,
        arms=arms,
        velocity=velocity,
        box_body=box_body,
    )


def plan_compiled(
    policy: CompiledPolicy,
    checker: Any,
    start64: np.ndarray,
    goal64: np.ndarray,
    keys: np.ndarray,
    layouts: np.ndarray | None,
    *,
    alpha: float,
    noise_std: float,
    tolerance: float,
    max_steps: int,
    substeps: int,
    exact_step: float | None,
    validate_step: float,
    final_approach: bool,
    sampling_always: bool,
    patience: int,
    action_noise: float | None,
    give_up: int,
    sample_give_up: int,
    attempts: int,
    lazy_attempts: bool,
    shortcut: bool,
) -> tuple[list[np.ndarray | None], np.ndarray, list[np.ndarray | None]]:
    """Plan queries from exactly start64 to exactly goal64 ((B, dof) float64; the rollouts and
    the checks start from their float32 values, as the environment and ``validate_paths`` do);
    ``keys`` (B,): each query's stream (attempt a plans from its sub-stream a); ``layouts``
    (B, K, 9) or None. Returns the paths, the status per query (SOLVED, NOT_REACHED,
    INVALID) and, per query without a path, its closest approach: the waypoints from exactly
    its start to the point nearest the goal that any attempt reached, each move between them
    certified at ``validate_step`` (with ``exact_step == validate_step``; else the start
    alone)."""
    policy.refresh()
    n, dof = start64.shape
    start32, goal32 = start64.astype(np.float32), goal64.astype(np.float32)
    f32 = np.float32
    extra = np.zeros((n, 0), dtype=np.float32)
    if layouts is None:
        boxes, lay = np.zeros(0, dtype=np.int64), np.zeros((n, 0, 9))
    else:
        boxes, lay = checker.layout_boxes, np.ascontiguousarray(layouts, dtype=np.float64)
        if policy.layout is not None:
            index, centre, radius = policy.layout
            flat = lay.reshape(n, -1)[:, index].astype(np.float32)
            extra = np.ascontiguousarray((flat - centre) / radius, dtype=np.float32)
    tables = checker.kernel_tables()
    out = np.zeros((n, max_steps + 2, dof))
    length = np.zeros(n, dtype=np.int64)
    status = np.zeros(n, dtype=np.int64)
    args = (
        np.ascontiguousarray(start32, dtype=np.float32),
        np.ascontiguousarray(goal32, dtype=np.float32),
        np.ascontiguousarray(start64, dtype=np.float64),
        np.ascontiguousarray(goal64, dtype=np.float64),
        np.ascontiguousarray(keys, dtype=np.uint64),
        extra,
        policy.weights,
        policy.biases,
        policy.features,
        policy.centre,
        policy.radius,
        policy.alpha,
        policy.sac,
        f32(policy.clamp),
        policy.softplus_bias,
        policy.softplus_min,
        policy.scale_lb,
        policy.arms,
        f32(alpha),
        f32(noise_std),
        f32(tolerance),
        int(max_steps),
        int(substeps),
        -1.0 if exact_step is None else float(exact_step),
        float(validate_step),
        bool(final_approach),
        bool(sampling_always),
        int(patience),
        f32(-1.0 if action_noise is None else action_noise),
        int(give_up),
        int(sample_give_up),
        int(attempts),
        bool(lazy_attempts),
        bool(shortcut),
        tables,
        boxes,
        lay,
        out,
        length,
        status,
    )
    split_queries(_plan_queries, n, args)
    paths, approaches = [], []
    for i in range(n):
        path, near = None, None
        if status[i] == SOLVED:
            path = out[i, : length[i]].copy()
            path[0], path[-1] = start64[i], goal64[i]
        else:
            near = out[i, : length[i]].copy()
            near[0] = start64[i]
        paths.append(path)
        approaches.append(near)
    return paths, status, approaches


def split_queries(kernel: Any, n: int, args: tuple) -> None:
    """``kernel(lo, hi, *args)`` over queries 0 .. n - 1, split over torch's number of threads
    (the kernel runs without the GIL), at least ``_MIN_PER_THREAD`` queries each."""
    threads = max(1, min(torch.get_num_threads(), n // _MIN_PER_THREAD))
    if threads == 1:
        kernel(0, n, *args)
        return
    bounds = np.linspace(0, n, threads + 1).astype(int)
    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(lambda k: kernel(bounds[k], bounds[k + 1], *args), range(threads)))


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def _mlp(x, weights, biases, hidden, y):
    """y = the MLP's output for input x: ReLU between the layers, each output a float32 dot
    product over torch's (out, in) weight rows (summed in vector lanes: reassociation is allowed
    here alone; a row's numbers still do not depend on the others), four rows at a time so that
    each input is loaded once per four; ``hidden``: two scratch rows as wide as the widest
    layer."""
    src = x
    for layer in range(len(weights)):
        w, b = weights[layer], biases[layer]
        last = layer == len(weights) - 1
        dst = y if last else hidden[layer % 2, : w.shape[0]]
        n_out, n_in = w.shape
        j = 0
        while j + 4 <= n_out:
            a0 = a1 = a2 = a3 = np.float32(0.0)
            for k in range(n_in):
                s = src[k]
                a0 += w[j, k] * s
                a1 += w[j + 1, k] * s
                a2 += w[j + 2, k] * s
                a3 += w[j + 3, k] * s
            _relu_out(dst, j, a0 + b[j], last)
            _relu_out(dst, j + 1, a1 + b[j + 1], last)
            _relu_out(dst, j + 2, a2 + b[j + 2], last)
            _relu_out(dst, j + 3, a3 + b[j + 3], last)
            j += 4
        for r in range(j, n_out):
            acc = np.float32(0.0)
            for k in range(n_in):
                acc += w[r, k] * src[k]
            _relu_out(dst, r, acc + b[r], last)
        src = dst


@numba.njit(cache=True, inline="always")
def _relu_out(dst, j, v, last):
    dst[j] = v if last or v > 0 else np.float32(0.0)


@numba.njit(cache=True, fastmath=False)
def _layer_norm(x, w, b, eps, y):
    """torch's LayerNorm of one token (float32, the biased variance)."""
    d = x.shape[0]
    mean = np.float32(0.0)
    for e in range(d):
        mean += x[e]
    mean /= np.float32(d)
    var = np.float32(0.0)
    for e in range(d):
        var += (x[e] - mean) * (x[e] - mean)
    inv = np.float32(1.0) / np.float32(math.sqrt(var / np.float32(d) + eps))
    for e in range(d):
        y[e] = (x[e] - mean) * inv * w[e] + b[e]


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def _dense(x, w, b, y, relu):
    """y[i] = w @ x[i] + b for every token i (ReLU'd if ``relu``): four weight rows at a time,
    read once for all the tokens; each output a float32 dot product (summed in vector lanes)."""
    n_out, n_in = w.shape
    r = 0
    while r + 4 <= n_out:
        for i in range(x.shape[0]):
            a0 = a1 = a2 = a3 = np.float32(0.0)
            for k in range(n_in):
                s = x[i, k]
                a0 += w[r, k] * s
                a1 += w[r + 1, k] * s
                a2 += w[r + 2, k] * s
                a3 += w[r + 3, k] * s
            _relu_out(y[i], r, a0 + b[r], not relu)
            _relu_out(y[i], r + 1, a1 + b[r + 1], not relu)
            _relu_out(y[i], r + 2, a2 + b[r + 2], not relu)
            _relu_out(y[i], r + 3, a3 + b[r + 3], not relu)
        r += 4
    for rr in range(r, n_out):
        for i in range(x.shape[0]):
            acc = np.float32(0.0)
            for k in range(n_in):
                acc += w[rr, k] * x[i, k]
            _relu_out(y[i], rr, acc + b[rr], not relu)


@numba.njit(cache=True, fastmath=False)
def _arms_forward(x, nf, enc_w, enc_b, arms, y):
    """y = the arm-attention network's output for the joint features x (feature-major, as the
    MLP reads them): each arm's token (its joints' features, its base) through the encoder, the
    attention blocks across the arms, the per-arm head laid out in joint order per output
    block (:class:`~mammrl.agents.arm_attention.ArmAttentionNet`); a fixed cell's box tokens
    (already encoded) join the arms' in every block, and the head reads the arms'."""
    (m, heads, eps, base, n1w, n1b, qkvw, qkvb, outw, outb, n2w, n2b, f1w, f1b, f2w, f2b, hw, hb, bx) = arms
    dof = x.shape[0] // nf
    n = dof // m
    d = enc_w[len(enc_w) - 1].shape[0]
    k = hw.shape[0] // n
    f32 = np.float32
    tm = m + bx.shape[0]  # the tokens: the arms', then the boxes'
    tok = np.empty((m, nf * n + base.shape[1]), dtype=f32)
    xs, hs = np.empty((tm, d), dtype=f32), np.empty((tm, d), dtype=f32)
    o, t = np.empty((tm, d), dtype=f32), np.empty((tm, d), dtype=f32)
    sc = np.empty(tm, dtype=f32)
    for i in range(m):
        for f in range(nf):
            for jj in range(n):
                tok[i, f * n + jj] = x[f * dof + i * n + jj]
        for c in range(base.shape[1]):
            tok[i, nf * n + c] = base[i, c]
    src = tok
    for layer in range(len(enc_w)):  # the encoder, ReLU between its layers
        last = layer == len(enc_w) - 1
        dst = xs[:m] if last else np.empty((m, enc_w[layer].shape[0]), dtype=f32)
        _dense(src, enc_w[layer], enc_b[layer], dst, not last)
        src = dst
    for i in range(bx.shape[0]):
        for e in range(d):
            xs[m + i, e] = bx[i, e]
    qkv = np.empty((tm, 3 * d), dtype=f32)
    dh = d // heads
    root = f32(math.sqrt(dh))
    for blk in range(len(qkvw)):
        nq = m if blk == len(qkvw) - 1 else tm  # the last block: only what the head reads
        for i in range(tm):
            _layer_norm(xs[i], n1w[blk], n1b[blk], eps, hs[i])
        _dense(hs, qkvw[blk], qkvb[blk], qkv, False)
        for h in range(heads):
            for i in range(nq):
                top = f32(-np.inf)
                for j in range(tm):
                    acc = f32(0.0)
                    for e in range(dh):
                        acc += qkv[i, h * dh + e] * qkv[j, d + h * dh + e]
                    sc[j] = acc / root
                    top = max(top, sc[j])
                total = f32(0.0)
                for j in range(tm):
                    sc[j] = f32(math.exp(sc[j] - top))
                    total += sc[j]
                for j in range(tm):
                    sc[j] = sc[j] / total
                for e in range(dh):
                    acc = f32(0.0)
                    for j in range(tm):
                        acc += sc[j] * qkv[j, 2 * d + h * dh + e]
                    o[i, h * dh + e] = acc
        _dense(o[:nq], outw[blk], outb[blk], t[:nq], False)
        for i in range(nq):
            for e in range(d):
                xs[i, e] += t[i, e]
            _layer_norm(xs[i], n2w[blk], n2b[blk], eps, hs[i])
        ff = np.empty((nq, f1w[blk].shape[0]), dtype=f32)
        _dense(hs[:nq], f1w[blk], f1b[blk], ff, True)
        _dense(ff, f2w[blk], f2b[blk], t[:nq], False)
        for i in range(nq):
            for e in range(d):
                xs[i, e] += t[i, e]
    out = np.empty((m, k * n), dtype=f32)
    _dense(xs[:m], hw, hb, out, False)
    for i in range(m):
        for kk in range(k):
            for jj in range(n):
                y[(kk * m + i) * n + jj] = out[i, kk * n + jj]


@numba.njit(cache=True, fastmath=False)
def _softplus(x):
    return x if x > np.float32(20.0) else np.float32(math.log1p(math.exp(x)))


@numba.njit(cache=True, fastmath=False)
def _norm32(v):
    s = np.float32(0.0)
    for j in range(v.shape[0]):
        s += v[j] * v[j]
    return np.float32(math.sqrt(s))


@numba.njit(cache=True, fastmath=False)
def _dist32(a, b):
    s = np.float32(0.0)
    for j in range(a.shape[0]):
        d = a[j] - b[j]
        s += d * d
    return np.float32(math.sqrt(s))


@numba.njit(cache=True, fastmath=False)
def _dist64(a, b):
    s = 0.0
    for j in range(a.shape[0]):
        d = a[j] - b[j]
        s += d * d
    return math.sqrt(s)


@numba.njit(cache=True, fastmath=False)
def goal_features(x, q, g, features, centre, radius, nalpha):
    """The first ``len(features) * dof`` numbers of the network's input ``x`` for q and the goal
    g (float32): per feature code (q 0, goal 1, delta 2) as :class:`~mammrl.agents.networks.GoalInput`
    computes them."""
    dof = q.shape[0]
    for f in range(features.shape[0]):
        code = features[f]
        for j in range(dof):
            if code == 0:
                x[f * dof + j] = (q[j] - centre[j]) / radius[j]
            elif code == 1:
                x[f * dof + j] = (g[j] - centre[j]) / radius[j]
            else:
                x[f * dof + j] = (g[j] - q[j]) / nalpha


@numba.njit(cache=True, fastmath=False)
def _segment(a32, b32, step, certified, tables, geo, half, work, a64, b64):
    """The checker's segment rule on two float32 configurations (as float64)."""
    for j in range(a32.shape[0]):
        a64[j], b64[j] = a32[j], b32[j]
    return kernel_segment(a64, b64, step, certified, tables, geo, half, work)


@numba.njit(cache=True, fastmath=False)
def _rollout(
    s, g, key, sample, bound, s64, g64, x_extra, net, mdp, tables, geo, half, work, pts, snapped_out, closest,
    scratch,
):  # fmt: skip
    """One rollout from s to g (float32): its waypoints into ``pts`` (float64 values of the
    float32 states); returns how many (0: the goal was not reached, or the row was stopped
    once it could not end within ``bound``). ``snapped_out[0]``: the last step was the final
    approach's, so the path's last point is the goal itself. ``closest``: the distance to the
    goal of the rollout's closest approach and that point's index in ``pts``."""
    (weights, biases, features, centre, radius, nalpha, sac, clamp, sp_bias, sp_min, lb, arms) = net
    (alpha, noise_std, tol, max_steps, substeps, exact, vstep, approach, always, patience, noise, give_up,
     sample_give_up) = mdp  # fmt: skip
    dof = s.shape[0]
    x, hidden, y, q, qh, a, a64, b64, p32 = scratch
    nf = features.shape[0]
    for j in range(dof):
        q[j] = s[j]
        pts[0, j] = s[j]
    npts = 1
    best = _dist32(q, g)
    closest[0], closest[1] = best, 0
    stall = 0
    stuck = sample and always
    length, last = 0.0, s64.copy()  # a sampled row's length so far, from the query's own start
    snapped_out[0] = False
    for t in range(max_steps):
        # the network's input, then its output
        goal_features(x, q, g, features, centre, radius, nalpha)
        for e in range(x_extra.shape[0]):
            x[nf * dof + e] = x_extra[e]
        if arms[0] > 0:
            _arms_forward(x, nf, weights, biases, arms, y)
        else:
            _mlp(x, weights, biases, hidden, y)
        for j in range(dof):
            m = math.tanh(y[j])
            m = np.float32(m)
            a[j] = min(max(m, -clamp), clamp)
        if stuck:
            for j in range(dof):
                eps = np.float32(keyed_draw(key, 2 * t + 1, dof, j))
                if noise >= 0:
                    a[j] = min(max(a[j] + noise * eps, np.float32(-1.0)), np.float32(1.0))
                else:
                    scale = max(_softplus(y[dof + j] + sp_bias) + sp_min, lb)
                    v = np.float32(math.tanh(y[j] + eps * scale))
                    a[j] = min(max(v, -clamp), clamp)
        near = False
        if approach and _dist32(g, q) <= alpha:
            if _segment(q, g, vstep, True, tables, geo, half, work, a64, b64):
                near = True
                for j in range(dof):
                    a[j] = (g[j] - q[j]) / alpha
        # the MDP's step: project, propose, check, settle
        norm = _norm32(a)
        div = norm if norm > np.float32(1.0) else np.float32(1.0)
        for j in range(dof):
            qh[j] = q[j] + alpha * (a[j] / div)
            if noise_std > 0:
                qh[j] = qh[j] + noise_std * np.float32(keyed_draw(key, 2 * t, dof, j))
        if exact > 0:
            ok = _segment(q, qh, exact, True, tables, geo, half, work, a64, b64)
        else:
            ok = True
            for k in range(1, substeps + 1):
                frac = np.float32(k) / np.float32(substeps)
                for j in range(dof):
                    p32[j] = q[j] + frac * (qh[j] - q[j])
                    a64[j] = p32[j]
                if not kernel_valid(a64, tables, geo, half, work):
                    ok = False
                    break
        if ok:
            for j in range(dof):
                q[j] = qh[j]
        dist = _dist32(q, g)
        if dist < best - np.float32(1e-3):
            stall = 0
        else:
            stall += 1
        best = min(best, dist)
        moved = False
        if ok:  # a refused move (or none at all) repeats the point: the path keeps it once
            for j in range(dof):
                pts[npts, j] = q[j]
                moved |= pts[npts, j] != pts[npts - 1, j]
            npts += moved
            if dist < closest[0]:
                closest[0], closest[1] = dist, npts - 1
        if dist <= tol:
            if near:  # the final approach was commanded to the exact goal: its point is dropped
                npts -= 1
                snapped_out[0] = True
            return npts
        if sample:
            stuck = always or (not ok) or stall >= patience
            if moved:
                length += _dist64(pts[npts - 1], last)
                for j in range(dof):
                    last[j] = pts[npts - 1, j]
            if length + _dist64(g64, last) > bound + 1e-9:
                return 0
            if sample_give_up > 0 and stall >= sample_give_up:
                return 0  # no progress for sample_give_up steps: it ends unreached
        elif give_up > 0 and stall >= give_up:
            return 0  # the mean made no progress for give_up steps: it ends unreached, samples take over
    return 0


@numba.njit(cache=True, fastmath=False)
def _path_cost(pts, n, s64, g64):
    """The cost of the path from exactly s64 through pts[1:n] to exactly g64 (float64)."""
    if n == 1:
        return _dist64(g64, s64)
    c = _dist64(pts[1], s64)
    for i in range(2, n):
        c += _dist64(pts[i], pts[i - 1])
    return c + _dist64(g64, pts[n - 1])


@numba.njit(cache=True, fastmath=False)
def _candidate_valid(pts, n, snapped, g32, certified_moves, vstep, tables, geo, half, work, a64, b64):
    """``validate_paths`` of the path pts[:n] then the goal: both ends valid and every segment
    certified at ``vstep``, the moves' segments (and the final approach's) skipped where the
    rollout already certified them at that spacing."""
    dof = g32.shape[0]
    for j in range(dof):
        a64[j] = pts[0, j]
    if not kernel_valid(a64, tables, geo, half, work):
        return False
    for j in range(dof):
        a64[j] = g32[j]
    if not kernel_valid(a64, tables, geo, half, work):
        return False
    if not certified_moves:
        for i in range(1, n):
            if not kernel_segment(pts[i - 1], pts[i], vstep, True, tables, geo, half, work):
                return False
    if certified_moves and snapped:
        return True
    for j in range(dof):
        a64[j], b64[j] = pts[n - 1, j], g32[j]
    return kernel_segment(a64, b64, vstep, True, tables, geo, half, work)


@numba.njit(cache=True, nogil=True)
def _plan_queries(
    lo, hi, start, goal, start64, goal64, keys, extra, weights, biases, features, centre, radius, nalpha,
    sac, clamp, sp_bias, sp_min, lb, arms, alpha, noise_std, tol, max_steps, substeps, exact, vstep,
    approach, always, patience, noise, give_up, sample_give_up, attempts, lazy, shortcut, tables, boxes, lay,
    out, out_len, status,
):  # fmt: skip
    """The procedure (module docstring) of queries lo .. hi - 1; without the GIL, so that
    threads plan other queries beside it."""
    dof = start.shape[1]
    net = (weights, biases, features, centre, radius, nalpha, sac, clamp, sp_bias, sp_min, lb, arms)
    mdp = (
        alpha,
        noise_std,
        tol,
        max_steps,
        substeps,
        exact,
        vstep,
        approach,
        always,
        patience,
        noise,
        give_up,
        sample_give_up,
    )
    width = 0
    for layer in range(len(weights)):
        width = max(width, weights[layer].shape[0])
    n_x, n_y = weights[0].shape[1], weights[len(weights) - 1].shape[0]
    if arms[0] > 0:  # the arm network reads every joint's features, writes its outputs per joint
        n_x, n_y = features.shape[0] * dof, arms[16].shape[0] * arms[0]
    certified_moves = exact > 0 and exact == vstep
    for i in range(lo, hi):
        geo, half = tables[0], tables[1]
        if boxes.shape[0]:
            geo, half = kernel_own_geometry(geo, half)
            set_layout(0, geo, half, (boxes, lay[i : i + 1]))
        work = kernel_workspace(geo, dof)
        scratch = (
            np.zeros(n_x, dtype=np.float32),
            np.zeros((2, width), dtype=np.float32),
            np.zeros(n_y, dtype=np.float32),
            np.zeros(dof, dtype=np.float32),
            np.zeros(dof, dtype=np.float32),
            np.zeros(dof, dtype=np.float32),
            np.zeros(dof),
            np.zeros(dof),
            np.zeros(dof, dtype=np.float32),
        )
        a64, b64 = scratch[6], scratch[7]
        s64, g64 = start64[i], goal64[i]
        pts = np.zeros((max_steps + 2, dof))
        best = np.zeros((max_steps + 2, dof))
        best_n, best_cost, reached = 0, np.inf, False
        snapped = np.zeros(1, dtype=np.bool_)
        closest = np.zeros(2)
        near = np.zeros((max_steps + 2, dof))  # the closest approach of all attempts, its path there
        near_n, near_d = 1, _dist32(start[i], goal[i])
        near[0] = start64[i]
        if _dist32(start[i], goal[i]) <= tol:  # the goal holds at the start: the straight segment
            for j in range(dof):
                pts[0, j], pts[1, j] = start[i, j], g64[j]
            reached, attempts_left = True, 0
            if _candidate_valid(pts, 1, False, goal[i], False, vstep, tables, geo, half, work, a64, b64):
                best_n = 2
                best[:2] = pts[:2]
        else:
            attempts_left = attempts
        for att in range(attempts_left):
            if lazy and best_n > 0:
                break  # the mean's path is valid: no sampled attempts
            sample = att > 0
            m = _rollout(
                start[i], goal[i], row_key(keys[i], att), sample, best_cost, s64, g64, extra[i], net, mdp,
                tables, geo, half, work, pts, snapped, closest, scratch,
            )  # fmt: skip
            if closest[0] < near_d:
                near_d, near_n = closest[0], int(closest[1]) + 1
                near[1:near_n] = pts[1:near_n]
            if m == 0:
                continue
            # the path's points, repeated ones (refused moves) already left out, then the goal
            for j in range(dof):
                pts[m, j] = g64[j]
            m += 1
            reached = True
            cost = _path_cost(pts, m - 1, s64, g64)
            if cost < best_cost and _candidate_valid(
                pts, m - 1, snapped[0], goal[i], certified_moves, vstep, tables, geo, half, work, a64, b64
            ):
                best_cost, best_n = cost, m
                best[:m] = pts[:m]
        if best_n == 0:
            status[i] = INVALID if reached else NOT_REACHED
            if not certified_moves:  # the moves were not certified: the approach is the start alone
                near_n = 1
            out[i, :near_n] = near[:near_n]
            out_len[i] = near_n
            continue
        status[i] = SOLVED
        if not shortcut:
            out[i, :best_n] = best[:best_n]
            out_len[i] = best_n
            continue
        # greedy shortcut: from each kept waypoint the farthest later one in sight
        k, cur = 0, 0
        out[i, 0] = best[0]
        while cur < best_n - 1:
            nxt = cur + 1
            for j in range(best_n - 1, cur, -1):
                if j == cur + 1 or kernel_segment(best[cur], best[j], vstep, True, tables, geo, half, work):
                    nxt = j
                    break
            k += 1
            out[i, k] = best[nxt]
            cur = nxt
        out_len[i] = k + 1
