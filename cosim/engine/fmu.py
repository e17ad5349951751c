"""FMI 2.0 / 3.0 Co-Simulation FMUs as components (the only engine module that imports fmpy).

FMPy loads an FMU and declares the argument and result types of its C functions; the calls
made on every step (get/set of reals, doStep, FMU states) then go straight to those ctypes
functions, looked up once in ``setup``, with value references resolved once into ctypes
arrays, so the hot path builds no ctypes objects and passes through no Python wrapper. A
status worse than Warning becomes a ``ComponentError`` naming this component, the simulation
time, the FMI function and the FMU's recent log messages (captured through the logger
callback). What differs between FMI 2 and FMI 3 is in ``_FMI`` and in ``setup``.

``group_member`` hands the same instance, functions and buffers (and, for input derivatives,
the fmi2SetRealInputDerivatives pointer and an orders array made once) to the native group
stepper (``group``), which steps many FMUs in one C call, and ``group_failure`` turns a failure it
reports into the error these methods would have raised. The component's time (s) and its
noSetFMUStatePriorToCurrentPoint flag live in ctypes cells, so both paths keep them.
"""

from __future__ import annotations

import itertools
import copy
import functools
import os
import re
import shutil
import tempfile
import threading
import zipfile
import weakref
from collections import deque
from collections.abc import Mapping, Sequence
from ctypes import (CDLL, POINTER, addressof, byref, c_bool, c_double, c_float, c_int, c_int8,
                    c_int16, c_int32, c_int64, c_uint8, c_uint16, c_uint32, c_uint64, c_void_p,
                    cast)
from dataclasses import dataclass
from pathlib import Path

import fmpy
import numpy as np
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy import fmi2, fmi3

from . import group
from .errors import ComponentError, ConfigurationError, FmuFileError, TerminationRequested
from .variables import Causality, Variability, Variable, VariableType, exchanged_value

_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_WARNING, _DISCARD, _FATAL = 1, 2, 4
_CAUSALITIES = {
    "input": Causality.INPUT,
    "output": Causality.OUTPUT,
    "parameter": Causality.PARAMETER,
    "structuralParameter": Causality.PARAMETER,
    "calculatedParameter": Causality.LOCAL,
    "local": Causality.LOCAL,
}


@dataclass(frozen=True)
class _Fmi:
    """What differs between FMI 2 and FMI 3 in the calls this module makes directly."""

    real_type: str
    get_real: str
    set_real: str
    do_step: str
    get_state: str
    set_state: str
    free_state: str
    state_type: type
    counts_values: bool
    """get/set of reals take the number of values once more, after the values (FMI 3)."""


_FMI = {
    "2": _Fmi("Real", "fmi2GetReal", "fmi2SetReal", "fmi2DoStep", "fmi2GetFMUstate",
              "fmi2SetFMUstate", "fmi2FreeFMUstate", fmi2.fmi2FMUstate, False),
    "3": _Fmi("Float64", "fmi3GetFloat64", "fmi3SetFloat64", "fmi3DoStep", "fmi3GetFMUState",
              "fmi3SetFMUState", "fmi3FreeFMUState", fmi3.fmi3FMUState, True),
}
_CALLS = ("get_real", "set_real", "do_step", "get_state", "set_state", "free_state")
"""The ``_Fmi`` functions called through ctypes pointers cached in ``setup``."""


_NUMERIC = {
    "2": {
        "Real": ("Real", c_double, VariableType.REAL),
        "Integer": ("Integer", c_int, VariableType.INTEGER),
        "Enumeration": ("Integer", c_int, VariableType.ENUMERATION),
        "Boolean": ("Boolean", c_int, VariableType.BOOLEAN),
    },
    "3": {
        "Float64": ("Float64", c_double, VariableType.REAL),
        "Float32": ("Float32", c_float, VariableType.FLOAT32),
        "Int8": ("Int8", c_int8, VariableType.INT8),
        "UInt8": ("UInt8", c_uint8, VariableType.UINT8),
        "Int16": ("Int16", c_int16, VariableType.INT16),
        "UInt16": ("UInt16", c_uint16, VariableType.UINT16),
        "Int32": ("Int32", c_int32, VariableType.INTEGER),
        "UInt32": ("UInt32", c_uint32, VariableType.UINT32),
        "Int64": ("Int64", c_int64, VariableType.INT64),
        "UInt64": ("UInt64", c_uint64, VariableType.UINT64),
        "Enumeration": ("Int64", c_int64, VariableType.ENUMERATION),
        "Boolean": ("Boolean", c_bool, VariableType.BOOLEAN),
    },
}
"""Per FMI version, numeric FMI type -> (fmiNGet/Set suffix, C element type, VariableType)."""
_OBJECTS = {"String": VariableType.STRING, "Binary": VariableType.BINARY}


def _value_type(major: str, type_name: str) -> VariableType | None:
    """The engine's type of an FMI type (None: not exchanged, e.g. FMI 3's Clock)."""
    numeric = _NUMERIC[major].get(type_name)
    return numeric[2] if numeric is not None else _OBJECTS.get(type_name)


