"""What identifies a C compiler in a build cache key: its resolved path and ``--version``."""

from __future__ import annotations

import os
import shutil
import subprocess


def identity(compiler: str) -> str | None:
    """The real path of ``compiler`` (a name on PATH or a path) and the text of its
    ``--version``, or None if there is no such compiler."""
    path = shutil.which(compiler)
    if not path:
        return None
    result = subprocess.run([path, "--version"], capture_output=True, text=True)
    return f"{os.path.realpath(path)}\n{result.stdout.strip()}"
