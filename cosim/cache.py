"""Where cosim keeps what it builds for the user: ``$XDG_CACHE_HOME/cosim`` (default ``~/.cache/cosim``)."""

import os
from pathlib import Path


def cache_dir() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "cosim"
