"""RADAU5's transformation of the Radau IIA stage system (cosim.toolchain.symbolic, runtime/radau_linear.c).

- The constants: T^-1 A T is RADAU5's block diagonal form for the Radau IIA Butcher table built
  here from its definition (collocation at the roots of d^2/dt^2 [t^2 (t - 1)^3]), to rounding;
  the eigenvalues are A's; T is the one Hairer & Wanner's RADAU5 publishes (up to the scale of
  its first column).
- The C solve: one real and one complex m x m factorisation give the same solution of the
  (3m) x (3m) stage iteration matrix as a dense solve (numpy), with F_zr columns (random
  matrices), on sparse ones that need row exchanges, and on the MotorDrive's own stiff Jacobian.
- The LU skips the zeros outside the envelope of its factors: on sparse matrices it gives bit for
  bit the result of a plain dense elimination with partial pivoting (written here in Python).
- End to end: a DAE with an implicit algebraic (the F_zr path of the FMU) against its closed-form
  solution, and no complex division or multiplication from libgcc (__divdc3, __muldc3) in the
  built binary.
"""

import ctypes
import math
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from numpy.polynomial import Polynomial

from cosim.toolchain import codegen, frontend, symbolic
from cosim.toolchain.builder import RUNTIME, build_fmu, c_compiler
from tests.toolchain.stepping import simulate

ROOT = Path(__file__).resolve().parents[2]
T = np.array(symbolic.RADAU_T)
T_INVERSE = np.array(symbolic.RADAU_T_INVERSE)
BLOCKS = np.array([[symbolic.RADAU_GAMMA0, 0.0, 0.0],
                   [0.0, symbolic.RADAU_ALPHA, symbolic.RADAU_BETA],
                   [0.0, -symbolic.RADAU_BETA, symbolic.RADAU_ALPHA]])
# RADAU5's T (radau5.f, T11 .. T31, T32 = 1, T33 = 0)
RADAU5_T = np.array([[9.1232394870892942792e-02, -0.14125529502095420843, -3.0029194105147424492e-02],
                     [0.24171793270710701896, 0.20412935229379993199, 0.38294211275726193779],
                     [0.96604818261509293619, 1.0, 0.0]])


def collocation_matrix() -> np.ndarray:
    """Radau IIA's A from its definition: nodes c the roots of d^2/dt^2 [t^2 (t - 1)^3],
    A_ij = integral from 0 to c_i of the Lagrange polynomial of node j."""
    nodes = np.sort((Polynomial([0, 0, 1]) * Polynomial([-1, 1]) ** 3).deriv(2).roots().real)
    a = np.empty((3, 3))
    for j in range(3):
        lagrange = Polynomial([1.0])
        for k in range(3):
            if k != j:
                lagrange *= Polynomial([-nodes[k], 1]) / (nodes[j] - nodes[k])
        a[:, j] = lagrange.integ()(nodes)
    return a


def test_the_transformation_block_diagonalises_the_butcher_table():
    a = collocation_matrix()
    assert np.max(np.abs(np.array(symbolic.RADAU_A) - a)) <= 1e-15
    assert np.max(np.abs(T @ BLOCKS @ T_INVERSE - a)) <= 1e-15  # measured 6e-16
    assert np.max(np.abs(T_INVERSE @ a @ T - BLOCKS)) <= 1e-15
    assert np.max(np.abs(T @ T_INVERSE - np.eye(3))) <= 1e-15
    eigenvalues = sorted(np.linalg.eigvals(a), key=lambda z: (z.imag, z.real))
    expected = [complex(symbolic.RADAU_ALPHA, -symbolic.RADAU_BETA), complex(symbolic.RADAU_ALPHA, symbolic.RADAU_BETA),
                symbolic.RADAU_GAMMA0]
    assert np.max(np.abs(np.array(eigenvalues) - np.array(sorted(expected, key=lambda z: (z.imag, z.real))))) <= 1e-15


def test_the_transformation_is_radau5s():
    assert np.max(np.abs(T[:, 0] - RADAU5_T[:, 0] / RADAU5_T[2, 0])) <= 1e-15
    assert np.max(np.abs(T[:, 1:] - RADAU5_T[:, 1:])) <= 1e-15


