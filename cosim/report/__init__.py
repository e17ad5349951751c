"""What users look at: publication figures, generic signal plots, the gait animation and a
self-contained HTML report, all from a results CSV of `cosim run` and its sidecar.

- `results`: the CSV and sidecar, and the names found in its columns.
- `figures`: the paper's figures 5-10 and the run's own, with captions carrying its values.
- `signals`: any columns against time (`cosim plot --signals`).
- `gait`: stick-figure geometry per frame (snapshots, animation, the report's player).
- `animation`: `cosim animate` (GIF via Pillow, MP4 via imageio-ffmpeg's ffmpeg).
- `html`: `cosim report`, one HTML file that opens offline.

They are drawn and saved in `cosim.figure_style`, the style of every cosim figure.
"""

from __future__ import annotations

from pathlib import Path

from cosim import figure_style as style
from cosim import progress

from . import figures, signals
from .results import ResultsError, read


def default_folder(csv: Path) -> Path:
    return csv.with_name(csv.stem + "_plots")


def write_figures(csv: str | Path, folder: str | Path | None = None, formats=("png",), dpi: int = style.DEFAULT_DPI,
                  signal_names: list[str] | None = None, show_progress: bool = True) -> list[Path]:
    """Write the figures of a results CSV into `folder` (default <stem>_plots/) in every
    format, and `captions.md` listing each figure's caption; return the figure files.
    `signal_names`: one generic figure of these columns instead of the paper figures.
    Progress (`cosim.progress`) counts the kinds of figure (`figures.FIGURES`) drawn.
    A CSV from which no figure can be drawn is a ResultsError naming what is missing."""
    csv = Path(csv)
    r = read(csv)
    if signal_names:
        signals.check(r, signal_names)
    out = Path(folder) if folder is not None else default_folder(csv)
    out.mkdir(parents=True, exist_ok=True)
    kinds = 1 if signal_names else len(figures.FIGURES)
    with progress.bar(kinds, "plot", "figure kind", enabled=None if show_progress else False) as bar:
        def draw():
            if signal_names:
                yield signals.draw(r, signal_names)
                bar.update()
            else:
                yield from figures.draw_all(r, done=bar.update)

        written = style.write(draw, out, formats, dpi, f"Figures of {csv.name}")
    if not written:
        if not any(out.iterdir()):
            out.rmdir()
        raise ResultsError(f"{csv}: not a leg run, no figure to draw (needs leg.* columns such as leg.hip_x, "
                           f"leg.tau_knee, muscle_<m>.f); plot its columns with --signals "
                           f"{','.join(list(r.table.columns)[1:4])}")
    if r.note:
        (out / "NOTE.txt").write_text(r.note + "\n", encoding="utf-8")
    return written
