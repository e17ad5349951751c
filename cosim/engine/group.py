"""Native group stepper: one C call sets the inputs, steps and gets the outputs of many FMUs.

A ``Group`` holds one ``Member`` per FMU instance (its FMI version, instance and raw FMI
function pointers, the value references and buffers of its inputs, of their derivatives
(FMI 2, with the orders array) and of its outputs, and pointers to the component's time and
noSetFMUStatePriorToCurrentPoint flag), handed out by the component
(``FmuComponent.group_member``), so this module knows nothing of FMPy. A round (``start``
then ``finish``) first computes every input of the pass from the exchange's samples
(``Inputs``: what ``Exchange.compute_all`` computes, to the bit, and the step's move of the
sample history), then does set -> set input derivatives -> doStep -> get for every member; with
``threaded`` a persistent worker thread claims members too, so the caller can step other
components (Python ones) in between, with the GIL released while waiting in ``finish``. A
failure is handed back to the failing member's component (``group_failure``), which builds
the error its own calls would have raised.

A ``Reader`` gets the outputs of many instances in one call (the recorder's read of every
FMU after each step), through the same ``Member`` descriptions.

The C source (``native/group.c``) is compiled at first use with ``$CC`` (default gcc) into
``$XDG_CACHE_HOME/cosim`` (default ``~/.cache/cosim``) under the hash of source, flags and
compiler (its path and ``--version``), written to a temporary file and renamed, so parallel
processes share one build. The library's SHA-256 is recorded next to it at build time
(``<library>.sha256``) and checked before every load: a truncated, replaced or planted
library is rebuilt, never loaded. Without a
working compiler ``library()`` logs one line and returns None, and the engine steps FMUs
through Python.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import subprocess
import tempfile
import time
import weakref
from ctypes import CDLL, POINTER, Structure, c_double, c_int, c_size_t, c_void_p
from pathlib import Path

import numpy as np

from cosim import compilers
from cosim.cache import cache_dir

from .errors import CosimError

SOURCE = Path(__file__).with_name("native") / "group.c"
FLAGS = ("-O2", "-std=c11", "-ffp-contract=off", "-D_POSIX_C_SOURCE=200809L", "-fPIC", "-shared", "-pthread")
"""``-ffp-contract=off``: no fused multiply-add, so the inputs are the doubles numpy computes."""
SET, DO_STEP, GET, TERMINATE, SET_DERIVATIVES = 1, 2, 3, 4, 5
"""The failing call of a member, as reported by the C code."""
SPIN_US = 50.0
"""How long (us) a waiting thread spins before it sleeps on a condition variable (read when
a group is made; 0: sleep at once)."""

_log = logging.getLogger(__name__)


class Member(Structure):
    """One FMU instance of a group (the C ``Member``); addresses are plain integers."""

    _fields_ = [
        ("fmi3", c_int),
        ("instance", c_void_p),
        ("set_real", c_void_p),
        ("do_step", c_void_p),
        ("get_real", c_void_p),
        ("input_refs", c_void_p),
        ("inputs", c_void_p),
        ("n_inputs", c_size_t),
        ("set_derivatives", c_void_p),
        ("orders", c_void_p),
        ("derivatives", c_void_p),
        ("n_orders", c_size_t),
        ("derivative_stride", c_size_t),
        ("output_refs", c_void_p),
        ("outputs", c_void_p),
        ("n_outputs", c_size_t),
        ("time", c_void_p),
        ("forward_only", c_void_p),
        ("call", c_int),
        ("status", c_int),
    ]


class Inputs(Structure):
    """Every input of a pass, computed by the C code before a round (the C ``Inputs``): the
    exchange's sample buffer, gather indices, weights and Taylor rows (``exchange.Exchange``)."""

    _fields_ = [
        ("samples", c_void_p),
        ("shift_rows", c_size_t),
        ("columns", c_size_t),
        ("gather", c_void_p),
        ("weights", c_void_p),
        ("taylor", c_void_p),
        ("terms", c_size_t),
        ("depth", c_size_t),
        ("count", c_size_t),
    ]


def describe_inputs(samples: np.ndarray, shift_rows: int, gather: np.ndarray, weights: np.ndarray | None,
           taylor: np.ndarray) -> Inputs:
    """The C description of a pass's inputs (the arrays must outlive it): ``taylor`` (terms x
    count) = the sums over j of ``weights`` (terms x depth x count) times the samples at the flat
    indices ``gather`` (depth x count) of ``samples`` (rows x columns), after rows 1 ..
    ``shift_rows`` took the row above; without weights, ``taylor`` (1 x count) takes the samples
    at ``gather`` (1 x count)."""
    terms, count = taylor.shape
    depth = len(gather)
    checks = [samples.flags.c_contiguous and samples.dtype == np.float64 and shift_rows < len(samples),
              taylor.flags.c_contiguous and taylor.dtype == np.float64,
              gather.flags.c_contiguous and gather.dtype == np.intp and gather.shape[1] == count,
              (depth == terms == 1) if weights is None else (
                  weights.flags.c_contiguous and weights.dtype == np.float64
                  and weights.shape == (terms, depth, count))]
    if not all(checks):
        raise ValueError(f"inputs: arrays of the wrong layout ({samples.shape}, {gather.shape}, "
                         f"{None if weights is None else weights.shape}, {taylor.shape})")
    return Inputs(samples=samples.ctypes.data, shift_rows=shift_rows, columns=samples.shape[1],
                  gather=gather.ctypes.data, weights=None if weights is None else weights.ctypes.data,
                  taylor=taylor.ctypes.data, terms=terms, depth=depth, count=count)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _record(library: Path) -> Path:
    """The SHA-256 of ``library`` as built, written next to it."""
    return library.with_name(library.name + ".sha256")


