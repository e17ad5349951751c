"""`cosim animate`: the gait as a GIF (Pillow) or MP4 (ffmpeg from the imageio-ffmpeg wheel).

Frames follow `gait.frame_rows`: one per 1/fps s of simulated time, so a run of T s gives
floor(T fps) + 1 frames played at fps frames per second (real time); progress counts the
frames written.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim import figure_style as style
from cosim import progress

from . import gait as gait_geometry
from .results import Results, ResultsError, read

WRITERS = {".gif": "pillow", ".mp4": "ffmpeg"}
DEFAULT_FPS = 25.0


class AnimationError(ResultsError):
    pass


def colours(n: int = 32) -> list[str]:
    """`n` hex colours of the muscle force colour map, from no force to the run's peak."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_hex

    cmap = plt.get_cmap(gait_geometry.COLORMAP)
    return [to_hex(cmap(0.12 + 0.88 * k / (n - 1))) for k in range(n)]


def _colour(palette: list[str], force: float, peak: float, slack: bool) -> str:
    """The palette's colour of a muscle force (N) against the run's peak; grey when slack or unknown."""
    if slack or not np.isfinite(force):
        return "0.6"
    return palette[min(len(palette) - 1, int(len(palette) * max(force, 0.0) / peak))]


def _writer(path: Path, fps: float):
    from matplotlib import animation, rcParams

    kind = WRITERS.get(path.suffix.lower())
    if kind is None:
        raise AnimationError(f"{path}: the animation is written as .gif or .mp4, not '{path.suffix}'")
    if kind == "pillow":
        return animation.PillowWriter(fps=fps)
    import imageio_ffmpeg

    rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])


def write(csv: str | Path, output: str | Path, fps: float = DEFAULT_FPS, dpi: int = 100) -> tuple[Path, int]:
    """Write the animation of the run in `csv` to `output` (.gif or .mp4); return the path and
    the number of frames."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import LineCollection
    from matplotlib.colors import ListedColormap, Normalize

    if not fps > 0:
        raise AnimationError(f"--fps must be positive, got {fps:g}")
    output = Path(output)
    writer = _writer(output, fps)
    r: Results = read(csv)
    rows = gait_geometry.frame_rows(r.time, fps)
    g = gait_geometry.read(r, rows)
    if g is None:
        raise AnimationError(f"{r.csv}: no joint positions to animate (needs leg.hip_x/z, leg.knee_x/z, "
                             f"leg.ankle_x/z, or leg.left_/right_ ones)")
    frame_times = r.time[0] + np.arange(len(rows)) / fps
    palette = colours()
    x0, x1, z0, z1 = g.bounds
    with style.applied():
        # an even pixel size (h264 needs it): width 6.4 in, height from the scene's aspect
        width = 6.4
        height = max(2.4, min(6.0, width * (z1 - z0) / (x1 - x0) + 0.5))
        height = round(height * dpi / 2) * 2 / dpi
        fig, ax = plt.subplots(figsize=(width, height), layout="constrained")
        ax.set_xlim(x0, x1)
        ax.set_ylim(z0, z1)
        ax.set_aspect("equal", adjustable="box")
        ax.axhspan(z0, 0, color="0.85", zorder=0)
        ax.axhline(0, color="k", lw=1)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
        legs = {label: ax.plot([], [], "-o", color=style.SERIES[n], ms=3, lw=2.2, zorder=3, label=f"{label}")[0]
                for n, label in enumerate(g.legs)}
        feet = {label: ax.plot([], [], "-", color=style.SERIES[n], lw=2.2, zorder=3)[0]
                for n, label in enumerate(g.legs)}
        muscles = LineCollection([], linewidths=2.0, zorder=4)
        ax.add_collection(muscles)
        push = ax.annotate("", xy=(0, 0), xytext=(0, 0), arrowprops={"arrowstyle": "-|>", "color": "tab:red", "lw": 2})
        clock = ax.text(0.01, 0.97, "", transform=ax.transAxes, va="top", fontsize=9)
        scale = gait_geometry.arrow_scale(g)
        if len(g.legs) > 1:
            ax.legend(loc="upper right", fontsize=7)
        fig.colorbar(ScalarMappable(Normalize(0, g.peak_force), ListedColormap(palette)), ax=ax, shrink=0.6,
                     label="muscle force [N] (grey dashed: slack)")

        def show(k: int):
            for label, points in g.legs.items():
                legs[label].set_data(points[k, :4, 0], points[k, :4, 1])
                feet[label].set_data(points[k, 4:, 0], points[k, 4:, 1])
            muscles.set_segments([m.ends[k] for m in g.muscles])
            muscles.set_color([_colour(palette, m.force[k], g.peak_force, m.slack[k]) for m in g.muscles])
            muscles.set_linestyle([(0, (2, 2)) if m.slack[k] else "solid" for m in g.muscles])
            hip = g.legs[next(iter(g.legs))][k, 1]
            if g.push is not None and np.any(g.push[k]):
                push.set_position(tuple(hip - scale * g.push[k]))
                push.xy = tuple(hip)
                push.set_visible(True)
            else:
                push.set_visible(False)
            clock.set_text(f"{r.name}   t = {frame_times[k]:.3f} s"
                           + (f"   push {np.hypot(*g.push[k]):.0f} N" if g.push is not None and np.any(g.push[k]) else ""))
            return []

        animation = FuncAnimation(fig, show, frames=len(rows), blit=False)
        output.parent.mkdir(parents=True, exist_ok=True)
        with progress.bar(len(rows), "animate", "frame") as bar:
            animation.save(output, writer=writer, dpi=dpi, progress_callback=lambda i, n: bar.update())
        plt.close(fig)
    return output, len(rows)
