"""Where cosim keeps what it builds for the user (``$XDG_CACHE_HOME/cosim``, default
``~/.cache/cosim``), and the hash of source files that names or keys what is cached."""

import hashlib
import os
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
"""cosim's own package folder."""
SOURCE_SUFFIXES = (".py", ".c", ".h")


def cache_dir() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "cosim"


def sources_hash(scope: Path = PACKAGE) -> str:
    """SHA-256 (16 hex digits) of the paths (relative to ``scope``) and contents of every
    source file (.py, .c, .h) under the folder ``scope``: the leg's kernel cache is named by
    its package's (`cosim.leg.jit`), a sweep's run ids include all of cosim's
    (`cosim.sweep.config.run_id`)."""
    digest = hashlib.sha256()
    for path in sorted(p for p in scope.rglob("*") if p.suffix in SOURCE_SUFFIXES and p.is_file()):
        digest.update(path.relative_to(scope).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]