class Transform(ctypes.Structure):
    _fields_ = [("t", ctypes.POINTER(ctypes.c_double)), ("t_inverse", ctypes.POINTER(ctypes.c_double)),
                ("gamma0", ctypes.c_double), ("alpha", ctypes.c_double), ("beta", ctypes.c_double)]


@pytest.fixture(scope="module")
def radau_linear(tmp_path_factory):
    """runtime/radau_linear.c compiled on its own, and the transform it is called with."""
    library = tmp_path_factory.mktemp("radau_linear") / "radau_linear.so"
    subprocess.run([c_compiler(), "-std=c99", "-O2", "-fPIC", "-shared", str(RUNTIME / "radau_linear.c"), "-o",
                    str(library), "-lm"], check=True)
    lib = ctypes.CDLL(str(library))
    doubles, transform_pointer, c_int = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(Transform), ctypes.c_int
    lib.radau_factorise.argtypes = [transform_pointer, doubles, doubles, c_int, c_int, ctypes.c_double, doubles, doubles]
    lib.radau_factorise.restype = c_int
    lib.radau_solve.argtypes = [transform_pointer, c_int, c_int] + [doubles] * 5
    lib.radau_solve.restype = None
    lib.lu_factor.argtypes = [doubles, c_int]
    lib.lu_factor.restype = c_int
    lib.lu_solve.argtypes = [doubles, c_int, doubles]
    lib.lu_solve.restype = None
    t, t_inverse = (np.ascontiguousarray(m.ravel()) for m in (T, T_INVERSE))
    transform = Transform(t.ctypes.data_as(doubles), t_inverse.ctypes.data_as(doubles), symbolic.RADAU_GAMMA0,
                          symbolic.RADAU_ALPHA, symbolic.RADAU_BETA)
    return lib, transform, (t, t_inverse)  # the arrays stay alive with the transform


def newton_step(radau_linear, dfv: np.ndarray, dfx: np.ndarray, h: float, g: np.ndarray) -> np.ndarray:
    """radau_solve's dW = -M^-1 G after radau_factorise."""
    lib, transform, _ = radau_linear
    m, nx = dfx.shape
    pointer = lambda array: array.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731
    dfv, dfx = np.asfortranarray(dfv), np.asfortranarray(dfx)
    real, complex_ = np.zeros(m * m + 3 * m), np.zeros(2 * m * m + 3 * m)  # LU_SIZE, COMPLEX_LU_SIZE
    assert lib.radau_factorise(ctypes.byref(transform), pointer(dfv), pointer(dfx), m, nx, h, pointer(real),
                               pointer(complex_)) == 0
    g, step, work = np.array(g, dtype=float), np.zeros(3 * m), np.zeros(3 * m)
    lib.radau_solve(ctypes.byref(transform), m, nx, pointer(real), pointer(complex_), pointer(g), pointer(step),
                    pointer(work))
    return step


def dense_iteration_matrix(dfv: np.ndarray, dfx: np.ndarray, h: float) -> np.ndarray:
    """[I (x) F_xdot + h A (x) F_x, I (x) F_zr] in the unknowns' layout [K_1..K_3, Zr_1..Zr_3]."""
    m, nx = dfx.shape
    a, nzr = collocation_matrix(), m - nx
    matrix = np.zeros((3 * m, 3 * m))
    for i in range(3):
        for j in range(3):
            matrix[i * m:(i + 1) * m, j * nx:(j + 1) * nx] = (i == j) * dfv[:, :nx] + h * a[i, j] * dfx
        matrix[i * m:(i + 1) * m, 3 * nx + i * nzr:3 * nx + (i + 1) * nzr] = dfv[:, nx:]
    return matrix


