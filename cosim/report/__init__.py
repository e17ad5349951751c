"""What users look at: publication figures, generic signal plots, the gait animation and a
self-contained HTML report, all from a results CSV of `cosim run` and its sidecar.

- `style`: the one figure style (sizes, fonts, line roles, saving as PNG/PDF/SVG).
- `results`: the CSV and sidecar, and the names found in its columns.
- `figures`: the paper's figures 5-10 and the run's own, with captions carrying its values.
- `signals`: any columns against time (`cosim plot --signals`).
- `gait`: stick-figure geometry per frame (snapshots, animation, the report's player).
- `animation`: `cosim animate` (GIF via Pillow, MP4 via imageio-ffmpeg's ffmpeg).
- `html`: `cosim report`, one HTML file that opens offline.
"""

from __future__ import annotations

from pathlib import Path

from . import figures, signals, style
from .results import ResultsError, read


def default_folder(csv: Path) -> Path:
    return csv.with_name(csv.stem + "_plots")


def write_figures(csv: str | Path, folder: str | Path | None = None, formats=("png",), dpi: int = style.DEFAULT_DPI,
                  signal_names: list[str] | None = None) -> list[Path]:
    """Write the figures of a results CSV into `folder` (default <stem>_plots/) in every
    format, and `captions.md` listing each figure's caption; return the figure files.
    `signal_names`: one generic figure of these columns instead of the paper figures.
    A CSV from which no figure can be drawn is a ResultsError naming what is missing."""
    csv = Path(csv)
    r = read(csv)
    if signal_names:
        signals.check(r, signal_names)
    out = Path(folder) if folder is not None else default_folder(csv)
    out.mkdir(parents=True, exist_ok=True)
    written, captions = [], []
    with style.applied():
        drawn = iter([signals.draw(r, signal_names)]) if signal_names else figures.draw_all(r)
        for d in drawn:
            if signal_names:
                style.add_caption(d.fig, d.caption)
            files = style.save(d.fig, out / d.name, formats, dpi)
            written += files
            captions.append(f"- `{d.name}`: {d.caption}")
    if not written:
        if not any(out.iterdir()):
            out.rmdir()
        raise ResultsError(f"{csv}: not a leg run, no figure to draw (needs leg.* columns such as leg.hip_x, "
                           f"leg.tau_knee, muscle_<m>.f); plot its columns with --signals "
                           f"{','.join(list(r.table.columns)[1:4])}")
    (out / "captions.md").write_text(f"# Figures of {csv.name}\n\n" + "\n".join(captions) + "\n", encoding="utf-8")
    if r.note:
        (out / "NOTE.txt").write_text(r.note + "\n", encoding="utf-8")
    return written