def _shape(scalar) -> tuple[int, ...]:
    """The dimensions of an FMI 3 array variable (fixed, or given by a structural parameter's
    start value); () for a scalar."""
    return tuple(int(d.start if d.start is not None else d.variable.start)
                 for d in scalar.dimensions)


@dataclass(eq=False)
class _Part:
    """The variables of one FMI type in a handle: one fmiNGet/Set call on a typed array.

    ``values`` views that C array (every element of the references); the handle's variables
    are ``values[elements]``, at ``positions`` of the float64 buffer.
    """

    getter: str
    setter: str
    """The FMI functions' names (looked up on the loaded library at each call)."""
    arguments: tuple
    values: np.ndarray
    elements: np.ndarray
    positions: np.ndarray
    names: tuple[str, ...]
    type: VariableType
    settable: bool
    """False if an element of an array is among the variables (they are read only)."""

    def check_exact(self, component: str, wanted: np.ndarray) -> None:
        """After writing ``wanted`` into ``values``: refuse a value the C type changed (a
        Float32 is rounded to nearest instead, as a float written in the model description)."""
        if self.type is VariableType.FLOAT32:
            return
        converted = self.values[self.elements]
        if not np.array_equal(converted, wanted):
            bad = int(np.flatnonzero(converted != wanted)[0])
            raise ConfigurationError(
                f"component '{component}': {wanted[bad]!r} is no {self.type.value} value "
                f"(variable '{self.names[bad]}'); it cannot be set exactly")

    def check_wide(self, component: str) -> None:
        """A 64-bit integer (Int64, UInt64, an FMI 3 enumeration) that a float64 does not hold
        exactly (one beyond 2**53 in magnitude that is no multiple of a large enough power
        of two) is refused."""
        values = self.values[self.elements]
        with np.errstate(invalid="ignore"):
            inexact = values.astype(np.float64).astype(values.dtype) != values
        if inexact.any():
            bad = int(np.flatnonzero(inexact)[0])
            raise ComponentError(
                component, self.getter,
                f"{self.type.value} value {int(values[bad])} of '{self.names[bad]}' has no exact "
                f"float64 (it is beyond 2**53): the exchange cannot carry it")


@dataclass(eq=False)
class FmuObjectHandle:
    """Resolved String / Binary variables: per FMI type, references and positions."""

    count: int
    parts: tuple[tuple[str, list[int], list[int]], ...]
    """(FMI type, value references, positions in the value list)."""


@dataclass(eq=False)
class FmuHandle:
    """Resolved numeric variables: value references, the value buffer and its C pointer.

    ``arguments`` follow the instance in the FMI get/set call (references, count, pointer
    and, in FMI 3, the count again).
    """

    references: object
    count: int
    buffer: np.ndarray
    pointer: object
    derivative_orders: object
    arguments: tuple
    parts: tuple[_Part, ...] = ()
    """Non-empty if any variable is not a scalar Real / Float64: one ``_Part`` per FMI type
    (``references`` ... ``arguments`` then refer to the Real part only, for derivatives)."""


def _model_description(path: Path):
    """FMPy's (read-only) model description of an FMU file, parsed once per file version: the
    walking system has 36 instances of two FMUs."""
    if not path.exists():
        raise FmuFileError(f"{path}: no such FMU")
    stat = path.stat()
    return _parsed_description(str(path.resolve()), stat.st_size, stat.st_mtime_ns)


_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
"""What a modelIdentifier may be: it names the shared library binaries/<platform>/<id>.so,
so a '../' or a '/' in it would load a library from outside the FMU."""


@functools.lru_cache(maxsize=64)
def _parsed_description(path: str, size: int, mtime_ns: int):
    return _read_description(Path(path))


def _read_description(path: Path):
    """FMPy's model description of an FMU file or extracted folder, checked to be one this
    module can load; anything else is an FmuFileError naming the file and what is wrong."""
    if path.is_dir():
        if not (path / "modelDescription.xml").is_file():
            raise FmuFileError(f"{path}: not an FMU (a folder without modelDescription.xml)")
    elif not path.is_file():
        raise FmuFileError(f"{path}: not an FMU (not a regular file)")
    else:
        try:
            with zipfile.ZipFile(path) as archive:
                names = set(archive.namelist())
        except zipfile.BadZipFile:
            what = "an empty file" if path.stat().st_size == 0 else "not a zip archive, or a truncated one"
            raise FmuFileError(f"{path}: not an FMU ({what})") from None
        except OSError as error:
            raise FmuFileError(f"{path}: cannot read the FMU: {error.strerror or error}") from None
        if "modelDescription.xml" not in names:
            raise FmuFileError(f"{path}: not an FMU (no modelDescription.xml in the archive)")
    try:
        model = fmpy.read_model_description(str(path))
    except Exception as error:  # lxml, zlib, zipfile or FMPy's own validation: all the file's fault
        detail = " ".join(str(error).split()) or type(error).__name__
        raise FmuFileError(f"{path}: broken modelDescription.xml: {detail}") from None
    for interface in (model.coSimulation, model.modelExchange):
        identifier = interface.modelIdentifier if interface is not None else None
        if identifier is not None and not _IDENTIFIER.fullmatch(identifier):
            raise FmuFileError(f"{path}: modelIdentifier {identifier!r} is not a plain C identifier "
                               "(it names the shared library to load; refused)")
    return model


