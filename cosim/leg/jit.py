"""The leg's compiler: every float kernel of the leg package is a numba nopython function,
compiled on first use and cached on disk next to its module (``__pycache__``).

Kernels take floats, tuples of floats and float64 arrays only (parameters are packed into
arrays, e.g. `kinematics.Chain.packed`), so a call from Python costs well under a
microsecond and kernels call each other at native speed. ``NUMBA_DISABLE_JIT=1`` runs the
same source as plain Python (for a debugger); results agree to rounding. `compiling` clocks
the compiles (the first run on a machine), so that a run can report them apart.
"""

import time
from contextlib import contextmanager

from numba import njit
from numba.core import event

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
