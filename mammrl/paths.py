"""Where mammrl finds its configuration tree: ``conf/`` at the repository top level, installed
as the package ``mammrl.conf``, or the folder named by ``$MAMMRL_CONF_DIR``."""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

__all__ = ["conf_dir", "hydra_config_path"]

CONF_PACKAGE = "mammrl.conf"


def conf_dir() -> Path:
    """The config directory: ``$MAMMRL_CONF_DIR`` if set, else the installed ``mammrl.conf``."""
    env = os.environ.get("MAMMRL_CONF_DIR")
    if env:
        path = Path(env).resolve()
        if not path.is_dir():
            raise FileNotFoundError(
                f"MAMMRL_CONF_DIR={env!r} is not a directory; point it at a copy of mammrl's conf/ folder"
            )
        return path
    return Path(str(files(CONF_PACKAGE)))


def hydra_config_path() -> str:
    """``config_path`` for the Hydra apps: the same tree as :func:`conf_dir`."""
    if os.environ.get("MAMMRL_CONF_DIR"):
        return str(conf_dir())
    return f"pkg://{CONF_PACKAGE}"
