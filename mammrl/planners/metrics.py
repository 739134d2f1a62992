"""Path metrics shared by every planner and the evaluation.

- cost: the sum of the joint-space Euclidean lengths of the segments (radians);
- roughness (the paper's definition, Table 3): the mean over the path of the squared second
  derivative, ``(1/T) sum_t ||d^2 q_t / dt^2||^2``. Planners space their waypoints very
  differently, so the path is first resampled at ``n`` points of uniform arc length and the
  second derivative is taken by central differences in the arc-length parameter
  ``s in [0, 1]`` (``h = 1 / (n - 1)``): a straight path has roughness 0 whatever its
  waypoints, and the figure does not depend on how many waypoints a planner emits.
"""

from __future__ import annotations

import numpy as np

from mammrl.planners.result import path_cost

__all__ = ["path_cost", "resample_arc_length", "roughness"]


def resample_arc_length(path: np.ndarray, n: int = 101) -> np.ndarray:
    """(n, dof) points at uniform arc length along the polyline ``path`` (L, dof)."""
    path = np.asarray(path, dtype=np.float64)
    if path.ndim != 2 or len(path) < 2:
        raise ValueError(f"path must have shape (L >= 2, dof), got {path.shape}")
    if n < 3:
        raise ValueError(f"n must be >= 3, got {n}")
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] == 0:
        return np.repeat(path[:1], n, axis=0)
    targets = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(targets, s, path[:, d]) for d in range(path.shape[1])], axis=1)


def roughness(path: np.ndarray, n: int = 101) -> float:
    """The paper's roughness of ``path`` on its arc-length resampling (see the module doc)."""
    q = resample_arc_length(path, n)
    h = 1.0 / (n - 1)
    second = (q[2:] - 2 * q[1:-1] + q[:-2]) / h**2
    return float(np.mean(np.sum(second**2, axis=1)))
