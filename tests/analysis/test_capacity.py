"""Force polytopes against pycapacity, closed-form areas and a linear program."""

import numpy as np
import pytest
from pycapacity import human, robot
from pycapacity.algorithms import hspace_to_vertex, hyper_plane_shift_method
from scipy.optimize import linprog

from cosim.analysis.capacity import capacity, force_map, muscle_polygon
from cosim.analysis.leg import Muscles, Posture, StaticLeg
from cosim.leg import MUSCLES, LegParameters, Phase

PAPER = Posture(np.array([-0.2454649278744674, 0.238472213327776, 1.577789041341588]))
"""The stance leg's first posture (results/stance.csv at t = 0)."""
STANCE = ("e2", "f2", "e4", "f4", "e5")
LEG = StaticLeg(LegParameters())


def random_posture(rng, phase):
    knee = rng.uniform(0.2, 1.5)
    other = rng.uniform(0.5, 2.0) if phase is Phase.STANCE else rng.uniform(-0.8, 0.8)
    q = np.array([np.pi / 2 - knee - other, knee, other]) if phase is Phase.STANCE else \
        np.array([other, knee, np.pi / 2 - knee - other])
    return Posture(q, phase)


def same_vertices(ours, theirs, tol=1e-9):
    """Every vertex of one set has a partner in the other within tol (N), and back."""
    scale = max(1.0, np.abs(theirs).max())
    d = np.linalg.norm(ours[:, None, :] - theirs[None, :, :], axis=2)
    return d.min(axis=1).max() <= tol * scale and d.min(axis=0).max() <= tol * scale


@pytest.mark.parametrize("phase", [Phase.STANCE, Phase.SWING])
def test_muscle_vertices_equal_pycapacity_at_random_postures(phase):
    rng = np.random.default_rng(13)
    for _ in range(20):
        posture = random_posture(rng, phase)
        muscles = Muscles(MUSCLES, force_max=rng.uniform(200, 2000),
                          pretension=tuple(rng.uniform(0, 100, 4)))
        A = force_map(LEG, posture) @ LEG.torque_arms(phase, muscles.names)
        H, d = hyper_plane_shift_method(A, muscles.lower, muscles.upper)
        exact, _ = hspace_to_vertex(H, d)
        ours = muscle_polygon(LEG, posture, muscles).vertices
        assert same_vertices(ours, exact.T)
        # pycapacity's musculoskeletal force polytope (J^T F = N f) finds the same hull
        hull = human.force_polytope(LEG.jacobian(posture), LEG.torque_arms(phase, muscles.names),
                                    muscles.lower, muscles.upper, 1e-10).vertices
        assert same_vertices(ours, hull.T)


def test_conventional_vertices_equal_pycapacity_and_shift_by_gravity():
    rng = np.random.default_rng(3)
    muscles = Muscles(STANCE, 1000.0)
    for _ in range(20):
        posture = random_posture(rng, Phase.STANCE)
        result = capacity(LEG, posture, muscles, gravity=True)
        limits = result.torque_limits
        bias = LEG.bias(posture)
        theirs = robot.force_polytope(LEG.jacobian(posture), limits, -limits, t_bias=bias).vertices
        assert same_vertices(result.polygons["conventional"].vertices, theirs.T)


def test_paper_posture_hexagon_and_parallelograms_with_closed_form_areas():
    F, r = 2000.0, LEG.params.r
    result = capacity(LEG, PAPER, Muscles(STANCE, F))
    p = result.polygons
    assert [len(p[a].vertices) for a in ("muscles", "monoarticular", "conventional")] == [6, 4, 4]
    det = abs(np.linalg.det(LEG.jacobian(PAPER)))
    # torque-space zonotope of knee pair, ankle pair and e5: half generators (Fr, 0), (0, Fr),
    # (Fr/2, Fr/2): area 4 sum |det| = 8 (F r)^2; the map J^-T scales areas by 1/|det J|
    assert p["muscles"].area == pytest.approx(8 * (F * r) ** 2 / det, rel=1e-12)
    assert p["monoarticular"].area == pytest.approx(4 * (F * r) ** 2 / det, rel=1e-12)
    T = 5 * F * r / 2  # budget "motors": five drives of peak torque F r over two joints
    assert result.torque_limits == pytest.approx([T, T])
    assert p["conventional"].area == pytest.approx((2 * T) ** 2 / det, rel=1e-12)


