"""End-point force polytopes of a planar leg (the paper's fig. 3).

With muscle forces f_i in [lo_i, hi_i] the joint torques are tau = M_c f (M_c: the chain's
two rows of the moment-arm matrix, eqs. 1, 3, 4). In static equilibrium the force F the
leg exerts on its environment at its end point (hip of a stance leg, ankle of a swing leg)
satisfies J^T F = tau - b, with J the chain's Jacobian (eq. 6) and b = g(q) + C(q, qd) qd
the gravity and velocity torques (eqs. 9-10; optional, 0 by default). This is the paper's
eq. (12) read from the other side: an external force F_ext on the end point needs
tau = -J^T F_ext, and F = -F_ext. So

    F = J^-T (M_c f - b),   f in the box [lo, hi],

a zonotope: centre J^-T (M_c (lo + hi)/2 - b), one generator J^-T M_c[:, i] (hi_i - lo_i)/2
per muscle. In the plane its vertices are exact: sort the generator directions by angle and
walk around (2 m vertices for m distinct directions; antagonists of one pair are parallel
and merge into one direction).

Figures of a polytope P (forces in N):
- minimum force F_min: the largest force the leg can exert in every direction, the radius
  of the largest circle about the origin (zero end-point force) inside P = min over
  directions u of max {t : t u in P} = the distance from the origin to P's nearest edge
  line. It is negative (minus the distance to P) when the origin lies outside P: the leg
  cannot then even hold its posture against b.
- maximum force F_max: the largest force it can exert in any direction, max |vertex|.
- isotropy F_min / F_max (1 for a circle centred at the origin).
- area (N^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PARALLEL = 1e-12
"""Two generators whose unit directions have a cross product below this are parallel."""


@dataclass(frozen=True)
class Polygon:
    """A convex polygon of end-point forces (N): vertices counter-clockwise, shape (n, 2)."""

    vertices: np.ndarray

    @property
    def area(self) -> float:
        """Area (N^2), shoelace formula."""
        x, z = self.vertices[:, 0], self.vertices[:, 1]
        return 0.5 * float(np.sum(x * np.roll(z, -1) - np.roll(x, -1) * z))

    def edge_distances(self) -> np.ndarray:
        """Signed distance (N) from the origin to each edge line, > 0 inside."""
        a, b = self.vertices, np.roll(self.vertices, -1, axis=0)
        edge = b - a
        # inward normal of a counter-clockwise edge is its left normal (-ez, ex)
        normal = np.column_stack([-edge[:, 1], edge[:, 0]]) / np.linalg.norm(edge, axis=1)[:, None]
        return -np.einsum("ij,ij->i", normal, a)

    @property
    def min_force(self) -> float:
        """Largest force (N) available in every direction (see module docstring); < 0 when
        the origin lies outside the polygon (minus its distance to the polygon)."""
        inside = float(np.min(self.edge_distances()))
        if inside >= 0:
            return inside
        return -float(min(_segment_distance(a, b) for a, b in zip(self.vertices, np.roll(self.vertices, -1, axis=0))))

    @property
    def max_force(self) -> float:
        """Largest force (N) in any direction: the farthest vertex from the origin."""
        return float(np.max(np.linalg.norm(self.vertices, axis=1)))

    @property
    def isotropy(self) -> float:
        """min_force / max_force (1)."""
        return self.min_force / self.max_force

    def support(self, direction: np.ndarray) -> float:
        """max over the polygon of direction . F (N) for a unit direction."""
        return float(np.max(self.vertices @ np.asarray(direction, dtype=float)))


def _segment_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Distance from the origin to the segment a-b."""
    d = b - a
    t = min(max(-float(a @ d) / float(d @ d), 0.0), 1.0)
    return float(np.linalg.norm(a + t * d))


def zonotope(A: np.ndarray, lo: np.ndarray, hi: np.ndarray, shift: np.ndarray | None = None) -> Polygon:
    """Exact vertices of {A x + shift : lo <= x <= hi} for a 2 x n matrix A (a planar
    zonotope): centre A (lo + hi) / 2 + shift, generators A[:, i] (hi_i - lo_i) / 2, the
    parallel ones merged, zero ones dropped. Raises ValueError if A has rank < 2."""
    A = np.asarray(A, dtype=float)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if np.any(hi < lo):
        raise ValueError("every upper bound must be >= its lower bound")
    centre = A @ (lo + hi) / 2 + (0.0 if shift is None else np.asarray(shift, dtype=float))
    directions: list[np.ndarray] = []
    for g in (A * (hi - lo) / 2).T:
        norm = math.hypot(g[0], g[1])
        if norm <= 1e-300:
            continue
        if g[1] < 0 or (g[1] == 0 and g[0] < 0):
            g = -g  # orient into the upper half plane: angle in [0, pi)
        for k, h in enumerate(directions):
            if abs(h[0] * g[1] - h[1] * g[0]) <= PARALLEL * norm * math.hypot(h[0], h[1]):
                directions[k] = h + g
                break
        else:
            directions.append(g)
    if len(directions) < 2:
        raise ValueError("the generators span less than the plane (singular posture or too few actuators)")
    directions.sort(key=lambda g: math.atan2(g[1], g[0]))
    G = np.array(directions)
    # Counter-clockwise the edges are 2 g_1, ..., 2 g_m, -2 g_1, ..., -2 g_m (increasing
    # angle), starting from the vertex with every generator at its minimum.
    steps = np.vstack([2 * G, -2 * G])
    vertices = centre - G.sum(axis=0) + np.vstack([np.zeros(2), np.cumsum(steps, axis=0)[:-1]])
    return Polygon(vertices)
