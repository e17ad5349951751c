"""The one figure style of cosim: sizes, fonts, line roles and how figures are saved.

Every figure (the run's paper figures and generic signal plots, the animation's frames, the
report's embedded SVGs, the capacity, stiffness, convergence and comparison figures) is drawn
inside `applied()` and laid out by matplotlib's constrained layout, so labels never overlap
and every panel keeps its own tick labels; `write` saves figures with their captions in every
format and lists the captions in ``captions.md``. Widths follow a two-column paper: `WIDTH` =
7.0 in (178 mm) for a full-width figure. This module imports nothing of cosim, so that every
package may use it.
"""

from __future__ import annotations

import contextlib
import io
import textwrap
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

FORMATS = ("png", "pdf", "svg")
DEFAULT_DPI = 200
WIDTH = 7.0  # in, a full-width figure
PANEL_HEIGHT = 1.9  # in, one row of panels
CAPTION_SIZE = 7.5  # pt

RC = {
    "font.size": 8,
    "axes.titlesize": 8.5,
    "axes.labelsize": 8,
    "xtick.labelsize": 7.5,
    "ytick.labelsize": 7.5,
    "legend.fontsize": 7,
    "legend.frameon": False,
    "lines.linewidth": 1.1,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "figure.constrained_layout.use": True,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.04,
    "pdf.fonttype": 42,  # TrueType in PDF: text stays text
    "svg.fonttype": "none",
    "svg.hashsalt": "cosim",  # stable ids: the same figure gives the same SVG
}

# Line roles: what a line means decides how it looks, in every figure.
REFERENCE = {"color": "0.15", "ls": "--", "lw": 0.9}  # what was asked (plan, reference)
ACTUAL = {"color": "tab:blue", "lw": 1.2}  # what happened
SECOND = {"color": "tab:orange", "lw": 1.0}
THIRD = {"color": "tab:green", "lw": 0.9}
EVENT = {"color": "0.45", "lw": 0.8, "ls": ":"}  # push on/off
SLACK = {"color": "tab:red", "alpha": 0.12, "lw": 0}
SERIES = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive")


@dataclass
class Drawn:
    """A drawn figure: its file stem, the open matplotlib Figure and its caption."""

    name: str
    fig: object
    caption: str


@contextlib.contextmanager
def applied():
    """Draw and save figures in cosim's style."""
    with matplotlib.rc_context(RC):
        yield


def panels(rows: int, cols: int = 1, height: float = PANEL_HEIGHT, width: float = WIDTH, sharex: bool = True):
    """A figure of rows x cols panels (axes array of that shape). Shared time axes keep
    their tick labels on every panel."""
    fig, axes = plt.subplots(rows, cols, figsize=(width, max(2.2, height * rows)), sharex=sharex, squeeze=False)
    for ax in axes.ravel():
        ax.tick_params(labelbottom=True)
    return fig, axes


def mark_events(ax, times) -> None:
    """Dotted vertical lines at the push on/off times (s)."""
    for t in times:
        ax.axvline(t, **EVENT)


def add_caption(fig, caption: str) -> None:
    """The caption under the figure, wrapped to its width (saved with the figure)."""
    if not caption:
        return
    chars = int(fig.get_figwidth() * 72 / (0.5 * CAPTION_SIZE))
    fig.text(0.0, 0.0, textwrap.fill(caption, chars), ha="left", va="top", fontsize=CAPTION_SIZE,
             transform=fig.transFigure)


def save(fig, stem: Path, formats=("png",), dpi: int = DEFAULT_DPI) -> list[Path]:
    """Write `stem`.<format> for each format; close the figure."""
    paths = []
    for fmt in formats:
        path = stem.with_name(f"{stem.name}.{fmt}")
        fig.savefig(path, format=fmt, dpi=dpi)
        paths.append(path)
    plt.close(fig)
    return paths


def svg_bytes(fig) -> bytes:
    """The figure as SVG (for embedding), figure closed."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="svg")
    plt.close(fig)
    return buffer.getvalue()


def write(draw: Callable[[], Iterable[Drawn]], folder: Path, formats=("png",), dpi: int = DEFAULT_DPI,
          title: str = "", done: Callable[[], None] | None = None) -> list[Path]:
    """Draw the figures (``draw()``, called in the style) and save each with its caption under
    it as ``folder``/<name>.<format> for every format; list every caption in
    ``folder``/captions.md under the heading ``title``; ``done()`` after each saved figure.
    Returns the figure files."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written, captions = [], []
    with applied():
        for d in draw():
            add_caption(d.fig, d.caption)
            written += save(d.fig, folder / d.name, formats, dpi)
            captions.append(f"- `{d.name}`: {d.caption}")
            if done is not None:
                done()
    if captions:
        (folder / "captions.md").write_text(f"# {title}\n\n" + "\n".join(captions) + "\n", encoding="utf-8")
    return written