def assert_same_solution(radau_linear, dfv, dfx, h):
    """The Newton step -M^-1 G: its backward error (a few eps for a stable solve; measured <= 4e-16)
    and its difference to the dense solve (measured <= 5e-15 of the largest entry)."""
    rng = np.random.default_rng(7)
    matrix = dense_iteration_matrix(dfv, dfx, h)
    for _ in range(5):
        g = rng.standard_normal(matrix.shape[0])
        x = newton_step(radau_linear, dfv, dfx, h, g)
        dense = np.linalg.solve(matrix, -g)
        backward = np.max(np.abs(matrix @ x + g)) / (np.max(np.abs(matrix)) * np.max(np.abs(x)) + np.max(np.abs(g)))
        assert backward <= 1e-15, backward
        assert np.max(np.abs(x - dense)) <= 1e-13 * np.max(np.abs(dense))


@pytest.mark.parametrize("h", [1e-5, 1e-3, 0.1])
def test_the_transformed_solve_is_the_dense_solve_with_implicit_algebraics(radau_linear, h):
    rng = np.random.default_rng(1)
    m, nx = 5, 3  # two implicit algebraics: the F_zr columns
    dfv = np.eye(m) + 0.3 * rng.standard_normal((m, m))
    dfx = 100.0 * rng.standard_normal((m, nx))
    assert_same_solution(radau_linear, dfv, dfx, h)


@pytest.mark.parametrize("h", [1e-6, 1e-4, 1e-3])
def test_the_transformed_solve_is_the_dense_solve_on_the_drives_jacobian(radau_linear, h):
    """MotorDrive's dF/d[xdot] and dF/dx at its start values (the iteration matrix's condition
    number ~ 1e8)."""
    numerics = symbolic.discretize(frontend.load(ROOT / "modelica" / "MotorDrive.mo"))
    layout = codegen.variable_layout(numerics)
    start = {role: [e.start for e in layout if e.role == role] for role in ("state", "input", "parameter")}
    _, dfv, dfx = numerics.algebraic(np.zeros(len(numerics.states) + len(numerics.implicit)), start["state"],
                                     start["input"], start["parameter"], 0.0)
    assert_same_solution(radau_linear, np.array(dfv), np.array(dfx), h)


def sparse_matrix(rng, n: int) -> np.ndarray:
    """A random n x n matrix with about 70 % exact zeros, a nonzero diagonal and some rows scaled up,
    so that partial pivoting exchanges rows (the shape of a model's iteration matrix: each residual
    depends on a few unknowns)."""
    a = rng.standard_normal((n, n)) * (rng.random((n, n)) < 0.3) + np.diag(0.1 + rng.random(n))
    return a * np.where(rng.random(n) < 0.3, 50.0, 1.0)[:, None]


