"""The leg's compiler: every float kernel of the leg package is a numba nopython function,
compiled on first use and cached on disk in ``__pycache__/leg-kernels-<hash>`` of this
package.

Kernels take floats, tuples of floats and float64 arrays only (parameters are packed into
arrays, e.g. `kinematics.Chain.packed`), so a call from Python costs well under a
microsecond and kernels call each other at native speed. ``NUMBA_DISABLE_JIT=1`` runs the
same source as plain Python (for a debugger); results agree to rounding. `compiling` clocks
the compiles (the first run on a machine), so that a run can report them apart.

numba checks a cached kernel against its own file only, so a kernel that inlined one from
another file kept the old code after that file was edited. The cache folder is therefore
named by a SHA-256 of every source file of this package: any edit starts a new cache (and
the folders of other versions are removed). A ``NUMBA_CACHE_DIR`` given by the user is the
parent of that folder instead of ``__pycache__``. This sets numba's process-wide cache
folder (``numba.config.CACHE_DIR``) before the first kernel is made.
"""

import os
import shutil
import time
from contextlib import contextmanager
from pathlib import Path

import numba
from numba import njit
from numba.core import event

from cosim.cache import sources_hash

PACKAGE = Path(__file__).resolve().parent


def _cache_folder() -> Path:
    base = Path(os.environ["NUMBA_CACHE_DIR"]) if os.environ.get("NUMBA_CACHE_DIR") else PACKAGE / "__pycache__"
    folder = base / f"leg-kernels-{sources_hash(PACKAGE)}"
    for stale in base.glob("leg-kernels-*"):
        if stale != folder and stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)
    return folder


numba.config.CACHE_DIR = str(_cache_folder())

kernel = njit(cache=True, error_model="numpy")
"""Decorator of a leg kernel; float errors follow IEEE (inf/nan), as in numpy."""


class CompileClock(event.Listener):
    """Wall time (s) numba spends compiling kernels while installed (`compiling`); cache loads
    are not compiles. ``on_first()`` is called when the first compile starts (to say so)."""

    def __init__(self, on_first=None) -> None:
        self.seconds = 0.0
        self._depth = 0
        self._started = 0.0
        self._on_first = on_first

    def on_start(self, _event) -> None:
        if self._depth == 0:
            if self._on_first is not None:
                self._on_first()
                self._on_first = None
            self._started = time.perf_counter()
        self._depth += 1

    def on_end(self, _event) -> None:
        self._depth -= 1
        if self._depth == 0:
            self.seconds += time.perf_counter() - self._started


@contextmanager
def compiling(on_first=None):
    """``with compiling(on_first) as clock:`` ... ``clock.seconds`` spent compiling kernels."""
    clock = CompileClock(on_first)
    with event.install_listener("numba:compile", clock):
        yield clock
