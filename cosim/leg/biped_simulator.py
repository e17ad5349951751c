"""Forward simulation of the biped on compliant ground (`biped`, `contact`).

State (q, qd) (9 + 9). One `BipedSimulator.step(h, tau, F_ext)` advances a communication
step h (s) with the joint torques tau (N m) and the external hip force F_ext (N, world)
held, in `substeps` equal substeps of

- "implicit" (default): linearly implicit Euler on the stiff forces. The contact and
  end-stop forces f_s(q, qd) enter linearised at the substep's end,
  (M - dt D - dt^2 K) dv = dt (f - h + dt K qd), D = df_s/dqd, K = df_s/dq (through the
  points' Jacobians: D = sum J^T dF/dv J), then qd += dv, q += dt qd;
- "ros2": the second-order Rosenbrock method ROS2 (Verwer, Spee, Blom and Hundsdorfer,
  SIAM J. Sci. Comput. 20, 1999) with the same matrix, gamma = 1 + 1/sqrt(2): two stages;
- "rk4": classical Runge-Kutta on everything (explicit).
The default (implicit, `DEFAULT_SUBSTEPS`) is chosen from `benchmarks/bench_biped.py`
(README "The biped": the measurement).

After each step `observation` (layout `OBSERVATION`) holds what a researcher checks
first: ground reaction force and centre of pressure per foot, contact state per point,
the lowest point of any body, trunk pitch, energy, end-stop torques.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .biped import (
    COORDINATES, CONTACT_POINTS, FRAME_SIZE, GRAVITY, JOINTS, N_DOF, POINT_INDEX, POINTS, BipedParameters,
    _bias_forces, _energy, _frames, _mass_matrix, _point, _point_jacobian,
)
from .contact import _contact_force, _limit_torque, _stored_energy
from .jit import kernel
from .layout import Field, Layout

METHODS = ("implicit", "ros2", "rk4")
IMPLICIT, ROS2, RK4 = 0, 1, 2
DEFAULT_SUBSTEPS = 4
"""Substeps of the default method per step (README "The biped": the measurement)."""
HIP = POINT_INDEX["hip"]
N_POINTS = len(POINTS)
CONTACTS = tuple(POINTS[k] for k in CONTACT_POINTS)

OBSERVATION = Layout([
    Field("fx", "N", labels=("L", "R"), description="ground reaction force on the foot, forward"),
    Field("fz", "N", labels=("L", "R"), description="ground reaction force on the foot, up"),
    Field("cop", "m", labels=("L", "R"), description="centre of pressure x (world); nan without load"),
    Field("friction_demand", "1", labels=("L", "R"), description="|fx| / fz; nan without load"),
    Field("contact", "1", labels=CONTACTS, description="1 if the point is below the ground"),
    Field("penetration", "m", labels=CONTACTS, description="depth below the ground (0 above)"),
    Field("point_fx", "N", labels=CONTACTS),
    Field("point_fz", "N", labels=CONTACTS),
    Field("lowest_z", "m", description="height of the lowest named point of any body"),
    Field("lowest_point", "1", description="index of that point in biped.POINTS"),
    Field("pitch", "rad"),
    Field("energy", "J", description="kinetic + gravitational + elastic (contact, end stops)"),
    Field("limit_torque", "N m", labels=JOINTS, description="end-stop torque, 0 within the range"),
])
"""Layout of `BipedSimulator.observation`."""
O_FX, O_FZ, O_COP, O_DEMAND = (OBSERVATION.offset(n) for n in ("fx", "fz", "cop", "friction_demand"))
O_CONTACT, O_PENETRATION = OBSERVATION.offset("contact"), OBSERVATION.offset("penetration")
O_POINT_FX, O_POINT_FZ = OBSERVATION.offset("point_fx"), OBSERVATION.offset("point_fz")
O_LOWEST_Z, O_LOWEST_POINT = OBSERVATION.offset("lowest_z"), OBSERVATION.offset("lowest_point")
O_PITCH, O_ENERGY, O_LIMIT = OBSERVATION.offset("pitch"), OBSERVATION.offset("energy"), OBSERVATION.offset("limit_torque")


class BipedSimulator:
    """The biped from state (q0, qd0) (`biped.COORDINATES`; qd0 = 0 by default) at t = 0."""

    def __init__(self, params: BipedParameters, q0, qd0=None, substeps: int = DEFAULT_SUBSTEPS,
                 method: str = "implicit") -> None:
        if method not in METHODS:
            raise ValueError(f"BipedSimulator: method must be one of {METHODS}, got {method!r}")
        if substeps < 1:
            raise ValueError(f"BipedSimulator: substeps must be >= 1, got {substeps}")
        self.params, self.substeps, self.method = params, int(substeps), method
        self.y = np.zeros(2 * N_DOF)
        self.y[:N_DOF] = _vector(q0, "q0")
        if qd0 is not None:
            self.y[N_DOF:] = _vector(qd0, "qd0")
        self.time = 0.0
        self._work = np.zeros(WORKSPACE.size)
        self._pivot = np.zeros(N_DOF, dtype=np.int64)
        self.observation = np.zeros(OBSERVATION.size)
        """The last observation (layout `OBSERVATION`), updated by `step`."""
        self.observe()

    @property
    def q(self) -> np.ndarray:
        """Generalised coordinates (view into the state)."""
        return self.y[:N_DOF]

    @property
    def qd(self) -> np.ndarray:
        """Generalised velocities (view into the state)."""
        return self.y[N_DOF:]

    def step(self, h: float, tau, external_force=(0.0, 0.0)) -> np.ndarray:
        """Advance by h (s) under joint torques tau (6, N m, `biped.JOINTS`) and the hip force
        (N, world), both held; returns `observation`."""
        _step(self.params.packed, self.y, np.ascontiguousarray(tau, dtype=float), float(external_force[0]),
              float(external_force[1]), float(h), self.substeps, METHODS.index(self.method), self._work,
              self._pivot, self.observation)
        self.time += h
        return self.observation

    def derivative(self, y, tau, external_force=(0.0, 0.0)) -> np.ndarray:
        """dy/dt = (qd, qdd) (18) at the state y (layout of `y`) under joint torques tau (6,
        N m) and the hip force (N, world): the continuous dynamics that `step` integrates,
        contact and end stops included (for integrating the plant within a larger ODE). The
        simulator's own state is left as it is."""
        out = np.empty(2 * N_DOF)
        _derivative(self.params.packed, np.ascontiguousarray(y, dtype=float), np.ascontiguousarray(tau, dtype=float),
                    float(external_force[0]), float(external_force[1]), self._work, self._pivot, out)
        return out

    def observe(self) -> np.ndarray:
        """Recompute `observation` at the current state and return it."""
        _observe_state(self.params.packed, self.y, self._work, self._pivot, self.observation)
        return self.observation

    def observed(self) -> dict[str, float | np.ndarray]:
        """The observation by field name."""
        return OBSERVATION.unpack(self.observation)

    def limits_hit(self) -> tuple[str, ...]:
        """The joints now pressing into an end stop."""
        torque = self.observation[OBSERVATION.slice("limit_torque")]
        return tuple(name for name, t in zip(JOINTS, torque) if t != 0.0)