def dense_elimination(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Gaussian elimination with partial pivoting on every entry (no zero skipped), in the order of
    radau_linear.c: multipliers l_ik = a_ik / a_kk, a_ij -= l_ik a_kj, then b_i -= l_ij x_j for j
    ascending and x_j = b_j / u_jj, b_i -= u_ij x_j for j descending."""
    a, b, n = [list(map(float, row)) for row in a], list(map(float, b)), len(b)
    for k in range(n):
        p = max(range(k, n), key=lambda i: (abs(a[i][k]), -i))
        a[k], a[p], b[k], b[p] = a[p], a[k], b[p], b[k]
        for i in range(k + 1, n):
            a[i][k] /= a[k][k]
            for j in range(k + 1, n):
                a[i][j] -= a[i][k] * a[k][j]
    for j in range(n):
        for i in range(j + 1, n):
            b[i] -= a[i][j] * b[j]
    for j in reversed(range(n)):
        b[j] /= a[j][j]
        for i in range(j):
            b[i] -= a[i][j] * b[j]
    return np.array(b)


@pytest.mark.parametrize("n", [1, 2, 5, 8, 12])
def test_the_sparse_lu_is_the_dense_elimination_bit_for_bit(radau_linear, n):
    lib = radau_linear[0]
    pointer = lambda array: array.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731
    rng = np.random.default_rng(n)
    exchanged = 0
    for _ in range(20):
        a, b = sparse_matrix(rng, n), rng.standard_normal(n)
        lu = np.zeros(n * n + 3 * n)  # LU_SIZE(n)
        lu[:n * n] = a.ravel(order="F")
        assert lib.lu_factor(pointer(lu), n) == 0
        exchanged += int(np.any(lu[n * n:n * n + n] != np.arange(n)))
        x = b.copy()
        lib.lu_solve(pointer(lu), n, pointer(x))
        assert np.array_equal(x, dense_elimination(a, b))
        assert np.max(np.abs(a @ x - b)) <= 1e-12 * (np.max(np.abs(a)) * np.max(np.abs(x)) + np.max(np.abs(b)))
    assert n == 1 or exchanged > 0  # the pivoting was exercised


def test_a_singular_matrix_is_refused_and_a_nan_reaches_the_solution(radau_linear):
    """Skipping zeros neither hides a zero pivot nor stops a NaN entry (a model evaluation that
    failed) from reaching the Newton step, where the runtime sees it."""
    lib = radau_linear[0]
    pointer = lambda array: array.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731

    def factorised(a):
        lu = np.zeros(a.size + 3 * len(a))
        lu[:a.size] = a.ravel(order="F")
        return lu if lib.lu_factor(pointer(lu), len(a)) == 0 else None

    for singular in ([[1.0, 2.0], [2.0, 4.0]], [[0.0, 1.0], [0.0, 1.0]], [[1.0, 0.0, 0.0], [0.0, 0.0, 3.0], [0.0, 0.0, 1.0]]):
        assert factorised(np.array(singular)) is None
    lu = factorised(np.array([[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [np.nan, 0.0, 1.0]]))
    x = np.ones(3)
    lib.lu_solve(pointer(lu), 3, pointer(x))
    assert np.isnan(x[2]) and np.all(np.isfinite(x[:2]))


@pytest.mark.parametrize("h", [1e-5, 1e-3, 0.1])
def test_the_transformed_solve_is_the_dense_solve_on_sparse_matrices(radau_linear, h):
    rng = np.random.default_rng(3)
    for m, nx in ((6, 6), (7, 4)):
        dfv = sparse_matrix(rng, m)
        dfx = 100.0 * rng.standard_normal((m, nx)) * (rng.random((m, nx)) < 0.3)
        assert_same_solution(radau_linear, dfv, dfx, h)


IMPLICIT = """model Implicit
  Real x(start = 1, fixed = true);
  Real y(start = 0, fixed = true);
  output Real z(start = 2) "Implicit: z + z^3 = 2 x + 8 x^3, i.e. z = 2 x";
equation
  der(x) = y;
  der(y) = -z;
  z + z ^ 3 = 2 * x + 8 * x ^ 3;
end Implicit;
"""


def test_a_dae_with_an_implicit_algebraic_follows_its_closed_form(tmp_path):
    """x'' = -2 x through the implicit z: x = cos(sqrt(2) t), z = 2 x."""
    (tmp_path / "Implicit.mo").write_text(IMPLICIT)
    fmu = build_fmu(tmp_path / "Implicit.mo", tmp_path / "out")
    rows = simulate(fmu, ["x", "z"], 1e-2, 200, start={"solver.rtol": 1e-9, "solver.atol": 1e-9})
    t, x, z = rows[:, 0], rows[:, 1], rows[:, 2]
    exact = np.cos(math.sqrt(2.0) * t)
    # within solver.rtol (measured 6e-12 and 3e-10: z solves its equation to Newton's tolerance)
    assert np.max(np.abs(x - exact)) <= 1e-9
    assert np.max(np.abs(z - 2 * exact)) <= 1e-9


def test_no_complex_arithmetic_from_libgcc_in_the_binary(fmu_dir, tmp_path):
    """The complex block is written out in real arithmetic: the binary imports neither __divdc3
    nor __muldc3 (C99 complex division and multiplication with their NaN/Inf recovery)."""
    with zipfile.ZipFile(fmu_dir / "MotorDrive.fmu") as archive:
        archive.extractall(tmp_path)
    binary = next(tmp_path.glob("binaries/*/MotorDrive.*"))
    symbols = subprocess.run(["nm", "-D", "--undefined-only", str(binary)], check=True, capture_output=True, text=True).stdout
    assert "fmax" in symbols  # nm read the imports
    assert "__divdc3" not in symbols and "__muldc3" not in symbols
