"""The HTML report opened in a real browser (headless Chromium): figures, animation, health."""

import re
from html.parser import HTMLParser

import numpy as np
import pytest
from PIL import Image

from cosim.cli import main
from cosim.report.gait import frame_count
from cosim.report.html import FPS

from .browser import render
from .test_figures import STANCE_FIGURES


class Elements(HTMLParser):
    """Every start tag with its attributes, and the text inside elements with a class or id."""

    def __init__(self, dom: str):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.texts: dict[str, list[str]] = {}
        self._open: list[str | None] = []
        self.feed(dom)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag not in ("img", "input", "br", "meta"):
            self._open.append(a.get("id") or a.get("class"))

    def handle_endtag(self, tag):
        if self._open and tag not in ("img", "input", "br", "meta"):
            self._open.pop()

    def handle_data(self, data):
        for key in self._open:
            if key:
                self.texts.setdefault(key, []).append(data)

    def all(self, tag: str, **attrs) -> list[dict]:
        return [a for t, a in self.tags if t == tag and all(a.get(k) == v for k, v in attrs.items())]

    def text(self, key: str) -> str:
        return "".join(self.texts.get(key, []))


def _report(csv, tmp_path):
    page = tmp_path / "report.html"
    assert main(["report", str(csv), "-o", str(page)]) == 0
    return page


def _visible_pixels(path, box=None) -> np.ndarray:
    image = Image.open(path).convert("RGB")
    return np.asarray(image.crop(box) if box else image).reshape(-1, 3).astype(int)


@pytest.mark.slow
def test_report_of_a_run_renders_figures_and_animation(stance_run, tmp_path):
    page = _report(stance_run, tmp_path)
    text = page.read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", text), "the report must not load anything"
    shown = render(page, tmp_path, size=(1200, 2600))  # down to the animation below the health section
    assert shown.console == [], shown.console  # no script error, no message
    dom = Elements(shown.dom)
    assert dom.all("body")[0].get("data-report") == "ready", dom.text("report-status")
    images = [a for a in dom.all("img") if a.get("src", "").startswith("data:image/svg+xml;base64,")]
    assert len(images) == len(STANCE_FIGURES) + 1  # + the signals no figure shows
    for name in STANCE_FIGURES:
        assert dom.all("figure", id=f"fig-{name}"), name
    frames = frame_count(0.0, 0.2, FPS)
    assert frames == 11
    assert len(dom.all("canvas", id="gait-canvas")) == 1
    assert dom.all("input", id="gait-slider")[0]["max"] == str(frames - 1)
    assert dom.text("gait-clock") == "t = 0.000 s"
    assert f"animation of {frames} frames" in dom.text("report-status")
    assert dom.all("button", id="gait-play")
    assert "short_push" in dom.text("scenario") and "Kp: 40.0" in dom.text("scenario")
    pixels = _visible_pixels(shown.screenshot)
    assert len(np.unique(pixels, axis=0)) > 50 and (pixels.sum(axis=1) < 600).mean() > 0.01  # not blank
    # the canvas drew the leg: the player's dark leg colour (tab:blue) is on screen
    assert (np.abs(pixels - [31, 119, 180]).sum(axis=1) < 30).sum() > 200


@pytest.mark.slow
def test_report_of_a_failed_run_shows_its_warnings(failed_run, tmp_path):
    shown = render(_report(failed_run, tmp_path), tmp_path, size=(1200, 900))
    assert shown.console == [], shown.console
    dom = Elements(shown.dom)
    assert dom.all("body")[0].get("data-report") == "ready", dom.text("report-status")
    warnings = dom.text("warnings")
    assert "leg below the ground: lowest_point_m -0.021 m (leg.ankle_z at t = 0.05 s), limit >= 0 m" in warnings
    assert "reason: drive saturated; time_s: 0.04" in warnings
    assert "run status: ended early: ComponentError: component 'drive_" in warnings
    assert "3 warnings" in dom.text("health-warnings-banner")
    assert "lowest point of any body" in dom.text("summary") and "12.5" in dom.text("health")
    failed_checks = re.findall(r'<tr class="bad"><th>([^<]*)</th>', shown.dom)
    assert failed_checks == ["lowest_point_m"]  # the failed check's row is highlighted, the passed one not
    # the warning banner is on the first screen, in its red
    red = np.abs(_visible_pixels(shown.screenshot, (0, 0, 1200, 900)) - [192, 36, 27]).sum(axis=1) < 20
    assert red.sum() > 2000