def _library_member(model) -> str:
    """The FMU's shared library for this platform, as a path inside the FMU (FMPy's layout)."""
    platform = fmpy.platform if model.fmiVersion.startswith("2") else fmpy.platform_tuple
    return f"binaries/{platform}/{model.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"


def _has_member(path: Path, member: str) -> bool:
    if path.is_dir():
        return (path / member).is_file()
    with zipfile.ZipFile(path) as archive:
        return member in archive.namelist()


def _load(slave_class: type, folder: str, options: dict):
    """FMPy's object for an extracted FMU. FMPy changes into the library's folder to load it
    and does not change back when loading fails: the working directory is restored here."""
    cwd = os.getcwd()
    try:
        return slave_class(unzipDirectory=folder, **options)
    finally:
        os.chdir(cwd)


_NOT_RUN = ("sources/", "documentation/")
"""Folders of an FMU that nothing of a run reads (the binaries find their resources through
the resource location): left in the archive, which makes extracting and removing the
walking system's two FMUs 2 files each instead of 13."""


def _extract(path: Path) -> str:
    """A new temporary folder with the FMU's files but its sources and documentation (removed
    again if extraction fails)."""
    folder = tempfile.mkdtemp(prefix=f"cosim-{path.stem}-")
    try:
        fmpy.extract(str(path), unzipdir=folder, include=lambda name: not name.startswith(_NOT_RUN))
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    return folder


class _SharedFmus:
    """FMU files extracted and loaded once for all their instances set up at the same time:
    36 instances of two FMUs extract two folders and let FMPy bind the FMI functions of two
    libraries (its per-library set-up costs about a millisecond). Each instance gets a
    shallow copy of FMPy's object for the file (shared library and function table, its own
    instance handle and callbacks) and one more reference to the library, which its
    ``freeInstance`` gives back; the folder and the first object go with the last instance.
    Keyed by the file's path, size and modification time."""

    def __init__(self) -> None:
        self._entries: dict[tuple, list] = {}  # key -> [folder, FMPy object, instances]
        self._lock = threading.Lock()

    def acquire(self, path: Path, slave_class: type, options: dict) -> tuple[tuple, object]:
        """(key for ``release``, an FMPy slave object for one new instance of the FMU)."""
        stat = path.stat()
        key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns, slave_class)
        with self._lock:
            entry = self._entries.get(key)
            if entry is None:
                folder = _extract(path)
                try:
                    first = _load(slave_class, folder, options)
                except BaseException:
                    shutil.rmtree(folder, ignore_errors=True)
                    raise
                entry = self._entries[key] = [folder, first, 0]
            slave = copy.copy(entry[1])
            slave.instanceName = options["instanceName"]
            CDLL(slave.dll._name)  # the instance's own reference to the library
            entry[2] += 1
            return key, slave

    def release(self, key: tuple) -> None:
        """After an instance's freeInstance (or a failed set-up before instantiation)."""
        with self._lock:
            entry = self._entries[key]
            entry[2] -= 1
            if entry[2] == 0:
                del self._entries[key]
                entry[1].freeLibrary()
                shutil.rmtree(entry[0], ignore_errors=True)


_SHARED = _SharedFmus()