def test_muscle_leg_smaller_than_conventional_under_both_budgets_larger_than_monoarticular():
    """What the README states: at equal actuator budget the pull-only muscles lose (half of
    them pull the wrong way for any force); the biarticular e5 adds to the monoarticular
    muscles' polygon (area doubles) but not to its weakest direction at this posture."""
    muscles = Muscles(STANCE, 2000.0)
    for budget, ratio in (("motors", 8 / 25), ("joints", 8 / 16)):
        p = capacity(LEG, PAPER, muscles, budget=budget).polygons
        assert p["muscles"].area / p["conventional"].area == pytest.approx(ratio, rel=1e-12)
        assert p["muscles"].min_force < p["conventional"].min_force
    p = capacity(LEG, PAPER, muscles).polygons
    assert p["muscles"].area == pytest.approx(2 * p["monoarticular"].area, rel=1e-12)
    assert p["muscles"].max_force > p["monoarticular"].max_force
    assert p["muscles"].min_force == pytest.approx(p["monoarticular"].min_force, rel=1e-9)


def radial_force(A, lo, hi, shift, u):
    """max t with t u = A f + shift, lo <= f <= hi (a linear program over (f, t))."""
    n = A.shape[1]
    res = linprog(np.r_[np.zeros(n), -1.0], A_eq=np.column_stack([A, -u]), b_eq=-shift,
                  bounds=[*zip(lo, hi), (None, None)], method="highs")
    return res.x[-1] if res.status == 0 else -np.inf


def test_minimum_and_maximum_force_equal_linear_programs_over_directions():
    rng = np.random.default_rng(5)
    for gravity in (False, True):
        posture = random_posture(rng, Phase.STANCE)
        muscles = Muscles(STANCE, 300.0, (0, 20, 0, 20))
        polygon = capacity(LEG, posture, muscles, gravity=gravity).polygons["muscles"]
        A = force_map(LEG, posture) @ LEG.torque_arms(Phase.STANCE, muscles.names)
        shift = -force_map(LEG, posture) @ LEG.bias(posture) if gravity else np.zeros(2)
        # the radial function is smallest (F_min) along an edge normal and largest at a vertex
        edges = np.roll(polygon.vertices, -1, axis=0) - polygon.vertices
        normals = np.column_stack([edges[:, 1], -edges[:, 0]])
        directions = np.vstack([normals, polygon.vertices, rng.normal(size=(200, 2))])
        radial = [radial_force(A, muscles.lower, muscles.upper, shift, u / np.linalg.norm(u)) for u in directions]
        assert min(radial) == pytest.approx(polygon.min_force, rel=1e-7)
        assert max(radial) == pytest.approx(polygon.max_force, rel=1e-7)


@pytest.mark.parametrize("knee", [0.3, 0.8, 1.5])
def test_swing_leg_with_the_biarticular_pair_is_more_isotropic_than_conventional(knee):
    """The paper's fig. 3 set (pairs 1, 2 and the biarticular pair 3): torque-space areas
    12 (F r)^2 against (2 tau_max)^2, tau_max = 2 F r (joints) or 3 F r (motors); under equal
    joint strength the minimum force is the same and the muscle leg's isotropy is higher."""
    posture = Posture(np.array([-knee / 2, knee, np.pi / 2 + knee / 2 - knee]), Phase.SWING)
    muscles = Muscles(("e1", "f1", "e2", "f2", "e3", "f3"), 2000.0)
    for budget, ratio in (("motors", 12 / 36), ("joints", 12 / 16)):
        p = capacity(LEG, posture, muscles, budget=budget).polygons
        assert len(p["muscles"].vertices) == 6
        assert p["muscles"].area / p["conventional"].area == pytest.approx(ratio, rel=1e-12)
        assert p["muscles"].isotropy > p["conventional"].isotropy
    p = capacity(LEG, posture, muscles, budget="joints").polygons
    assert p["muscles"].min_force == pytest.approx(p["conventional"].min_force, rel=1e-9)
    assert p["muscles"].min_force == pytest.approx(2 * p["monoarticular"].min_force, rel=1e-9)
