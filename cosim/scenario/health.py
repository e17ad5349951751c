"""Run health: how physical a run was, computed for every run whatever its `outputs:` list.

The checks are data: each `Check` names the variables it watches ("component.variable"
patterns, fnmatch on each part), the statistic it takes of each, and a limit, either a number
or the name of a parameter of each matched component or of a sub-model of it (a JointDrive's
drive.I_peak), read from the FMU after initialisation, so a scenario's `motor:` overrides
count. A check whose patterns match no variable of the run's
system is left out (the stance-only ankle checks in walking, the ground signals before the
biped records them): to check a new signal, add a row to `CHECKS`.

Statistics (`cosim.engine.Statistics`, each sample held over the step it starts):
``peak`` max |x|, ``maximum``, ``minimum``, ``rms``, ``share`` the fraction of the run during
which any matched flag is set (> 0.5). The worst matched variable decides; a check fails when
its statistic lies beyond its limit by more than its margin, and each failure is a warning
with its reason. Whether the initialisation settled comes from the engine's coupling.
"""

from __future__ import annotations

import fnmatch
import math
import re
import textwrap
from dataclasses import dataclass
from fnmatch import fnmatchcase

from cosim.engine import CouplingStatistics, Statistics, System
from cosim.engine.variables import Causality

SATURATION_SHARE = 0.05
"""Share of the run with a drive saturated (voltage) or current-limited above which it warns."""
GROUND_TOLERANCE = 1e-3
"""m below the ground (z = 0) a point may go before it warns (a compliant contact's penetration)."""
FRICTION_COEFFICIENT = 0.8
"""mu of the stance leg's foot on the floor (rubber on floor, as the biped's default)."""
PENETRATION_BOUND = 5e-3
"""m: how deep the biped's lowest point may sink into the ground (its heels and toes sink about
1.5 mm standing on one foot, 3.4 mm at the heaviest landing of the shipped walks)."""
PITCH_BOUND = 0.2
"""rad: the largest trunk pitch (about 11 deg) a walk that keeps its trunk upright may reach."""


@dataclass(frozen=True)
class Check:
    """One health figure: `statistic` of every variable matching `patterns`, against `limit`
    (a number, the name of a parameter of each matched component, or None: reported only);
    `below`: the limit is a lower bound. `problem` is the warning's reason."""

    key: str
    patterns: tuple[str, ...]
    statistic: str
    unit: str
    limit: float | str | None = None
    below: bool = False
    margin: float = 0.0
    problem: str = ""


CHECKS = (
    Check("peak_current", ("drive_*.i",), "peak", "A", "I_peak", margin=1e-3,
          problem="drive current above the amplifier's peak limit"),
    Check("rms_current", ("drive_*.i",), "rms", "A", "I_cont",
          problem="RMS drive current above the amplifier's continuous limit"),
    Check("peak_winding_temperature", ("drive_*.T_winding",), "maximum", "K", "motor.T_winding_max",
          problem="motor winding too hot"),
    Check("voltage_saturated", ("drive_*.voltage_saturated",), "share", "1", SATURATION_SHARE,
          problem="drive voltage saturated"),
    Check("current_limited", ("drive_*.current_limited",), "share", "1", SATURATION_SHARE,
          problem="drive current limited"),
    Check("slack_muscle", ("muscle_*.slack",), "share", "1"),
    Check("peak_hip_deviation", ("leg.hip_deviation",), "maximum", "m"),
    Check("lowest_point", ("leg.hip_z", "leg.*knee_z", "leg.*ankle_z"), "minimum", "m", -GROUND_TOLERANCE,
          below=True, problem="leg below the ground"),
    # the paper's stance leg (ankle pinned): what the ground would have to give the foot
    Check("min_ankle_normal_force", ("leg.ankle_Fz",), "minimum", "N", 0.0, below=True,
          problem="foot pulling the ground"),
    Check("max_friction_demand", ("leg.friction_demand", "leg.friction_demand_*"), "maximum", "1",
          FRICTION_COEFFICIENT, problem="foot slipping (friction demand above mu)"),
    Check("cop_margin", ("leg.cop_margin",), "minimum", "m", 0.0, below=True,
          problem="centre of pressure outside the foot"),
    # the biped: its feet on compliant ground, its trunk
    Check("min_foot_normal_force", ("leg.fz_*",), "minimum", "N", 0.0, below=True,
          problem="foot pulling the ground"),
    Check("lowest_body_point", ("leg.lowest_z",), "minimum", "m", -PENETRATION_BOUND, below=True,
          problem="a body below the ground beyond the contact's penetration"),
    Check("peak_trunk_pitch", ("leg.pitch",), "peak", "rad", PITCH_BOUND, problem="trunk pitched over"),
)

CHECK_BY_KEY = {c.key: c for c in CHECKS}


@dataclass(frozen=True)
class Watch:
    """A check bound to a system: its variables and each one's limit reference."""

    check: Check
    variables: tuple[str, ...]
    limits: tuple[str | float | None, ...]


