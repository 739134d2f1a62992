"""The MDP's constants. Their one source is ``conf/env/<name>.yaml`` (the paper's values in
``paper.yaml``): :meth:`EnvConfig.from_file` reads it, and the dataclass has no defaults of
its own."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any

import yaml

from mammrl.paths import conf_dir

__all__ = ["EnvConfig"]


@dataclass(frozen=True)
class EnvConfig:
    alpha: float  # step size: q' = q + alpha * a + noise (rad)
    eta: float  # goal reached when ||q - q_goal|| <= eta * alpha
    noise_std: float  # sigma_e of the environment noise (rad)
    substeps: int  # points at which a move is checked, ending at q'
    max_steps: int  # T: an episode is truncated after this many steps
    exact_check_step: float | None  # also check each executed move at this spacing (rad)

    def __post_init__(self):
        def check(name, ok, expected):
            value = getattr(self, name)
            if not ok(value):
                raise ValueError(f"env config: {name}={value!r} is invalid; expected {expected}")

        def pos_float(x):
            return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) and x > 0

        def pos_int(x):
            return isinstance(x, int) and not isinstance(x, bool) and x >= 1

        check("alpha", pos_float, "a positive number")
        check("eta", pos_float, "a positive number")
        check("noise_std", lambda x: x == 0 or pos_float(x), "a number >= 0")
        check("substeps", pos_int, "an integer >= 1")
        check("max_steps", pos_int, "an integer >= 1")
        check("exact_check_step", lambda x: x is None or pos_float(x), "null or a positive number")

    @property
    def goal_tolerance(self) -> float:
        """eta * alpha: the goal test's radius in joint space."""
        return self.eta * self.alpha

    @classmethod
    def from_file(cls, name: str = "paper", **overrides: Any) -> EnvConfig:
        """``conf/env/<name>.yaml`` with keyword overrides; an unknown key is an error."""
        path = conf_dir() / "env" / f"{name}.yaml"
        if not path.is_file():
            options = sorted(p.stem for p in path.parent.glob("*.yaml"))
            raise ValueError(f"unknown env config {name!r}; expected one of {options}")
        values = yaml.safe_load(path.read_text()) or {}
        return cls.from_dict({**values, **overrides})

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> EnvConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown env option(s) {unknown}; expected some of {sorted(known)}")
        missing = sorted(known - set(values))
        if missing:
            raise ValueError(f"env config is missing {missing} (conf/env/paper.yaml has every key)")
        return cls(**values)

    def replace(self, **changes: Any) -> EnvConfig:
        return dataclasses.replace(self, **changes)
