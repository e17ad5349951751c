"""The gait as drawn: stick-figure geometry per animation frame, from a results CSV.

One source for the stick figure of the snapshots figure, `cosim animate` and the report's
player (which receives these coordinates and only draws them).

- Frames: one per 1/fps s of simulated time, t_k = t_0 + k / fps for k = 0 .. n - 1 with
  n = floor((t_end - t_0) fps) + 1 (t_0, t_end the first and last recorded times); frame k
  shows the last recorded row at or before t_k. `frame_count` is that n.
- Bodies: trunk (schematic, `TRUNK` m above the hip; the model keeps it upright), thigh
  (hip-knee), shank (knee-ankle) and foot, from the recorded joint positions
  ``leg.hip_x/z``, ``leg.<side>knee_x/z``, ``leg.<side>ankle_x/z``. The model's foot is flat:
  drawn from `HEEL` behind to `TOE` ahead of the ankle unless ``leg.<side>heel_x/z`` and
  ``toe_x/z`` are recorded.
- Muscles: straight lines between schematic attachment points (`ATTACHMENTS`) in front
  of or behind the bodies they span, coloured by force / the run's peak muscle force.
- Push: the external force on the hip (``leg.F_ext_x/z``), drawn as an arrow ending at
  the hip, `ARROW` m long at the run's peak force.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cosim.scenario.schema import MUSCLES

from .results import Results

TRUNK = 0.12  # m, drawn trunk length above the hip
HEEL, TOE = 0.025, 0.06  # m, schematic flat foot behind / ahead of the ankle
ARROW = 0.12  # m, push arrow length at peak force
OFFSET = 0.012  # m, muscle line offset from its body (biarticular: twice)
COLORMAP = "plasma_r"  # force 0 -> light yellow, peak -> dark purple

# muscle -> ((body, fraction from the proximal end, side), (body, fraction, side)); side +1
# = in front of the body (+x when it hangs down), -1 = behind; 2 = biarticular offset.
ATTACHMENTS = {
    "e1": (("trunk", 0.5, -1), ("thigh", 0.3, -1)),
    "f1": (("trunk", 0.5, 1), ("thigh", 0.3, 1)),
    "e2": (("thigh", 0.4, 1), ("shank", 0.15, 1)),
    "f2": (("thigh", 0.4, -1), ("shank", 0.15, -1)),
    "e3": (("trunk", 0.75, -2), ("shank", 0.2, -2)),
    "f3": (("trunk", 0.75, 2), ("shank", 0.2, 2)),
    "e4": (("shank", 0.55, -1), ("foot", 0.0, 0)),
    "f4": (("shank", 0.55, 1), ("foot", 0.5, 0)),
    "e5": (("thigh", 0.7, -2), ("foot", 0.0, 0)),
}


def frame_count(t0: float, t_end: float, fps: float) -> int:
    """Frames of an animation of the recorded times [t0, t_end] s at `fps` frames per
    simulated second: floor((t_end - t0) fps) + 1 (a 1e-9 slack absorbs rounding)."""
    return int(np.floor((t_end - t0) * fps + 1e-9)) + 1


def frame_rows(times: np.ndarray, fps: float) -> np.ndarray:
    """Row index shown by each frame: the last recorded time <= t0 + k / fps."""
    n = frame_count(float(times[0]), float(times[-1]), fps)
    wanted = times[0] + np.arange(n) / fps
    return np.clip(np.searchsorted(times, wanted + 1e-9, side="right") - 1, 0, len(times) - 1)


@dataclass
class Muscle:
    name: str  # 'e2' or 'left_e2'
    ends: np.ndarray  # (frames, 2 ends, 2 coordinates) m
    force: np.ndarray  # (frames,) N
    slack: np.ndarray  # (frames,) bool


@dataclass
class Gait:
    """Stick-figure coordinates (m) of the chosen frames."""

    time: np.ndarray  # (frames,) s
    legs: dict[str, np.ndarray]  # side label -> (frames, points, 2): trunk top, hip, knee, ankle, heel, toe
    muscles: list[Muscle] = field(default_factory=list)
    push: np.ndarray | None = None  # (frames, 2) N on the hip
    peak_force: float = 0.0  # N, over every muscle and the whole run

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """x_min, x_max, z_min, z_max over every frame (m), the ground and the arrows included."""
        points = np.concatenate([p.reshape(-1, 2) for p in self.legs.values()])
        x0, x1 = float(np.nanmin(points[:, 0])), float(np.nanmax(points[:, 0]))
        z1 = float(np.nanmax(points[:, 1]))
        margin = 0.05 + (ARROW if self.push is not None else 0.0)
        return x0 - margin, x1 + margin, min(-0.03, float(np.nanmin(points[:, 1])) - 0.02), z1 + 0.03


def _point(results: Results, side: str, name: str, rows) -> np.ndarray | None:
    column = "leg.hip" if name == "hip" else f"leg.{side}{name}"
    if not results.has(f"{column}_x", f"{column}_z"):
        return None
    return np.stack([results.get(f"{column}_x")[rows], results.get(f"{column}_z")[rows]], axis=1)


def _front(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unit normal of each segment a -> b pointing forward when the segment hangs down."""
    d = b - a
    n = np.stack([-d[:, 1], d[:, 0]], axis=1)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def read(results: Results, rows: np.ndarray | None = None) -> Gait | None:
    """The stick figure at the given rows (default: every row); None without joint positions."""
    rows = np.arange(len(results.table)) if rows is None else rows
    legs: dict[str, np.ndarray] = {}
    muscles: list[Muscle] = []
    hip = _point(results, "", "hip", rows)
    if hip is None:
        return None
    for side in results.sides:
        knee, ankle = _point(results, side, "knee", rows), _point(results, side, "ankle", rows)
        if knee is None or ankle is None:
            continue
        heel, toe = _point(results, side, "heel", rows), _point(results, side, "toe", rows)
        if heel is None or toe is None:
            heel, toe = ankle - [HEEL, 0.0], ankle + [TOE, 0.0]
        top = hip + [0.0, TRUNK]
        legs[side.rstrip("_") or "leg"] = np.stack([top, hip, knee, ankle, heel, toe], axis=1)
        bodies = {"trunk": (top, hip), "thigh": (hip, knee), "shank": (knee, ankle), "foot": (heel, toe)}
        for m in MUSCLES:
            column = f"muscle_{side}{m}.f"
            if column not in results.table:
                continue
            ends = []
            for body, fraction, where in ATTACHMENTS[m]:
                a, b = bodies[body]
                ends.append(a + fraction * (b - a) + where * OFFSET * _front(a, b))
            slack_column = f"muscle_{side}{m}.slack"
            slack = results.get(slack_column)[rows] > 0.5 if slack_column in results.table else np.zeros(len(rows), bool)
            muscles.append(Muscle(f"{side}{m}", np.stack(ends, axis=1), results.get(column)[rows], slack))
    if not legs:
        return None
    push = None
    if results.has("leg.F_ext_x", "leg.F_ext_z"):
        push = np.stack([results.get("leg.F_ext_x")[rows], results.get("leg.F_ext_z")[rows]], axis=1)
        if not np.any(push):
            push = None
    peak = max((float(np.nanmax(results.get(f"muscle_{m.name}.f"), initial=0.0)) for m in muscles), default=0.0)
    return Gait(results.time[rows], legs, muscles, push, max(peak, 1e-9))


def arrow_scale(gait: Gait) -> float:
    """m per N of the push arrows."""
    return ARROW / max(float(np.nanmax(np.abs(gait.push), initial=0.0)), 1e-9) if gait.push is not None else 0.0
