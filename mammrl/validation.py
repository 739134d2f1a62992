"""Input checks shared by the scene, the environment and the planners.

Every public entry point that takes configurations passes them through :func:`as_batch`
(or :func:`as_array`, its twin without tensors), so that a wrong shape, a non-numeric type or
a NaN gets the same clear message everywhere.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = ["NUMPY_DTYPES", "as_array", "as_batch", "check_device", "check_segments", "read_json"]

#: torch float dtypes and their numpy twins
NUMPY_DTYPES = {torch.float64: np.float64, torch.float32: np.float32, torch.float16: np.float16}


def as_batch(
    x: Any,
    dim: int,
    *,
    name: str = "q",
    device: torch.device | str = "cpu",
    dtype: torch.dtype = torch.float32,
) -> tuple[torch.Tensor, bool]:
    """Convert ``x`` of shape (B, dim) or (dim,) to a finite (B, dim) tensor.

    Returns the tensor and whether the input was batched. Raises ``TypeError`` for
    non-numeric input and ``ValueError`` for a wrong shape or non-finite values, each
    naming ``name``, the offending value and what was expected.
    """
    if not isinstance(x, torch.Tensor):
        if dtype in NUMPY_DTYPES and torch.device(device).type == "cpu":  # numpy's checks: microseconds
            arr, batched = as_array(x, dim, name=name, dtype=NUMPY_DTYPES[dtype])
            return torch.from_numpy(arr), batched
        x = torch.from_numpy(np.ascontiguousarray(_numeric(x, name)))
    else:
        _check_real(x, name)
    _check_shape(tuple(x.shape), dim, name)
    batched = x.ndim == 2
    t = x.to(device=device, dtype=dtype)
    if not batched:
        t = t.unsqueeze(0)
    cpu = t.device.type == "cpu" and dtype in NUMPY_DTYPES
    if not (np.isfinite(t.detach().numpy()).all() if cpu else bool(torch.isfinite(t).all())):
        _non_finite(t, name)
    return t, batched


def as_array(x: Any, dim: int, *, name: str = "q", dtype: Any = np.float64) -> tuple[np.ndarray, bool]:
    """:func:`as_batch` without tensors: ``x`` (a CPU tensor, array or nested list) as a
    finite contiguous (B, dim) array of ``dtype``, and whether it was batched; the same
    errors. Where a caller needs no tensor, this costs microseconds instead of torch calls."""
    if isinstance(x, torch.Tensor):
        _check_real(x, name)
        x = x.detach().cpu()
        x = (x if x.dtype in NUMPY_DTYPES or not x.is_floating_point() else x.double()).numpy()
    arr = np.asarray(_numeric(x, name), dtype=dtype)
    _check_shape(arr.shape, dim, name)
    batched = arr.ndim == 2
    arr = np.ascontiguousarray(arr if batched else arr[None])
    if not np.isfinite(arr).all():
        _non_finite(torch.from_numpy(arr), name)
    return arr, batched


def _check_real(x: torch.Tensor, name: str) -> None:
    """A tensor of real numbers, else a ``TypeError`` naming ``name``."""
    if x.dtype == torch.bool or x.is_complex():
        raise TypeError(f"{name} must be a real floating-point tensor, got dtype {x.dtype}")


def _numeric(x: Any, name: str) -> np.ndarray:
    """``x`` as an array of real numbers, else a ``TypeError`` naming ``name``."""
    try:
        arr = np.asarray(x)
    except (TypeError, ValueError) as e:
        raise TypeError(f"{name} must be numeric (a tensor, array or nested list), got {e}") from None
    if arr.dtype == np.bool_ or arr.dtype.kind not in "fiu":
        raise TypeError(
            f"{name} must be numeric (a tensor, array or nested list of numbers), "
            f"got {type(x).__name__} with dtype {arr.dtype}"
        )
    return arr


def _check_shape(shape: tuple[int, ...], dim: int, name: str) -> None:
    if len(shape) not in (1, 2) or shape[-1] != dim:
        raise ValueError(f"{name} must have shape (B, {dim}) or ({dim},), got {tuple(shape)}")


def _non_finite(t: torch.Tensor, name: str) -> None:
    rows = torch.nonzero(~torch.isfinite(t).all(-1)).flatten()[:5].tolist()
    raise ValueError(f"{name} contains NaN or inf (rows {rows}, first: {t[rows[0]].tolist()})")


def check_segments(max_step: Any, start_shape: tuple, end_shape: tuple) -> None:
    """A segment check's arguments: a positive finite ``max_step`` and ends of one shape."""
    if not (isinstance(max_step, int | float) and math.isfinite(max_step) and max_step > 0):
        raise ValueError(f"max_step must be a positive finite number, got {max_step!r}")
    if tuple(start_shape) != tuple(end_shape):
        raise ValueError(
            f"q0 and q1 must have the same shape, got {tuple(start_shape)} and {tuple(end_shape)}"
        )


def check_device(device: Any) -> torch.device:
    """``device`` as a torch.device, if this machine has it; else a ``ValueError`` naming it."""
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(f"device={device!r} is not a device; expected 'cpu', 'cuda' or 'cuda:<i>'") from None
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise ValueError(f"device={device!r}, but CUDA is not available on this machine; use device=cpu")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise ValueError(
                f"device={device!r}, but this machine has {torch.cuda.device_count()} CUDA device(s)"
            )
    elif dev.type != "cpu":
        raise ValueError(f"device={device!r} is not supported; expected 'cpu', 'cuda' or 'cuda:<i>'")
    return dev


def read_json(path: str | Path, what: str) -> Any:
    """The JSON in ``path``; a missing file or bad JSON is an error naming ``what`` and the file."""
    import json

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} {str(path)!r} does not exist")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{what} {path} is not JSON ({e})") from None