def _verified(library: Path) -> bool:
    """Whether ``library`` is the one built here: it matches the SHA-256 recorded at build
    time (a truncated library would kill the process with SIGBUS when loaded, a planted one
    would run its code)."""
    try:
        return _record(library).read_text().strip() == _sha256(library)
    except OSError:
        return False


def _replace_atomically(directory: Path, target: Path, write) -> None:
    """``write(scratch)`` into a temporary file of ``directory``, then rename it to ``target``."""
    descriptor, scratch = tempfile.mkstemp(prefix=target.stem, suffix=".tmp", dir=directory)
    os.close(descriptor)
    try:
        write(scratch)
        os.replace(scratch, target)
    finally:
        if os.path.exists(scratch):
            os.remove(scratch)


def build(compiler: str, directory: Path, source: Path = SOURCE, flags: tuple[str, ...] = FLAGS) -> Path:
    """The library of the C file ``source`` in ``directory``, compiled with ``compiler`` unless
    a verified build of this source, these flags and this compiler is there (default: the
    native stepper)."""
    identity = compilers.identity(compiler)
    if identity is None:
        raise CosimError(f"no C compiler '{compiler}' (set CC)")
    digest = hashlib.sha256(source.read_bytes() + " ".join(flags).encode()
                            + identity.encode()).hexdigest()[:16]
    library = directory / f"{source.stem}-{digest}.so"
    if _verified(library):
        return library
    directory.mkdir(parents=True, exist_ok=True)
    _log.info("compiling %s (first run only) into %s", source.name, directory)
    started = time.perf_counter()

    def compile_into(scratch: str) -> None:
        result = subprocess.run([compiler, *flags, str(source), "-o", scratch],
                                capture_output=True, text=True)
        if result.returncode != 0:
            raise CosimError(f"{compiler} failed: {result.stderr.strip()}")
        _replace_atomically(directory, _record(library),
                            lambda record: Path(record).write_text(_sha256(Path(scratch)) + "\n"))

    _replace_atomically(directory, library, compile_into)
    _log.info("compiled %s in %.1f s", source.name, time.perf_counter() - started)
    return library


@functools.cache
def _load(compiler: str, directory: Path) -> CDLL | None:
    try:
        library = CDLL(str(build(compiler, directory)))
    except (CosimError, OSError) as error:
        _log.warning("native group stepper unavailable, FMUs step through Python: %s", error)
        return None
    library.group_new.argtypes = [POINTER(Member), c_int, c_int, c_double]
    library.group_new.restype = c_void_p
    library.group_start.argtypes = [c_void_p, c_double, c_double, POINTER(Inputs)]
    library.group_start.restype = None
    library.group_finish.argtypes = [c_void_p]
    library.group_finish.restype = c_int
    library.group_free.argtypes = [c_void_p]
    library.group_free.restype = None
    library.members_get.argtypes = [POINTER(Member), c_int]
    library.members_get.restype = c_int
    return library


def library() -> CDLL | None:
    """The loaded group stepper (built on first use), or None if it cannot be built."""
    return _load(os.environ.get("CC", "gcc"), cache_dir())


class Group:
    """Components stepped by one native call per round; ``members`` in the same order."""

    def __init__(self, library: CDLL, components: list, members: list[Member],
                 threaded: bool) -> None:
        self._components = components
        self._members = (Member * len(members))(*members)
        handle = library.group_new(self._members, len(members), threaded, SPIN_US)
        if not handle:
            raise CosimError("cannot create the native group stepper (memory or thread)")
        self._handle = handle
        self._start, self._finish = library.group_start, library.group_finish
        self._close = weakref.finalize(self, library.group_free, handle)

    def start(self, time: float, step_size: float, inputs: Inputs | None = None) -> None:
        """Compute ``inputs`` (see `describe_inputs`), then begin a round from ``time`` (s); with a
        worker it runs while the caller goes on."""
        self._start(self._handle, time, step_size, inputs)

    def finish(self):
        """Complete the round; the ComponentError (or TerminationRequested) of the first
        failing member, or None."""
        failed = self._finish(self._handle)
        if failed < 0:
            return None
        member = self._members[failed]
        return self._components[failed].group_failure(member.call, member.status)

    def close(self) -> None:
        """Stop the worker thread and free the group (idempotent)."""
        self._close()


class Reader:
    """Gets the outputs of many FMU instances (``members``, from ``group_member(None, handle)``)
    in one native call; the recorder's read of every FMU per step."""

    def __init__(self, library: CDLL, components: list, members: list[Member]) -> None:
        self._components = components
        self._members = (Member * len(members))(*members)
        self._count = len(members)
        self._get = library.members_get

    def read(self):
        """Fill every member's output buffer; the ComponentError of the first failure, or None."""
        failed = self._get(self._members, self._count)
        if failed < 0:
            return None
        member = self._members[failed]
        return self._components[failed].group_failure(member.call, member.status)