def watches(system: System, checks: tuple[Check, ...] = CHECKS) -> list[Watch]:
    """The checks that match variables of `system`, with their variables and limits. Each
    pattern's component part is matched against the component names, and its variable part
    only against the variables of the components it matched (by name when it has no wildcard)."""
    out = []
    for check in checks:
        patterns = [p.partition(".")[::2] for p in check.patterns]
        matched = tuple(f"{c.name}.{v}" for c in system.components
                        for v in _matching(c.variables, [pv for pc, pv in patterns if fnmatchcase(c.name, pc)]))
        if not matched:
            continue
        limits = tuple(_parameter(system, n.partition(".")[0], check.limit) if isinstance(check.limit, str)
                       else check.limit for n in matched)
        out.append(Watch(check, matched, limits))
    return out


def _matching(variables: dict, patterns: list[str]) -> list[str]:
    """The names of `variables` (name -> Variable, in the component's order) that are not
    parameters and match any of the fnmatch `patterns`, in that order."""
    found = set()
    for pattern in patterns:
        if any(c in pattern for c in "*?["):
            found.update(filter(re.compile(fnmatch.translate(pattern)).match, variables))
        elif pattern in variables:
            found.add(pattern)
    names = [v for v in found if variables[v].causality is not Causality.PARAMETER]
    order = list(variables) if len(names) > 1 else names
    return sorted(names, key=order.index)


def _parameter(system: System, component: str, name: str) -> str:
    """"component.name", or the parameter of that name in a sub-model of the component
    (a JointDrive's drive.I_peak)."""
    variables = system.components[system.position(component)].variables
    found = name if name in variables else next((v for v in variables if v.endswith("." + name)), name)
    return f"{component}.{found}"


def observer(bound: list[Watch]) -> Statistics:
    """The engine observer that gathers what `bound` needs."""
    signals = [v for w in bound if w.check.statistic != "share" for v in w.variables]
    flags = {w.check.key: w.variables for w in bound if w.check.statistic == "share"}
    constants = sorted({limit for w in bound for limit in w.limits if isinstance(limit, str)})
    return Statistics(signals, flags=flags, constants=constants)


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def summary(bound: list[Watch], stats: Statistics, coupling: CouplingStatistics | None) -> dict:
    """The sidecar's ``health``: per check its value, limit, worst variable (and when), ok;
    the initialisation; and one warning per failed check."""
    results = stats.result()
    checks, warnings = {}, []
    for w in bound:
        c = w.check
        rows = []
        for variable, limit_ref in zip(w.variables, w.limits):
            limit = stats.constants[limit_ref] if isinstance(limit_ref, str) else limit_ref
            if c.statistic == "share":
                value, time = (stats.flag_times()[c.key] / stats.duration if stats.duration > 0 else 0.0), None
            else:
                r = results[variable]
                value, time = {"peak": (r.peak, None), "maximum": (r.maximum, r.time_of_maximum),
                               "minimum": (r.minimum, r.time_of_minimum), "rms": (r.rms, None)}[c.statistic]
            excess = (limit - value if c.below else value - limit) if limit is not None else -math.inf
            rows.append((excess if not math.isnan(excess) else -math.inf, value, limit, variable, time))
            if c.statistic == "share":
                break  # one figure for the group
        excess, value, limit, variable, time = max(rows, key=lambda row: (row[0], row[1] if not c.below else -row[1]))
        ok = not excess > c.margin
        entry = {"value": _finite(value), "unit": c.unit, "limit": limit, "ok": ok}
        if c.statistic != "share":
            entry["variable"] = variable
        if time is not None:
            entry["time"] = time
        checks[c.key] = entry
        if not ok:
            where = f" ({variable}" + (f" at t = {time:.4g} s)" if time is not None else ")") if c.statistic != "share" else ""
            bound_text = ">=" if c.below else "<="
            warnings.append(f"{c.problem}: {c.key} {_format(value, c.unit)}{where}, limit {bound_text} "
                            f"{_format(limit, c.unit)}")
    initialization = None
    if coupling is not None:
        loops = [vars(loop) for loop in coupling.algebraic_loops]
        initialization = {"settled": coupling.initialization_settled, "passes": coupling.initialization_passes,
                          "algebraic_loops": loops}
        if not coupling.initialization_settled:
            warnings.append(f"initialisation did not settle after {coupling.initialization_passes} passes")
    return {"warnings": warnings, "initialization": initialization, "duration": stats.duration, "checks": checks}


def _format(value: float, unit: str) -> str:
    if unit == "1":
        return f"{value:.3g}"
    return f"{value:.4g} {unit}"


def report(health: dict) -> tuple[list[str], list[str]]:
    """Printable lines: the verdict and every figure against its limit (a failed one marked
    '!'), wrapped; and one line per warning."""
    figures = []
    for key, entry in health["checks"].items():
        value = "unbounded" if entry["value"] is None else _format(entry["value"], entry["unit"])
        if entry["limit"] is not None:
            below = CHECK_BY_KEY[key].below if key in CHECK_BY_KEY else False
            relation = (">=" if below else "<=") if entry["ok"] else ("<" if below else ">")
            value += f" {relation} {_format(entry['limit'], entry['unit'])}" + ("" if entry["ok"] else " !")
        figures.append(f"{key} {value}")
    init = health["initialization"]
    if init is not None:
        figures.append(f"initialisation {'settled' if init['settled'] else 'not settled !'}")
    count = len(health["warnings"])
    verdict = "ok" if not count else f"{count} warning{'s' if count > 1 else ''}"
    summary = textwrap.wrap(f"health: {verdict}; " + ", ".join(figures), width=110, subsequent_indent="  ")
    return summary, [f"warning: {w}" for w in health["warnings"]]
