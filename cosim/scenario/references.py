"""Reference results of the shipped scenarios, regenerated only on purpose (`cosim references`).

For every `scenarios/*.yaml`: `results/<name>.csv`, its sidecar `results/<name>.csv.json`
(scenario hash, versions, wall time); `cosim references` adds the figures in
`results/<name>_plots/` (cosim.report). CI runs each scenario again and checks it against
these files with `cosim compare`.
"""

from __future__ import annotations

from pathlib import Path

from cosim import progress

from .run import run_file


def shipped_scenarios(folder: Path) -> list[Path]:
    return sorted(Path(folder).glob("*.yaml"))


def regenerate(scenarios: Path, results: Path) -> list[Path]:
    """Runs every scenario of ``scenarios`` into ``results``; returns the CSV paths."""
    written = []
    files = shipped_scenarios(scenarios)
    with progress.bar(len(files), "references", "scenario") as done:
        for scenario in files:
            csv = Path(results) / f"{scenario.stem}.csv"
            run_file(scenario, csv, progress=False)
            written.append(csv)
            done.update()
    return written
