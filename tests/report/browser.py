"""Headless Chromium (Debian package `chromium`) rendering a local HTML file."""

import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--hide-scrollbars", "--virtual-time-budget=10000"]


@dataclass
class Rendered:
    dom: str  # the DOM after the page's scripts ran
    console: list[str]  # the page's console messages (errors included)
    screenshot: Path  # PNG of the top of the page


def chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        message = "chromium is not installed (apt-get install -y chromium; .ci/run installs it)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return found


def render(page: Path, folder: Path, size: tuple[int, int] = (1200, 1600)) -> Rendered:
    exe = chromium()
    url = page.resolve().as_uri()
    profile = ["--user-data-dir=" + str(folder / "profile")]
    dump = subprocess.run([exe, *FLAGS, *profile, "--enable-logging=stderr", "--v=0", "--dump-dom", url],
                          capture_output=True, text=True, timeout=120)
    assert dump.returncode == 0, dump.stderr[-2000:]
    console = [line for line in dump.stderr.splitlines() if ":CONSOLE" in line]
    shot = folder / "screenshot.png"
    subprocess.run([exe, *FLAGS, *profile, f"--window-size={size[0]},{size[1]}", f"--screenshot={shot}", url],
                   capture_output=True, text=True, timeout=120, check=True)
    return Rendered(dump.stdout, console, shot)
