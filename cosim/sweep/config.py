"""The sweep file, as frozen pydantic models, and its expansion into validated runs.

    name: push_sweep                      # optional; default: the file's stem
    base: ../stance_push.yaml             # scenario (leg or system), relative to this file
    axes:                                 # YAML key paths into the scenario
      muscle.K: [20000, 30000, 40000]                 # a list of values
      external_forces.0.start: {start: 0.05, stop: 0.1, num: 3}   # linspace, stop included
      control.kp: {start: 300, stop: 500, step: 100}  # start, start+step, ... <= stop
    mode: grid                            # grid (every combination) | random
    samples: 10                           # random only: number of runs
    seed: 0                               # random only
    output: ../../out/sweeps/push_sweep   # relative to this file (default out/sweeps/<name>/)
    metrics: [peak_hip_deviation_m, energy_J, max:leg.hip_x]   # default (leg): every leg metric
    scheduler: tcp://127.0.0.1:8786       # default: a local 2-worker cluster

A key path is dot-separated; a list index is `.0` or `[0]`; a mapping key that holds a dot
is quoted in brackets: `system.parameters["drive.V_max"]` (a system scenario's
"component.variable" keys). Metrics are the leg ones (`metrics.METRICS`, leg sweeps only) or
`STATISTIC:component.variable` of a variable the base scenario records (a system sweep
names its metrics: it has no default).

Every mistake is one line naming the file, the key path and the line, through the
scenario loader's error machinery. An axis key that the scenario schema (or, for `muscle.*`,
`motor.*` and a system's start values, the FMU) does not have is such a mistake. A value the
scenario rejects (say `muscle.K: -5`) only makes that run "invalid": the others still run.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError, field_validator

from cosim.cache import sources_hash
from cosim.scenario import loader, systems
from cosim.scenario.loader import check_key, parse_key, set_key
from cosim.scenario.run import one_line
from cosim.scenario.schema import Count, Number, Scenario, check_name

from . import metrics as metrics_


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


MAX_RUNS = 10_000
"""Most runs a sweep may generate (counted before any is generated)."""


class Range(_Model):
    """Numbers from `start` to `stop` (both included): `num` evenly spaced ones, or every
    `step`. With neither, random mode draws uniformly from [start, stop]."""

    start: Number = Field(description="First value")
    stop: Number = Field(description="Last value (included)")
    num: Count | None = Field(None, ge=1, le=MAX_RUNS, description="Number of evenly spaced values (numpy.linspace)")
    step: Number | None = Field(None, description="Spacing: start, start + step, ... up to stop")

    def count(self) -> int | None:
        """How many discrete values, or None for a continuous range; ValueError for a step
        of 0 or one that walks away from stop."""
        if self.num is not None:
            return self.num
        if self.step is None:
            return None
        if self.step == 0 or (self.stop - self.start) * self.step < 0:
            raise ValueError(f"step {self.step} never goes from start {self.start} to stop {self.stop}")
        steps = (self.stop - self.start) / self.step + 1e-9
        return int(np.floor(steps)) + 1 if steps < MAX_RUNS else MAX_RUNS + 1

    def values(self) -> list[float] | None:
        """The discrete values, or None for a continuous range."""
        count = self.count()
        if count is None:
            return None
        if self.num is not None:
            points = np.linspace(self.start, self.stop, self.num)
        else:
            points = self.start + self.step * np.arange(count)
        return [float(f"{v:.12g}") for v in points]  # 0.30000000000000004 -> 0.3


def _axis_kind(value: Any) -> str:
    return "range" if isinstance(value, dict) else "list"


Axis = Annotated[Union[Annotated[list[Any], Tag("list")], Annotated[Range, Tag("range")]],
                 Discriminator(_axis_kind)]


class Sweep(_Model):
    """A parameter sweep over one base scenario."""

    @field_validator("name")
    @classmethod
    def _plain_name(cls, name: str | None) -> str | None:
        return name if name is None else check_name(name)

    name: str | None = Field(None, description="Sweep name; default: the sweep file's stem")
    description: str = Field("", description="Free text")
    base: str = Field(description="Base scenario YAML file, relative to the sweep file")
    axes: dict[str, Axis] = Field(min_length=1, description="Scenario key path -> list of values or range")
    mode: Literal["grid", "random"] = Field("grid", description="grid: every combination; random: `samples` draws")
    samples: Count | None = Field(None, ge=1, le=MAX_RUNS, description="Number of runs (random mode)")
    seed: Count = Field(0, ge=0, description="Random seed (random mode)")
    output: str | None = Field(None, description="Output folder, relative to the sweep file (default out/sweeps/<name>/)")
    metrics: tuple[Annotated[str, Field(max_length=300)], ...] | None = Field(
        None, description="Summary metrics: leg metric names or STATISTIC:component.variable (default, leg only: "
                          "every leg metric)")
    scheduler: str | None = Field(None, description="Dask scheduler address (default: a local 2-worker cluster)")


# -- one run ---------------------------------------------------------------------------------


@dataclass
class Run:
    """One generated scenario. `status` is "pending" (valid, to run) or "invalid"."""

    params: dict[str, Any]
    scenario: Scenario | systems.SystemScenario | None
    id: str
    status: str = "pending"
    error: str = ""


@dataclass
class Plan:
    """A loaded sweep: every run, validated; where to write; which FMUs to use (a leg
    sweep's built ones; a system sweep's runs name theirs, absolute)."""

    file: Path
    name: str
    sweep: Sweep
    base_file: Path
    output: Path
    runs: list[Run]
    metrics: tuple[str, ...]
    fmus: dict[str, str]
    v_max_default: float | None
    scheduler: str | None = None

    @property
    def runs_dir(self) -> Path:
        return self.output / "runs"


def run_files(scenario: Scenario | systems.SystemScenario, fmus: dict[str, str]) -> list[Path]:
    """The FMU and SSP files a run reads: a leg run's drive and muscle FMUs (and joint drive:
    the scenario's own, else the plan's `fmus`), a system run's component FMUs and package."""
    if isinstance(scenario, Scenario):
        return [Path(getattr(scenario.fmus, key) or fmus[key]) for key in fmus]
    spec = scenario.system
    return [Path(c.fmu) for c in spec.components.values()] + ([] if spec.ssp is None else [Path(spec.ssp)])


