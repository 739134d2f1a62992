"""Where mammrl finds its configuration tree (``conf/`` at the repository top level)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["conf_dir"]


def conf_dir() -> Path:
    """The ``conf/`` directory: ``$MAMMRL_CONF_DIR`` if set, else the one beside the package."""
    env = os.environ.get("MAMMRL_CONF_DIR")
    path = Path(env) if env else Path(__file__).resolve().parent.parent / "conf"
    if not path.is_dir():
        raise FileNotFoundError(
            f"mammrl's config directory {str(path)!r} does not exist; set MAMMRL_CONF_DIR "
            "to the repository's conf/ folder"
        )
    return path
