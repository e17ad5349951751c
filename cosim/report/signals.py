"""Generic plots of any results CSV: chosen columns against time, one panel per unit.

Signals of one unit (from the sidecar's ``units``; without a sidecar, one panel per signal)
share a panel, at most `PER_PANEL` to a panel.
"""

from __future__ import annotations

import difflib

from cosim import figure_style as style
from cosim.figure_style import Drawn

from .results import Results, ResultsError

PER_PANEL = 6


def check(r: Results, signals: list[str]) -> None:
    """Every signal is a numeric column of the CSV, else ResultsError naming the missing ones."""
    missing = [s for s in signals if s not in r.table.columns or s == "time"]
    if not missing:
        return
    hints = []
    for s in missing:
        close = difflib.get_close_matches(s, [c for c in r.table.columns if c != "time"], n=3, cutoff=0.5)
        hints.append(f"'{s}'" + (f" (did you mean {', '.join(close)}?)" if close else ""))
    shown = ", ".join(c for c in list(r.table.columns)[1:13])
    more = ", ..." if len(r.table.columns) > 13 else ""
    raise ResultsError(f"{r.csv}: no numeric column {'; '.join(hints)}; its columns: {shown}{more}")


def panels_of(r: Results, signals: list[str]) -> list[tuple[str, list[str]]]:
    """(unit, signals) per panel, in the order the signals were given."""
    groups: dict[str, list[str]] = {}
    for s in signals:
        unit = r.units.get(s, "")
        key = unit if r.units else s
        groups.setdefault(key, []).append(s)
    out = []
    for key, names in groups.items():
        for i in range(0, len(names), PER_PANEL):
            out.append((r.units.get(names[0], ""), names[i: i + PER_PANEL]))
    return out


def draw(r: Results, signals: list[str], name: str = "signals", caption: str | None = None) -> Drawn:
    """One figure of the signals against time."""
    check(r, signals)
    groups = panels_of(r, signals)
    fig, axes = style.panels(len(groups), height=2.0)
    for ax, (unit, names) in zip(axes[:, 0], groups):
        for k, s in enumerate(names):
            ax.plot(r.time, r.get(s), label=s, color=style.SERIES[k % len(style.SERIES)])
        ax.set_ylabel(f"[{unit}]" if unit else (names[0] if len(names) == 1 else "value"))
        style.mark_events(ax, r.push_times)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[-1, 0].set_xlabel("time [s]")
    return Drawn(name, fig, caption or f"Recorded signals of {r.csv.name} against time"
                 + (", one panel per unit." if r.units else "."))
