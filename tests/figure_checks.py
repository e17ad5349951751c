"""Checks of written figures, shared by the tests of every command that writes them: the
files are well-formed PNG, PDF (one page) and SVG, and a drawn figure is readable (no panel
lost its time tick labels, no text overlaps another)."""

import itertools
import re
import xml.etree.ElementTree as ElementTree

from PIL import Image

from cosim import figure_style


def check_png(path):
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(path) as image:
        image.verify()


def check_pdf(path):
    data = path.read_bytes()
    assert data.startswith(b"%PDF-") and data.rstrip().endswith(b"%%EOF")
    assert len(re.findall(rb"/Type\s*/Page\b", data)) == 1


def check_svg(path):
    root = ElementTree.parse(path).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert root.findall(".//{http://www.w3.org/2000/svg}path")


def check_formats(folder, names):
    """Every figure `names` is in `folder` as PNG, PDF and SVG, and only those; captions.md lists each."""
    for name in names:
        check_png(folder / f"{name}.png")
        check_pdf(folder / f"{name}.pdf")
        check_svg(folder / f"{name}.svg")
    for fmt in figure_style.FORMATS:
        assert sorted(p.stem for p in folder.glob(f"*.{fmt}")) == sorted(names)
    captions = (folder / "captions.md").read_text()
    assert all(f"- `{name}`: " in captions for name in names)


def drawn_texts(fig):
    """(text, window extent) of every non-empty text matplotlib draws: titles, axis labels,
    tick labels inside the view, legends, texts and annotations in the axes, figure texts
    (the caption)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    texts = list(fig.texts) + [t for legend in fig.legends for t in legend.get_texts()]
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        texts += [ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label, *ax.texts]
        for axis in (ax.xaxis, ax.yaxis):
            low, high = sorted(axis.get_view_interval())
            span = high - low
            for tick in axis.get_major_ticks():
                if low - 1e-9 * span <= tick.get_loc() <= high + 1e-9 * span:
                    texts += [tick.label1, tick.label2]
        if ax.get_legend() is not None:
            texts += ax.get_legend().get_texts()
    return [(t, t.get_window_extent(renderer)) for t in texts if t.get_visible() and t.get_text().strip()]


def check_readable(d):
    """The figure of `d` (a `figure_style.Drawn`) as it is saved, its caption under it: every
    time axis keeps at least two tick labels, and no two texts overlap."""
    figure_style.add_caption(d.fig, d.caption)
    for ax in d.fig.axes:
        if ax.get_visible() and ax.get_xlabel() == "time [s]":
            labels = [t for t in ax.get_xticklabels() if t.get_visible() and t.get_text()]
            assert len(labels) >= 2, f"{d.name}: a panel lost its x tick labels"
    boxes = drawn_texts(d.fig)
    for (t1, b1), (t2, b2) in itertools.combinations(boxes, 2):
        assert not b1.overlaps(b2), f"{d.name}: '{t1.get_text()}' overlaps '{t2.get_text()}'"