def _vector(x, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape != (N_DOF,):
        raise ValueError(f"BipedSimulator: {name} must have the {N_DOF} entries {COORDINATES}, got shape {x.shape}")
    return x


class _Workspace(NamedTuple):
    """Views of one float buffer (`WORKSPACE` layout) and the pivots that the kernels reuse
    from step to step: body frames and motion subspaces, body accelerations, M, h, applied
    force f and its derivatives D, K, the implicit matrix A, a point Jacobian J and four
    state-sized stages k. Built inside the kernels (`_views`): passing one array into a
    kernel costs far less than passing a tuple of twelve."""

    frame: np.ndarray
    s: np.ndarray
    acc: np.ndarray
    M: np.ndarray
    D: np.ndarray
    K: np.ndarray
    A: np.ndarray
    bias: np.ndarray
    f: np.ndarray
    J: np.ndarray
    k: np.ndarray
    pivot: np.ndarray


_SHAPES = {"frame": (N_DOF, FRAME_SIZE), "s": (N_DOF, 3), "acc": (N_DOF, 3), "M": (N_DOF, N_DOF), "D": (N_DOF, N_DOF),
           "K": (N_DOF, N_DOF), "A": (N_DOF, N_DOF), "bias": (N_DOF,), "f": (N_DOF,), "J": (2, N_DOF),
           "k": (4, 2 * N_DOF)}
WORKSPACE = Layout([Field(name, "mixed", size=int(np.prod(shape))) for name, shape in _SHAPES.items()])
"""Layout of the simulator's float scratch buffer."""
W_FRAME, W_S, W_ACC, W_M, W_D, W_K, W_A, W_BIAS, W_F, W_J, W_STAGES = (WORKSPACE.offset(n) for n in _SHAPES)
SQUARE = N_DOF * N_DOF


# -- kernels ---------------------------------------------------------------------------------


@kernel
def _views(work: np.ndarray, pivot: np.ndarray) -> _Workspace:
    """The workspace's arrays as views of `work` (layout WORKSPACE)."""
    n, sq = N_DOF, SQUARE
    return _Workspace(work[W_FRAME:W_FRAME + FRAME_SIZE * n].reshape((n, FRAME_SIZE)),
                      work[W_S:W_S + 3 * n].reshape((n, 3)),
                      work[W_ACC:W_ACC + 3 * n].reshape((n, 3)), work[W_M:W_M + sq].reshape((n, n)),
                      work[W_D:W_D + sq].reshape((n, n)), work[W_K:W_K + sq].reshape((n, n)),
                      work[W_A:W_A + sq].reshape((n, n)), work[W_BIAS:W_BIAS + n], work[W_F:W_F + n],
                      work[W_J:W_J + 2 * n].reshape((2, n)), work[W_STAGES:W_STAGES + 8 * n].reshape((4, 2 * n)),
                      pivot)


@kernel
def _lu(A: np.ndarray, pivot: np.ndarray) -> None:
    """LU factorisation of A in place (Gaussian elimination, partial pivoting; row swaps
    in `pivot`)."""
    n = A.shape[0]
    for c in range(n):
        r = c
        for i in range(c + 1, n):
            if abs(A[i, c]) > abs(A[r, c]):
                r = i
        pivot[c] = r
        if r != c:
            for j in range(n):
                A[c, j], A[r, j] = A[r, j], A[c, j]
        inv = 1.0 / A[c, c]
        for i in range(c + 1, n):
            A[i, c] *= inv
            m = A[i, c]
            if m != 0.0:
                for j in range(c + 1, n):
                    A[i, j] -= m * A[c, j]


@kernel
def _lu_solve(A: np.ndarray, pivot: np.ndarray, b: np.ndarray) -> None:
    """Solves A x = b in place (x into b) with A factorised by `_lu`."""
    n = b.shape[0]
    for c in range(n):
        r = pivot[c]
        if r != c:
            b[c], b[r] = b[r], b[c]
        for i in range(c + 1, n):
            b[i] -= A[i, c] * b[c]
    for c in range(n - 1, -1, -1):
        acc = b[c]
        for j in range(c + 1, n):
            acc -= A[c, j] * b[j]
        b[c] = acc / A[c, c]


@kernel
def _applied(p: np.ndarray, frame: np.ndarray, s: np.ndarray, q: np.ndarray, qd: np.ndarray, tau: np.ndarray,
             fx: float, fz: float, J: np.ndarray, f: np.ndarray, D: np.ndarray, K: np.ndarray, linearise: bool) -> None:
    """Generalised applied force f = S^T (tau + end stops) + J_hip^T F_ext + sum J_c^T F_c
    (frames at q) and, if `linearise`, D = df/dqd, K = df/dq of the contact and end-stop
    parts (the points' Jacobians taken as constant)."""
    f[:3] = 0.0
    for j in range(6):
        t, dq, dqd = _limit_torque(p, j, q[3 + j], qd[3 + j])
        f[3 + j] = tau[j] + t
    if linearise:
        D[:, :] = 0.0
        K[:, :] = 0.0
        for j in range(6):
            t, dq, dqd = _limit_torque(p, j, q[3 + j], qd[3 + j])
            K[3 + j, 3 + j] = dq
            D[3 + j, 3 + j] = dqd
    if fx != 0.0 or fz != 0.0:
        _point_jacobian(p, frame, s, HIP, J)
        for i in range(N_DOF):
            f[i] += J[0, i] * fx + J[1, i] * fz
    for point in CONTACT_POINTS:
        z = _point(p, frame, point)[1]
        if z >= 0.0:
            continue
        _point_jacobian(p, frame, s, point, J)
        vx, vz = 0.0, 0.0
        for i in range(N_DOF):
            vx += J[0, i] * qd[i]
            vz += J[1, i] * qd[i]
        gx, gz, dx_z, dx_vx, dx_vz, dz_z, dz_vz = _contact_force(p, z, vx, vz)
        if gz == 0.0:
            continue
        for i in range(N_DOF):
            f[i] += J[0, i] * gx + J[1, i] * gz
        if linearise:
            for i in range(N_DOF):
                # rows of dF/dv J and dF/dp J (dF/dx = 0: the ground is uniform)
                dv0 = dx_vx * J[0, i] + dx_vz * J[1, i]
                dv1 = dz_vz * J[1, i]
                dp0 = dx_z * J[1, i]
                dp1 = dz_z * J[1, i]
                for r in range(N_DOF):
                    D[r, i] += J[0, r] * dv0 + J[1, r] * dv1
                    K[r, i] += J[0, r] * dp0 + J[1, r] * dp1


@kernel
def _evaluate(p, q, qd, tau, fx, fz, w, linearise) -> None:
    """Fills the workspace at (q, qd): frames, M, h, applied force f and (if `linearise`)
    its stiff derivatives D, K."""
    _frames(p, q, w.frame, w.s)
    _mass_matrix(p, w.frame, w.s, w.M)
    _bias_forces(p, w.frame, w.s, qd, p[GRAVITY], w.acc, w.bias)
    _applied(p, w.frame, w.s, q, qd, tau, fx, fz, w.J, w.f, w.D, w.K, linearise)


@kernel
def _acceleration(p, y, tau, fx, fz, w, out) -> None:
    """dy/dt = (qd, qdd) into out (explicit forward dynamics)."""
    _evaluate(p, y[:N_DOF], y[N_DOF:], tau, fx, fz, w, False)
    for i in range(N_DOF):
        out[i] = y[N_DOF + i]
        out[N_DOF + i] = w.f[i] - w.bias[i]
    _lu(w.M, w.pivot)
    _lu_solve(w.M, w.pivot, out[N_DOF:])


@kernel
def _implicit_matrix(w, gdt) -> None:
    """A = M - gdt D - gdt^2 K, LU-factorised into w.A (M kept)."""
    for r in range(N_DOF):
        for c in range(N_DOF):
            w.A[r, c] = w.M[r, c] - gdt * w.D[r, c] - gdt * gdt * w.K[r, c]
    _lu(w.A, w.pivot)


@kernel
def _implicit_stage(w, gdt, rq, m_rv, k) -> None:
    """Solves (I - gdt J) k = r for the stage k = (k_q, k_v) (18) of a linearly implicit
    method, J = [[0, I], [M^-1 K, M^-1 D]], given r_q and M r_v:
    A k_v = M r_v + gdt K r_q, k_q = r_q + gdt k_v."""
    kv = k[N_DOF:]
    for r in range(N_DOF):
        acc = 0.0
        for c in range(N_DOF):
            acc += w.K[r, c] * rq[c]
        kv[r] = m_rv[r] + gdt * acc
    _lu_solve(w.A, w.pivot, kv)
    for i in range(N_DOF):
        k[i] = rq[i] + gdt * kv[i]


GAMMA = 1.0 + 1.0 / math.sqrt(2.0)
"""ROS2's gamma (Verwer et al. 1999): L-stable, second order for any Jacobian."""


@kernel
def _step(p, y, tau, fx, fz, h, substeps, method, work, pivot, observation) -> None:
    """Advances the state y = (q, qd) in place by h (s) in `substeps` substeps of `method`
    and fills `observation` at the new state."""
    w = _views(work, pivot)
    _advance(p, y, tau, fx, fz, h, substeps, method, w)
    _observe(p, y, w, observation)


@kernel
def _advance(p, y, tau, fx, fz, h, substeps, method, w) -> None:
    """Advances the state y = (q, qd) in place by h (s) in `substeps` substeps of `method`."""
    dt = h / substeps
    n = 2 * N_DOF
    k1, k2, k3, k4 = w.k[0], w.k[1], w.k[2], w.k[3]
    for _ in range(substeps):
        q, qd = y[:N_DOF], y[N_DOF:]
        if method == IMPLICIT:  # linearly implicit Euler: one stage with gamma = 1
            _evaluate(p, q, qd, tau, fx, fz, w, True)
            _implicit_matrix(w, dt)
            for i in range(N_DOF):
                w.f[i] -= w.bias[i]
            _implicit_stage(w, dt, qd, w.f, k1)
            for i in range(N_DOF):
                qd[i] += dt * k1[N_DOF + i]
                q[i] += dt * qd[i]
        elif method == ROS2:
            _evaluate(p, q, qd, tau, fx, fz, w, True)
            _implicit_matrix(w, GAMMA * dt)
            for i in range(N_DOF):
                w.f[i] -= w.bias[i]
            _implicit_stage(w, GAMMA * dt, qd, w.f, k1)
            M1 = w.M.copy()
            for i in range(n):
                k3[i] = y[i] + dt * k1[i]
            _acceleration(p, k3, tau, fx, fz, w, k4)  # F(y + dt k1)
            for i in range(n):
                k4[i] -= 2.0 * k1[i]
            m_rv = np.empty(N_DOF)
            for r in range(N_DOF):
                acc = 0.0
                for c in range(N_DOF):
                    acc += M1[r, c] * k4[N_DOF + c]
                m_rv[r] = acc
            _implicit_stage(w, GAMMA * dt, k4[:N_DOF], m_rv, k2)
            for i in range(n):
                y[i] += dt * (1.5 * k1[i] + 0.5 * k2[i])
        else:
            y0 = y.copy()
            _acceleration(p, y0, tau, fx, fz, w, k1)
            _acceleration(p, y0 + 0.5 * dt * k1, tau, fx, fz, w, k2)
            _acceleration(p, y0 + 0.5 * dt * k2, tau, fx, fz, w, k3)
            _acceleration(p, y0 + dt * k3, tau, fx, fz, w, k4)
            for i in range(n):
                y[i] = y0[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@kernel
def _derivative(p, y, tau, fx, fz, work, pivot, out) -> None:
    """`_acceleration` with the workspace given as its buffer (the entry point from Python)."""
    _acceleration(p, y, tau, fx, fz, _views(work, pivot), out)


@kernel
def _observe_state(p, y, work, pivot, out) -> None:
    """`_observe` with the workspace given as its buffer (the entry point from Python)."""
    _observe(p, y, _views(work, pivot), out)


@kernel
def _observe(p, y, w, out) -> None:
    """Fills `BipedSimulator.observation` (layout OBSERVATION) at state y."""
    q, qd = y[:N_DOF], y[N_DOF:]
    frame, s, J = w.frame, w.s, w.J
    _frames(p, q, frame, s)
    for leg in range(2):
        out[O_FX + leg], out[O_FZ + leg] = 0.0, 0.0
        moment = 0.0
        for c in range(2):
            m = 2 * leg + c
            point = CONTACT_POINTS[m]
            x, z = _point(p, frame, point)
            _point_jacobian(p, frame, s, point, J)
            vx, vz = 0.0, 0.0
            for i in range(N_DOF):
                vx += J[0, i] * qd[i]
                vz += J[1, i] * qd[i]
            gx, gz = _contact_force(p, z, vx, vz)[:2]
            out[O_CONTACT + m] = 1.0 if z < 0.0 else 0.0
            out[O_PENETRATION + m] = max(-z, 0.0)
            out[O_POINT_FX + m], out[O_POINT_FZ + m] = gx, gz
            out[O_FX + leg] += gx
            out[O_FZ + leg] += gz
            moment += x * gz
        fzl = out[O_FZ + leg]
        out[O_COP + leg] = moment / fzl if fzl > 0.0 else math.nan
        out[O_DEMAND + leg] = abs(out[O_FX + leg]) / fzl if fzl > 0.0 else math.nan
    lowest, which = math.inf, 0
    for point in range(N_POINTS):
        z = _point(p, frame, point)[1]
        if z < lowest:
            lowest, which = z, point
    out[O_LOWEST_Z], out[O_LOWEST_POINT] = lowest, which
    out[O_PITCH] = q[2]
    kinetic, potential = _energy(p, frame, s, qd)
    out[O_ENERGY] = kinetic + potential + _stored_energy(p, frame, q)
    for j in range(6):
        out[O_LIMIT + j] = _limit_torque(p, j, q[3 + j], qd[3 + j])[0]