class FmuComponent:
    """One instance of an FMI 2.0 or 3.0 Co-Simulation FMU.

    ``path`` is the .fmu file (or an extracted folder); ``start_values`` maps variable names
    to values applied before initialisation (of the variable's type: a number, True/False,
    ``str`` or ``bytes``; see ``variables.exchanged_value``). The FMU is extracted and loaded (once for all
    instances of the same file, see ``_SharedFmus``) and instantiated in ``setup``, and freed
    in ``terminate``.
    """

    steps_natively = True

    def __init__(
        self,
        path: str | Path,
        name: str,
        start_values: Mapping[str, float | str | bytes] | None = None,
        debug_logging: bool = False,
        log_capacity: int = 50,
    ) -> None:
        self.name = name
        self.path = Path(path)
        self.model = _model_description(self.path)
        self._major = self.model.fmiVersion.split(".")[0]
        if self._major not in _FMI:
            raise FmuFileError(
                f"{path}: FMI {self.model.fmiVersion} is not supported (2.0, 3.0 are; component '{name}')"
            )
        self._fmi = _FMI[self._major]
        if self.model.coSimulation is None:
            raise FmuFileError(f"{path}: not a Co-Simulation FMU (component '{name}')")
        library = _library_member(self.model)
        if not _has_member(self.path, library):
            raise FmuFileError(f"{path}: no binary for this platform ({library})")
        self._scalars: dict[str, tuple[object, int]] = {}
        """Name -> (FMPy's variable, element index): -1 for a scalar, else the position of
        ``name[i]`` in its array."""
        self.variables: dict[str, Variable] = {}
        for scalar in self.model.modelVariables:
            if scalar.causality in _CAUSALITIES and _value_type(self._major, scalar.type) is not None:
                self._expose(scalar)
        self.feedthrough = self._initial_dependencies()
        cs = self.model.coSimulation
        self.can_save_state = bool(cs.canGetAndSetFMUstate)
        self.max_input_derivative_order = 1 if self._major == "2" and cs.canInterpolateInputs else 0
        self.log: deque[str] = deque(maxlen=log_capacity)
        """The latest log messages of the FMU, as ``[status] category: message``."""
        self._start_values = dict(start_values or {})
        for variable_name, value in self._start_values.items():
            if variable_name in self.variables:
                try:
                    exchanged_value(self.variables[variable_name], value)
                except ValueError as error:
                    raise ConfigurationError(f"component '{name}': start value: {error}") from None
        self._start_numbers = {n: v for n, v in self._start_values.items()
                               if n not in self.variables or self.variables[n].type.numeric}
        self._start_handle = self.resolve(list(self._start_numbers))
        self._start_objects = self.resolve_objects(
            [n for n in self._start_values if n not in self._start_numbers])
        self._debug_logging = debug_logging
        self._fmu = None
        self._shared: tuple | None = None
        """The ``_SharedFmus`` key of this instance's file while set up."""
        self._states: list = []
        self._clock = c_double()
        """The time (s): the step's start during doStep, then the end of the last step."""
        self._forward_only = c_int(1)
        """noSetFMUStatePriorToCurrentPoint: 1 until a state is saved."""
        self._group_orders = None
        """The derivative orders array of the latest ``group_member`` (kept alive for it)."""
        self._unbind()

    @property
    def start_values(self) -> dict[str, float | str | bytes]:
        """The start values the component applies before initialisation (name -> value)."""
        return dict(self._start_values)

    # -- variables ------------------------------------------------------------------------

    def resolve(self, names: Sequence[str], buffer: np.ndarray | None = None) -> FmuHandle:
        """A handle for the numeric variables ``names``; ``buffer`` (contiguous float64, one
        per name), if given, is where ``get`` makes the FMU write and ``set`` makes it read,
        so that for Real / Float64 scalars ``get(handle, buffer)`` and ``set(handle, buffer)``
        copy nothing. Other types go through a C array of their type (``_Part``)."""
        count = len(names)
        if buffer is None:
            buffer = np.zeros(count)
        elif (buffer.dtype != np.float64 or buffer.shape != (count,)
              or not buffer.flags.c_contiguous):
            raise ValueError(f"a buffer for {count} variables must be a contiguous float64 "
                             f"array of {count}, not {buffer.dtype} {buffer.shape}")
        by_type: dict[str, list[tuple[int, str]]] = {}
        for position, variable_name in enumerate(names):
            scalar, element = self._lookup(variable_name)
            if not self.variables[variable_name].type.numeric:
                raise ConfigurationError(
                    f"component '{self.name}': variable '{variable_name}' is {scalar.type}, "
                    "exchanged as an object (resolve_objects), not as a number")
            kind = scalar.type if element < 0 else f"{scalar.type}[]"
            by_type.setdefault(kind, []).append((position, variable_name))
        real = [name for _, name in by_type.get(self._fmi.real_type, ())]
        references = (fmi2.fmi2ValueReference * len(real))(
            *(self._scalars[name][0].valueReference for name in real))
        if len(real) == count:
            pointer = buffer.ctypes.data_as(POINTER(c_double))
            parts = ()
        else:
            parts = tuple(self._part(kind, entries) for kind, entries in by_type.items())
            real_part = next((part for part in parts if part.type is VariableType.REAL
                              and part.settable), None)
            pointer = real_part.arguments[2] if real_part is not None else None
        arguments = (references, len(real), pointer)
        return FmuHandle(
            references=references,
            count=count,
            buffer=buffer,
            pointer=pointer,
            derivative_orders=(fmi2.fmi2Integer * len(real))(*([1] * len(real))),
            arguments=arguments + (len(real),) if self._fmi.counts_values else arguments,
            parts=parts,
        )

    def _part(self, kind: str, entries: list[tuple[int, str]]) -> _Part:
        """The ``_Part`` of the variables ``entries`` ((position, name)) of FMI type ``kind``
        (``Int8[]``: elements of Int8 arrays)."""
        type_name = kind.rstrip("[]")
        suffix, c_type, value_type = _NUMERIC[self._major][type_name]
        arrays: dict[int, tuple[int, int]] = {}  # value reference -> (offset, size)
        elements = []
        for _, variable_name in entries:
            scalar, element = self._scalars[variable_name]
            if scalar.valueReference not in arrays:
                size = int(np.prod(_shape(scalar), dtype=int)) if element >= 0 else 1
                offset = sum(size_ for _, size_ in arrays.values())
                arrays[scalar.valueReference] = (offset, size)
            elements.append(arrays[scalar.valueReference][0] + max(element, 0))
        total = sum(size for _, size in arrays.values())
        values = (c_type * total)()
        references = (fmi2.fmi2ValueReference * len(arrays))(*arrays)
        arguments = (references, len(arrays), values) + ((total,) if self._fmi.counts_values else ())
        return _Part(
            getter=f"fmi{self._major}Get{suffix}", setter=f"fmi{self._major}Set{suffix}",
            arguments=arguments, values=np.ctypeslib.as_array(values),
            elements=np.array(elements, dtype=np.intp),
            positions=np.array([position for position, _ in entries], dtype=np.intp),
            names=tuple(name for _, name in entries), type=value_type,
            settable=not kind.endswith("[]"),
        )

    def resolve_objects(self, names: Sequence[str]) -> FmuObjectHandle:
        """A handle for String / Binary variables, for ``get_objects`` / ``set_objects``."""
        by_type: dict[str, tuple[list[int], list[int]]] = {}
        for position, variable_name in enumerate(names):
            scalar, element = self._lookup(variable_name)
            if self.variables[variable_name].type.numeric or element >= 0:
                raise ConfigurationError(
                    f"component '{self.name}': variable '{variable_name}' is "
                    f"{scalar.type}{'[]' if element >= 0 else ''}, not a scalar String or Binary")
            references, positions = by_type.setdefault(scalar.type, ([], []))
            references.append(scalar.valueReference)
            positions.append(position)
        return FmuObjectHandle(len(names), tuple((t, r, p) for t, (r, p) in by_type.items()))

    def get_objects(self, handle: FmuObjectHandle) -> list:
        """The values (``str`` for String, ``bytes`` for Binary) of the handle's variables."""
        out: list = [None] * handle.count
        try:
            for type_name, references, positions in handle.parts:
                for position, value in zip(positions, getattr(self._fmu, f"get{type_name}")(references)):
                    out[position] = value.decode("utf-8") if type_name == "String" and isinstance(
                        value, bytes) else value
        except FMICallException as error:
            raise self._error(error) from None
        return out

    def set_objects(self, handle: FmuObjectHandle, values: Sequence) -> None:
        """Set the handle's String (``str``) / Binary (``bytes``) variables to ``values``."""
        try:
            for type_name, references, positions in handle.parts:
                wanted = str if type_name == "String" else bytes
                chosen = [values[position] for position in positions]
                for position, value in zip(positions, chosen):
                    if not isinstance(value, wanted):
                        raise ConfigurationError(
                            f"component '{self.name}': {type_name} variable "
                            f"'{self._name_of(references, positions, position)}' needs a "
                            f"{wanted.__name__} value, not {value!r}")
                getattr(self._fmu, f"set{type_name}")(references, chosen)
        except FMICallException as error:
            raise self._error(error) from None

    def _name_of(self, references: list[int], positions: list[int], position: int) -> str:
        reference = references[positions.index(position)]
        return next(n for n, (v, e) in self._scalars.items() if v.valueReference == reference and e < 0)

    def _lookup(self, variable_name: str) -> tuple[object, int]:
        entry = self._scalars.get(variable_name)
        if entry is None:
            raise ConfigurationError(f"component '{self.name}' has no variable '{variable_name}'")
        return entry

    def get(self, handle: FmuHandle, out: np.ndarray) -> None:
        if handle.parts:
            self._get_parts(handle, out)
            return
        if not handle.count:
            return
        status = self._get_real(self._instance, *handle.arguments)
        if status > _WARNING:
            raise self._failure(self._fmi.get_real, status)
        if out is not handle.buffer:
            out[:] = handle.buffer

    def set(self, handle: FmuHandle, values: np.ndarray) -> None:
        if handle.parts:
            self._set_parts(handle, values)
            return
        if not handle.count:
            return
        if values is not handle.buffer:
            handle.buffer[:] = values
        status = self._set_real(self._instance, *handle.arguments)
        if status > _WARNING:
            raise self._failure(self._fmi.set_real, status)

    def _get_parts(self, handle: FmuHandle, out: np.ndarray) -> None:
        for part in handle.parts:
            status = self._function(part.getter)(self._instance, *part.arguments)
            if status > _WARNING:
                raise self._failure(part.getter, status)
            if part.values.dtype.itemsize == 8 and part.values.dtype.kind in "iu":
                part.check_wide(self.name)
            out[part.positions] = part.values[part.elements]

    def _set_parts(self, handle: FmuHandle, values: np.ndarray) -> None:
        for part in handle.parts:
            if not part.settable:
                raise ConfigurationError(f"component '{self.name}': array elements "
                                         f"({', '.join(part.names)}) can be read, not set")
            wanted = values[part.positions]
            with np.errstate(invalid="ignore", over="ignore"):
                part.values[part.elements] = wanted
            part.check_exact(self.name, wanted)
        for part in handle.parts:
            status = self._function(part.setter)(self._instance, *part.arguments)
            if status > _WARNING:
                raise self._failure(part.setter, status)

    def set_input_derivatives(self, handle: FmuHandle, order: int, values: np.ndarray) -> None:
        """Derivatives of the Real inputs of the handle (the others are not extrapolated)."""
        if handle.parts:
            real = next((part for part in handle.parts if part.type is VariableType.REAL), None)
            if real is None:
                return
            real.values[real.elements] = values[real.positions]
        else:
            handle.buffer[:] = values
        for i in range(len(handle.derivative_orders)):
            handle.derivative_orders[i] = order
        try:
            self._fmu.fmi2SetRealInputDerivatives(self._instance, handle.references,
                                                  len(handle.derivative_orders),
                                                  handle.derivative_orders, handle.pointer)
        except FMICallException as error:
            raise self._error(error) from None

    # -- lifecycle ------------------------------------------------------------------------

    def setup(self, start_time: float, stop_time: float) -> None:
        self._clock.value = start_time
        self.log.clear()
        self._dead = False  # an FMI call returned Fatal: the standard allows no further call
        options = dict(guid=self.model.guid, modelIdentifier=self.model.coSimulation.modelIdentifier,
                       instanceName=self.name)
        slave_class = fmi2.FMU2Slave if self._major == "2" else fmi3.FMU3Slave
        try:
            if self.path.is_dir():
                self._fmu = _load(slave_class, str(self.path), options)
            else:
                self._shared, self._fmu = _SHARED.acquire(self.path, slave_class, options)
            if self._major == "2":
                self._callbacks = self._fmi2_callbacks()
                self._fmu.instantiate(callbacks=self._callbacks, loggingOn=self._debug_logging)
                self._bind()
                self._fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
                self._apply_start_values()
                self._fmu.enterInitializationMode()
            else:
                self._fmu.instantiate(loggingOn=self._debug_logging, logMessage=self._log_fmi3)
                self._bind()
                step_flags = tuple(fmi3.fmi3Boolean() for _ in range(3))
                self._last_time = fmi3.fmi3Float64()
                self._step_outputs = (*map(byref, step_flags), byref(self._last_time))
                self._termination = step_flags[1]
                self._apply_start_values()
                self._fmu.enterInitializationMode(startTime=start_time, stopTime=stop_time)
        except BaseException as error:
            failure = self._error(error) if isinstance(error, FMICallException) else None  # notes a Fatal
            self._abandon_setup()
            if failure is not None:
                raise failure from None
            if isinstance(error, ComponentError) or not isinstance(error, Exception):
                raise
            raise ComponentError(self.name, "instantiate", str(error), start_time,
                                 tuple(self.log)) from error

    def _abandon_setup(self) -> None:
        """After a failed setup (the engine does not terminate this component): free what
        was made."""
        fmu, self._fmu = self._fmu, None
        self._unbind()
        if fmu is not None:
            instantiated = bool(getattr(fmu, "component", None))
            if instantiated and not self._dead:
                fmu.freeInstance()
            elif instantiated or self._shared is not None:
                fmu.freeLibrary()  # the reference taken for this instance (a dead one is not freed)
        self._release_shared()

    def _release_shared(self) -> None:
        if self._shared is not None:
            _SHARED.release(self._shared)
            self._shared = None

    def exit_initialization(self) -> None:
        try:
            self._fmu.exitInitializationMode()
        except FMICallException as error:
            raise self._error(error) from None

    def do_step(self, time: float, step_size: float) -> None:
        self._clock.value = time
        status = self._do_step(self._instance, time, step_size, self._forward_only.value,
                               *self._step_outputs)
        if status > _WARNING:
            raise self._step_failure(status)
        if self._termination is not None and self._termination.value:
            raise TerminationRequested(self.name, time)
        self._clock.value = time + step_size

    def _step_failure(self, status: int) -> ComponentError | TerminationRequested:
        """A doStep status worse than Warning: FMI 2's fmi2Discard is a termination request
        if fmi2GetBooleanStatus(fmi2Terminated) says so, anything else a failure."""
        if status == _DISCARD and self._major == "2":
            terminated = fmi2.fmi2Boolean()
            if (self._fmu.dll.fmi2GetBooleanStatus(self._instance, fmi2.fmi2Terminated,
                                                   byref(terminated)) <= _WARNING
                    and terminated.value):
                return TerminationRequested(self.name, self._clock.value)
        return self._failure(self._fmi.do_step, status)

    def get_state(self, reuse=None):
        state = reuse if reuse is not None else self._fmi.state_type()
        status = self._get_state(self._instance, byref(state))
        if status > _WARNING:
            raise self._failure(self._fmi.get_state, status)
        if reuse is None:
            self._states.append(state)
        self._forward_only.value = 0
        return state

    def set_state(self, state) -> None:
        status = self._set_state(self._instance, state)
        if status > _WARNING:
            raise self._failure(self._fmi.set_state, status)

    def group_member(self, inputs: FmuHandle | None, outputs: FmuHandle,
                     derivatives: np.ndarray | None = None) -> group.Member | None:
        """What the group stepper needs to set ``inputs``, step and get ``outputs`` (handles
        resolved on the buffers it will use) of this instance; valid until ``terminate``.
        None if a handle has other variables than Real / Float64 scalars: the native
        stepper exchanges reals only, and this instance is then stepped from Python.

        ``derivatives`` (orders x inputs, float64, contiguous rows; FMI 2, at most
        ``max_input_derivative_order`` rows) is where the input derivatives of orders 1, 2,
        ... will be, set by fmi2SetRealInputDerivatives before every doStep."""
        if self._instance is None:
            self._not_instantiated("group_member")()
        inputs = inputs or self.resolve([])
        if inputs.parts or outputs.parts:
            return None
        n_orders, set_derivatives, orders = 0, None, None
        if derivatives is not None and len(derivatives):
            n_orders = len(derivatives)
            if (n_orders > self.max_input_derivative_order or derivatives.dtype != np.float64
                    or derivatives.shape[1] != inputs.count or derivatives.strides[1] != 8):
                raise ValueError(f"component '{self.name}': derivatives must be float64 rows "
                                 f"of {inputs.count} values, at most "
                                 f"{self.max_input_derivative_order}, not {derivatives.shape}")
            set_derivatives = cast(self._fmu.dll.fmi2SetRealInputDerivatives, c_void_p).value
            orders = self._group_orders = (fmi2.fmi2Integer * (n_orders * inputs.count))(
                *(order for order in range(1, n_orders + 1) for _ in range(inputs.count)))
        set_real, do_step, get_real = (cast(function, c_void_p).value
                                       for function in (self._set_real, self._do_step, self._get_real))
        return group.Member(
            fmi3=self._fmi.counts_values, instance=self._instance,
            set_real=set_real, do_step=do_step, get_real=get_real,
            input_refs=addressof(inputs.references), inputs=inputs.buffer.ctypes.data,
            n_inputs=inputs.count,
            set_derivatives=set_derivatives, orders=addressof(orders) if n_orders else None,
            derivatives=derivatives.ctypes.data if n_orders else None, n_orders=n_orders,
            derivative_stride=derivatives.strides[0] // 8 if n_orders else 0,
            output_refs=addressof(outputs.references), outputs=outputs.buffer.ctypes.data,
            n_outputs=outputs.count,
            time=addressof(self._clock), forward_only=addressof(self._forward_only),
        )

    def group_failure(self, call: int, status: int) -> ComponentError | TerminationRequested:
        """The error of a failed group ``call`` (``group.SET`` ...), as this class raises it."""
        if call == group.TERMINATE:
            return TerminationRequested(self.name, self._clock.value)
        if call == group.DO_STEP:
            return self._step_failure(status)
        functions = {group.SET: self._fmi.set_real, group.DO_STEP: self._fmi.do_step,
                     group.GET: self._fmi.get_real,
                     group.SET_DERIVATIVES: "fmi2SetRealInputDerivatives"}
        return self._failure(functions[call], status)

    def terminate(self) -> None:
        """Terminate and free the instance (even if terminating fails; neither after a Fatal
        status, when the standard allows no call of the FMU), remove the extraction."""
        if self._fmu is None:
            return
        fmu, self._fmu = self._fmu, None
        if self._dead:
            self._states.clear()
            self._unbind()
            fmu.freeLibrary()
            self._release_shared()
            return
        try:
            for state in self._states:
                status = self._free_state(self._instance, byref(state))
                if status > _WARNING:
                    raise self._failure(self._fmi.free_state, status)
            fmu.terminate()
        except FMICallException as error:
            raise self._error(error) from None
        finally:
            self._states.clear()
            self._unbind()
            fmu.freeInstance()
            self._release_shared()

    # -- helpers --------------------------------------------------------------------------

    def _initial_dependencies(self) -> dict[str, tuple[str, ...]]:
        """Per output, the inputs it depends on in Initialization Mode, from ModelStructure
        ``InitialUnknowns`` (no ``dependencies`` attribute: every input, as the standard
        says); an output that is no initial unknown depends on none."""
        inputs = tuple(n for n, v in self.variables.items() if v.causality is Causality.INPUT)
        out = {}
        for unknown in self.model.initialUnknowns:
            name = unknown.variable.name
            if name in self.variables and self.variables[name].causality is Causality.OUTPUT:
                out[name] = inputs if unknown.dependencies is None else tuple(
                    v.name for v in unknown.dependencies if v.name in inputs)
        return out

    def _expose(self, scalar) -> None:
        """Add a variable (or, for an FMI 3 array, each of its elements ``name[i]``)."""
        value_type = _value_type(self._major, scalar.type)
        unit = scalar.unit or (scalar.declaredType.unit if scalar.declaredType else None) or ""
        variability = Variability(scalar.variability) if scalar.variability else None
        causality = _CAUSALITIES[scalar.causality]
        if not scalar.dimensions:
            self._scalars[scalar.name] = (scalar, -1)
            self.variables[scalar.name] = Variable(
                scalar.name, causality, value_type, unit, _start_value(value_type, scalar.start),
                variability)
            return
        shape = _shape(scalar)
        starts = (scalar.start or "").split()
        for element, index in enumerate(np.ndindex(*shape)):
            name = f"{scalar.name}[{','.join(str(i + 1) for i in index)}]"
            self._scalars[name] = (scalar, element)
            start = _start_value(value_type, starts[element]) if element < len(starts) else None
            self.variables[name] = Variable(name, causality, value_type, unit, start, variability,
                                            element_of=scalar.name)

    def _apply_start_values(self) -> None:
        self.set(self._start_handle, np.array(list(self._start_numbers.values()), dtype=float))
        self.set_objects(self._start_objects,
                         [v for n, v in self._start_values.items() if n not in self._start_numbers])

    def _bind(self) -> None:
        """Cache the instance and the C functions called directly (after instantiation)."""
        self._instance = self._fmu.component
        for call in _CALLS:
            setattr(self, f"_{call}", getattr(self._fmu.dll, getattr(self._fmi, call)))
        self._forward_only.value = 1
        self._step_outputs: tuple = ()
        """doStep's out-arguments after the flag (FMI 3)."""
        self._termination = None
        """FMI 3's terminateSimulation out-argument of doStep."""

    def _unbind(self) -> None:
        """Outside setup .. terminate: direct calls fail instead of reaching a freed instance."""
        self._instance = None
        for call in _CALLS:
            setattr(self, f"_{call}", self._not_instantiated(getattr(self._fmi, call)))
        self._forward_only.value = 1
        self._step_outputs = ()
        self._termination = None

    def _function(self, name: str):
        """The FMI function ``name`` of the instantiated FMU (FMPy declared its types)."""
        if self._instance is None:
            return self._not_instantiated(name)
        return getattr(self._fmu.dll, name)

    def _not_instantiated(self, function: str):
        def fail(*arguments):
            raise ComponentError(self.name, function, "the FMU is not instantiated (no setup, "
                                 "or terminated)", self._clock.value)
        return fail

    def _failure(self, function: str, status: int) -> ComponentError:
        if status == _FATAL:
            self._dead = True
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        return ComponentError(self.name, function, f"status {label}", self._clock.value,
                              tuple(self.log))

    def _error(self, error: FMICallException) -> ComponentError:
        return self._failure(error.function, error.status)

    def _record_log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        category_text = category.decode("utf-8", "replace") if category else ""
        message_text = message.decode("utf-8", "replace") if message else ""
        self.log.append(f"[{label}] {category_text}: {message_text}")

    def _log_fmi3(self, environment, status, category, message) -> None:
        self._record_log(status, category, message)

    def _fmi2_callbacks(self) -> fmi2.fmi2CallbackFunctions:
        callbacks = fmi2.fmi2CallbackFunctions()
        callbacks.logger = _log_fmi2
        callbacks.componentEnvironment = key = next(_ENVIRONMENTS)
        _FMI2_LOGGING[key] = self
        callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(free)
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(byref(callbacks))
        return callbacks


