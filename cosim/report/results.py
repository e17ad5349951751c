"""A results CSV of `cosim run` with its JSON sidecar, and the names found in its columns.

Columns are ``component.variable`` (``leg.tau_knee``, ``drive_left_e2.V``); a leg run has
``leg.*`` columns with a leg prefix per side when walking (``leg.left_q_knee``). Every
reader below looks for the columns it needs and returns nothing when they are missing, so
a CSV with fewer (or other) columns still gives whatever can be drawn from it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.errors import UserError
from cosim.scenario.run import sidecar_path
from cosim.scenario.schema import MUSCLES, Scenario, default_gains


class ResultsError(UserError):
    exit_code = 2


@dataclass
class Results:
    csv: Path
    table: pd.DataFrame
    note: str | None  # "run ended early at t=... s: ..." when the CSV says so
    sidecar: dict  # {} when there is none
    used: set[str] = field(default_factory=set)  # columns read through `get` (drawn somewhere)

    @property
    def time(self) -> np.ndarray:
        return self.table["time"].to_numpy()

    def has(self, *columns: str) -> bool:
        return all(c in self.table for c in columns)

    def get(self, column: str) -> np.ndarray:
        self.used.add(column)
        return self.table[column].to_numpy()

    @cached_property
    def units(self) -> dict[str, str]:
        return dict(self.sidecar.get("units") or {})

    @cached_property
    def scenario(self) -> Scenario | None:
        try:
            return Scenario.model_validate(self.sidecar["scenario"])
        except Exception:  # no sidecar, or one of another version: captions say less
            return None

    @property
    def name(self) -> str:
        return self.scenario.name if self.scenario else self.csv.stem

    @cached_property
    def sides(self) -> list[str]:
        """Leg prefixes present: [''] for one leg, ['left_', 'right_'] for two; [] if no leg."""
        found = [p for p in ("left_", "right_") if any(c.startswith(f"leg.{p}") for c in self.table)]
        if found:
            return found
        return [""] if any(c.startswith("leg.") for c in self.table) else []

    def muscles(self, side: str) -> list[str]:
        """Muscles of one leg with a recorded force, reference or cable position."""
        return [m for m in MUSCLES if any(c in self.table for c in
                                          (f"muscle_{side}{m}.f", f"leg.{side}f_ref_{m}", f"drive_{side}{m}.x"))]

    @cached_property
    def push_times(self) -> list[float]:
        """Times (s) at which the external force on the hip switches on or off."""
        if "leg.F_ext_x" not in self.table:
            return []
        F = np.hypot(self.get("leg.F_ext_x"), self.table.get("leg.F_ext_z", 0.0 * self.table["leg.F_ext_x"]))
        on = F > 1e-9
        return [float(self.time[i + 1]) for i in np.flatnonzero(np.diff(on.astype(int)))]

    def parameter(self, key: str, name: str) -> float | None:
        """A MotorDrive ('motor') or Muscle ('muscle') parameter of the run: the sidecar's
        record of the parameters in effect, else the scenario's override, else None."""
        effective = (self.sidecar.get("parameters") or {}).get(key) or {}
        if name in effective:
            return float(effective[name])
        overrides = getattr(self.scenario, key, None) or {}
        return float(overrides[name]) if name in overrides else None

    def gains(self, muscle: str) -> tuple[float, float]:
        """(Kp V/mm, Kd V.s/mm) of a muscle ('e2')."""
        recorded = (self.sidecar.get("parameters") or {}).get("gains") or {}
        if muscle in recorded:
            return float(recorded[muscle]["Kp"]), float(recorded[muscle]["Kd"])
        g = self.scenario.gains_of(muscle) if self.scenario else default_gains(muscle)
        return g.Kp, g.Kd


def read(csv: str | Path) -> Results:
    """The results table of a CSV (comment lines skipped) and its sidecar, if any."""
    csv = Path(csv)
    try:
        text = csv.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ResultsError(f"{csv}: no such results file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ResultsError(f"{csv}: cannot read it ({error})") from None
    note = next((line[2:] for line in text.splitlines() if line.startswith("# ")), None)
    try:
        table = pd.read_csv(csv, comment="#")
    except Exception as error:  # pandas raises several types
        raise ResultsError(f"{csv}: not a results CSV ({error})") from None
    if "time" not in table or table.empty:
        raise ResultsError(f"{csv}: not a results CSV (no 'time' column or no rows)")
    numeric = table.select_dtypes("number")
    if "time" not in numeric:
        raise ResultsError(f"{csv}: its 'time' column is not numeric")
    sidecar = {}
    side = sidecar_path(csv)
    if side.exists():
        try:
            sidecar = json.loads(side.read_text(encoding="utf-8"))
        except ValueError as error:
            raise ResultsError(f"{side}: not a JSON sidecar ({error})") from None
    return Results(csv, numeric, note, sidecar if isinstance(sidecar, dict) else {})