def file_hash(path: Path, known: dict[Path, str]) -> str:
    """SHA-256 of a file's contents (its path if it is not a file), once per file (`known`)."""
    if path not in known:
        known[path] = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else f"no file {path}"
    return known[path]


def run_id(scenario: Scenario | systems.SystemScenario, files: list[Path], code: str,
           known: dict[Path, str] | None = None) -> str:
    """Identity of a run: a hash of its resolved (validated, defaults filled in) scenario, of
    the contents of every FMU and SSP file it reads (`run_files`) and of cosim's sources
    (`code`, `cosim.cache.sources_hash`): a rebuilt FMU or changed code makes a new run."""
    text = json.dumps(scenario.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    digest = hashlib.sha256(text.encode("utf-8") + b"\0" + code.encode())
    for file in files:
        digest.update(b"\0" + file_hash(file, {} if known is None else known).encode())
    return digest.hexdigest()[:16]


def run_yaml(scenario: Scenario | systems.SystemScenario, fmus: dict[str, str]) -> str:
    """The resolved scenario as YAML, with the FMU files made explicit (workers never build;
    a system scenario's are absolute already)."""
    data = scenario.model_dump(mode="json", by_alias=True)
    if isinstance(scenario, Scenario):
        data["fmus"] = {key: data["fmus"][key] or fmus[key] for key in fmus}
    return yaml.safe_dump(data, sort_keys=False)


# -- combinations ----------------------------------------------------------------------------


def combinations(sweep: Sweep, doc) -> list[dict[str, Any]]:
    """Axis key -> value, one dict per run (grid: itertools.product in axis order; random:
    independent uniform draws, from the list / discrete range or from [start, stop])."""
    keys = list(sweep.axes)
    if sweep.mode == "grid":
        if sweep.samples is not None:
            raise doc.error(("samples",), "is only used with mode: random", key=True)
        counts, total = {}, 1
        for key, axis in sweep.axes.items():
            counts[key] = _count(axis, key, doc)
            if counts[key] is None:
                raise doc.error(("axes", key), "a grid range needs num or step "
                                "(only mode: random draws from a continuous range)", key=True)
            if not counts[key]:
                raise doc.error(("axes", key), "has no values")
            total *= counts[key]
            if total > MAX_RUNS:
                raise doc.error(("axes", key), f"the grid has more than {MAX_RUNS} runs up to this axis "
                                f"({' x '.join(str(n) for n in counts.values())})", key=True)
        values = [axis.values() if isinstance(axis, Range) else list(axis) for axis in sweep.axes.values()]
        return [dict(zip(keys, combo)) for combo in itertools.product(*values)]
    if sweep.samples is None:
        raise doc.error(("mode",), "random needs samples: N", key=True)
    rng = np.random.default_rng(sweep.seed)
    runs = [{} for _ in range(sweep.samples)]
    for key, axis in sweep.axes.items():
        if _count(axis, key, doc) is not None and _count(axis, key, doc) > MAX_RUNS:
            raise doc.error(("axes", key), f"has more than {MAX_RUNS} values", key=True)
        discrete = axis.values() if isinstance(axis, Range) else list(axis)
        if discrete is not None and not discrete:
            raise doc.error(("axes", key), "has no values")
        if discrete is None and not axis.start <= axis.stop:
            raise doc.error(("axes", key, "stop"), f"{axis.stop} is below start {axis.start}: "
                            "a random draw needs start <= stop")
        for run in runs:
            if discrete is None:
                run[key] = float(f"{rng.uniform(axis.start, axis.stop):.12g}")
            else:
                run[key] = copy.deepcopy(discrete[int(rng.integers(len(discrete)))])
    return runs


def _count(axis, key: str, doc) -> int | None:
    """Number of values of one axis (None: a continuous range), a bad step as the file's error."""
    if not isinstance(axis, Range):
        return len(axis)
    try:
        return axis.count()
    except ValueError as error:
        raise doc.error(("axes", key, "step"), str(error)) from None


# -- loading ---------------------------------------------------------------------------------


def _validation_message(errors: ValidationError, doc: loader.Document) -> tuple[tuple, str, bool]:
    """The first pydantic error of the sweep file as (key path, message, at the key)."""
    def yaml_path(loc):  # drop the union tag pydantic puts after axes.<key>
        loc = tuple(loc)
        return loc[:2] + loc[3:] if len(loc) > 2 and loc[0] == "axes" else loc

    # An unknown key before a missing one: a misspelt key is what makes the other missing.
    first = min(errors.errors(), key=lambda e: (e["type"] == "missing", doc.line(yaml_path(e["loc"]))))
    loc = yaml_path(first["loc"])
    if first["type"] == "extra_forbidden":
        owner = Range if loc[:1] == ("axes",) else Sweep
        return loc, f"unknown key '{loc[-1]}' (allowed: {', '.join(owner.model_fields)})", True
    if first["type"] == "list_type" and loc[:1] == ("axes",):
        return loc, (f"{first.get('input')!r}: expected a list of values or {{start, stop, num}} "
                     "or {start, stop, step}"), False
    return loader.error_message(dict(first, loc=loc))


def load(file: str | Path, output: str | Path | None = None, check_models: bool = True,
         overrides: tuple[loader.Override, ...] = ()) -> Plan:
    """Read the sweep file, load its base scenario, generate and validate every run.
    Builds (or finds) the FMUs once, here in the client. Raises ScenarioError (one line,
    exit code 2) for a mistake in the sweep file or its base scenario; ``overrides``
    (command-line ``--set`` ...) change the base scenario."""
    from cosim.scenario.system import ModelError, default_outputs, fmu_paths, supply_voltage

    file = Path(file)
    doc = loader.Document(file, loader.read(file))
    if not isinstance(doc.data, dict):
        raise doc.error((), f"expected a mapping of keys, got {type(doc.data).__name__}")
    try:
        sweep = Sweep.model_validate(doc.data)
    except ValidationError as errors:
        raise doc.error(*_validation_message(errors, doc)) from None

    base_file = file.parent / sweep.base
    if not base_file.exists():
        raise doc.error(("base",), f"no such scenario file '{base_file}'")
    base, base_doc = _base_scenario(base_file, doc, overrides)
    leg = isinstance(base, Scenario)
    if leg:
        try:
            models = fmu_paths(base, base_file.parent)
        except ModelError as error:
            raise base_doc.error(error.path, error.message) from None
        fmus = {key: str(Path(path).resolve()) for key, path in vars(models).items() if path is not None}
        recorded = base.outputs if base.outputs is not None else default_outputs(base)
        v_max_default = supply_voltage(models.drive)
    else:  # its FMU files absolute, as the runs live elsewhere; its own mistakes at its lines
        base = systems.absolute(base, base_file.parent)
        fmus, v_max_default = {}, None
        if base_doc is None:  # an SSP package: its mistakes are the sweep's `base:`
            try:
                recorded = systems.build_system(base, base_file.parent).outputs
            except systems.SystemScenarioError as error:
                raise doc.error(("base",), f"{base_file}: {error.message}") from None
        else:
            recorded = loader.check(base, base_doc).outputs
    base_data = base.model_dump(mode="json", by_alias=True)
    for key in fmus:  # a leg's explicit FMU files: absolute too
        if base_data["fmus"][key] is not None:
            base_data["fmus"][key] = fmus[key]

    paths = {}
    for key in sweep.axes:
        paths[key] = parse_key(key)
        problem = check_key(paths[key], base_data, type(base))
        if problem:
            raise doc.error(("axes", key), problem, key=True)
    metrics = _metrics(sweep, doc, leg, recorded)

    runs, code, known = [], sources_hash(), {}
    for params in combinations(sweep, doc):
        data = copy.deepcopy(base_data)
        for key, value in params.items():
            set_key(data, paths[key], value)
        scenario, path, message, _ = loader.validate(data)
        if scenario is None:
            runs.append(Run(params, None, _hash_params(params), "invalid", f"{loader.format_path(path)}: {message}"))
            continue
        if not leg:
            scenario = systems.absolute(scenario, base_file.parent)  # an axis may name another FMU
        run = Run(params, scenario, run_id(scenario, run_files(scenario, fmus), code, known))
        if check_models:
            run.status, run.error = _check_models(scenario, fmus, base_file.parent, paths, doc)
        runs.append(run)

    name = sweep.name or file.stem
    if output is not None:
        folder = Path(output)
    elif sweep.output is not None:
        folder = file.parent / sweep.output
    else:
        folder = Path("out") / "sweeps" / name
    return Plan(file=file, name=name, sweep=sweep, base_file=base_file, output=folder.resolve(), runs=runs,
                metrics=metrics, fmus=fmus, v_max_default=v_max_default, scheduler=sweep.scheduler)


def _base_scenario(base_file: Path, doc: loader.Document, overrides: tuple[loader.Override, ...]):
    """(base scenario, its Document) of the sweep's `base:`: a scenario YAML, or an SSP package
    run as `cosim run` runs it (`systems.from_ssp`; Document None, no overrides)."""
    if base_file.suffix.lower() == ".ssp":
        if overrides:
            raise loader.ScenarioError(f"{overrides[0].option}: an SSP package (.ssp) runs as it is, without overrides")
        try:
            return systems.from_ssp(base_file), None
        except systems.SystemScenarioError as error:  # it names the file
            raise doc.error(("base",), error.message) from None
    try:
        base_text = loader.read(base_file)
    except loader.ScenarioError as error:
        raise doc.error(("base",), str(error)) from None
    return loader.parse(base_text, base_file, overrides)


def _metrics(sweep: Sweep, doc: loader.Document, leg: bool, recorded: tuple[str, ...]) -> tuple[str, ...]:
    """The sweep's metric names, each checked (`metrics.parse`; a variable the base records)."""
    if sweep.metrics is None:
        if leg:
            return metrics_.METRICS
        raise doc.error(("metrics",), "a system sweep names its metrics, e.g. [max:muscle.f, final:drive.x] "
                        f"(STATISTIC:component.variable, STATISTIC: {', '.join(metrics_.STATISTICS)})", key=True)
    for i, name in enumerate(sweep.metrics):
        try:
            signal = metrics_.parse(name, leg)
        except ValueError as error:
            raise doc.error(("metrics", i), str(error)) from None
        if signal is not None and signal[1] not in recorded:
            listing = ", ".join(recorded[:12]) + (", ..." if len(recorded) > 12 else "")
            raise doc.error(("metrics", i), f"'{name}': the base scenario does not record '{signal[1]}' "
                            f"(its outputs: {listing})")
    return sweep.metrics


def _hash_params(params: dict) -> str:
    text = json.dumps(params, sort_keys=True, default=str)
    return "invalid-" + hashlib.sha256(text.encode("utf-8")).hexdigest()[:8]


def _check_models(scenario, fmus, base_dir, paths, doc) -> tuple[str, str]:
    """Build the run's system once (names against the FMUs, the leg at its start). A model
    error at an axis key is a sweep mistake; any other failure makes the run invalid."""
    from cosim.scenario.system import ModelError

    data = yaml.safe_load(run_yaml(scenario, fmus))
    try:
        loader.build(type(scenario).model_validate(data), base_dir)
    except (ModelError, systems.SystemScenarioError) as error:
        for key, path in paths.items():
            if tuple(error.path) == path:
                raise doc.error(("axes", key), error.message, key=True) from None
        return "invalid", f"{loader.format_path(error.path)}: {error.message}"
    except Exception as error:  # noqa: BLE001 - the leg model's own checks (ValueError, ...)
        return "invalid", one_line(error)
    return "pending", ""
