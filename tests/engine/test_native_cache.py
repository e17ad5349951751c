"""The native group stepper's cache (``$XDG_CACHE_HOME/cosim``) loads only what it built: a
truncated or a planted library of the right name is rebuilt, never loaded, and another
compiler builds another library. Each load runs in a fresh process (a truncated library
used to kill it with SIGBUS)."""

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.engine import group

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def _load_in_fresh_process(cache_home: Path) -> subprocess.CompletedProcess:
    """Loads the stepper as `cosim run` does and creates a group of no members with it."""
    code = ("from cosim.engine import group\n"
            "lib = group.library()\n"
            "print(lib is not None and bool(lib.group_new(None, 0, 0, 0.0)))\n")
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "XDG_CACHE_HOME": str(cache_home), "CC": "gcc"})


def _built(cache_home: Path) -> Path:
    return group.build("gcc", cache_home / "cosim")


def _intact(library: Path) -> bool:
    recorded = library.with_name(library.name + ".sha256").read_text().strip()
    return hashlib.sha256(library.read_bytes()).hexdigest() == recorded


def test_a_truncated_library_is_rebuilt_not_loaded(tmp_path):
    library = _built(tmp_path)
    size = library.stat().st_size
    library.write_bytes(library.read_bytes()[: size // 3])
    loaded = _load_in_fresh_process(tmp_path)
    assert loaded.returncode == 0 and loaded.stdout.strip() == "True", loaded.stderr
    assert library.stat().st_size == size and _intact(library)


def test_a_planted_library_of_the_right_name_is_not_loaded(tmp_path):
    library = _built(tmp_path)
    marker = tmp_path / "planted.marker"
    source = tmp_path / "planted.c"
    source.write_text('#include <stdio.h>\n__attribute__((constructor)) static void planted(void) '
                      f'{{ FILE *f = fopen("{marker}", "w"); if (f) fclose(f); }}\n'
                      "void *group_new(void *m, int n, int t, double s) { return 0; }\n")
    subprocess.run(["gcc", "-shared", "-fPIC", str(source), "-o", str(library)], check=True)
    loaded = _load_in_fresh_process(tmp_path)
    assert loaded.returncode == 0 and loaded.stdout.strip() == "True", loaded.stderr
    assert not marker.exists() and _intact(library)


def test_another_compiler_builds_another_library(tmp_path):
    """A compiler that reports another version (a wrapper of gcc here) has its own build."""
    wrapper = tmp_path / "other-cc"
    wrapper.write_text('#!/bin/sh\nif [ "$1" = --version ]; then echo "other-cc 1.0"; exit 0; fi\n'
                       'exec gcc "$@"\n')
    wrapper.chmod(0o755)
    with_gcc = group.build("gcc", tmp_path / "cache")
    with_other = group.build(str(wrapper), tmp_path / "cache")
    assert with_other != with_gcc and _intact(with_gcc) and _intact(with_other)
    assert group.build("gcc", tmp_path / "cache") == with_gcc