_ENVIRONMENTS = itertools.count(1)
_FMI2_LOGGING: weakref.WeakValueDictionary[int, FmuComponent] = weakref.WeakValueDictionary()
"""componentEnvironment -> component. FMPy's logger proxy (which formats the message) keeps
one Python logger for the process, the last registered, so FMI 2 messages are routed here by
the environment each instance passes to its logger."""


@fmi2.fmi2CallbackLoggerTYPE
def _log_fmi2(environment, instance_name, status, category, message) -> None:
    component = _FMI2_LOGGING.get(environment)
    if component is not None:
        component._record_log(status, category, message)


def _start_value(value_type: VariableType, text: str | None) -> float | str | bytes | None:
    """A start value from the model description: a float for numeric types (Booleans 0/1),
    ``str`` for String, ``bytes`` for Binary (hexadecimal in the XML)."""
    if text is None:
        return None
    if value_type is VariableType.STRING:
        return text
    if value_type is VariableType.BINARY:
        return bytes.fromhex(text.removeprefix("0x"))
    if value_type is VariableType.BOOLEAN:
        return 1.0 if text.strip() in ("true", "1") else 0.0
    try:
        return float(text)
    except ValueError:
        return None


def describe_fmu(path: str | Path) -> str:
    """A readable summary of an FMU: model, FMI version, capabilities and every variable with
    its FMI type (``[n,m]`` for an array), causality, unit, start value and description
    (`cosim info`)."""
    path = Path(path)
    model = _model_description(path)
    cosimulation = model.coSimulation
    lines = [
        f"{model.modelName}  (FMI {model.fmiVersion} Co-Simulation{'' if cosimulation else ' not supported'})",
        *([f"  {model.description}"] if model.description else []),
        f"  generated by {model.generationTool}",
        f"  state get/set: {'yes' if cosimulation and cosimulation.canGetAndSetFMUstate else 'no'}",
        "",
        f"  {'variable':<22} {'type':<12} {'causality':<11} {'unit':<10} {'start':>12}  description",
    ]
    for variable in model.modelVariables:
        start = "" if variable.start is None else str(variable.start)
        shape = f"[{','.join(map(str, _shape(variable)))}]" if variable.dimensions else ""
        lines.append(f"  {variable.name:<22} {variable.type + shape:<12} {variable.causality:<11} "
                     f"{variable.unit or '':<10} {start:>12}  {variable.description or ''}")
    return "\n".join(lines)
