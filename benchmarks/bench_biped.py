"""Benchmark: how to integrate the biped's stiff ground contact at the 1 ms step, and what
`BipedSimulator.step` costs.

Three contact cases, the joints held by a PD law on the torques (recomputed every 1 ms step
and held, as a controller does): a drop from 5 cm, a landing from 2 cm while moving forward
at 0.5 m/s (friction stops the slide), and standing under a forward hip push of 0.1 mu m g
(the foot sticks, creeping by the friction regularisation). Each is run with the linearly
implicit Euler ("implicit") and classical Runge-Kutta ("rk4") at several substep counts and
compared with RK4 at 200 substeps (5 us): largest hip position error over the run, largest
error of the total vertical ground force (N), whether the run stayed bounded, and the wall
time per 1 ms step. Then the cost of one step of the default simulator while standing and in
flight. Run by hand: `python benchmarks/bench_biped.py` (about a minute).
"""

from __future__ import annotations

import time

import numpy as np

from cosim.leg.biped import BipedParameters, standing_pose
from cosim.leg.biped_simulator import DEFAULT_SUBSTEPS, OBSERVATION, BipedSimulator

H = 1e-3  # communication step (s)
KP, KD = 300.0, 2.0  # joint hold (N m/rad, N m s/rad); KD h / I_foot ~ 1.3 < 2 keeps the held PD stable
P = BipedParameters()
Q_HOLD = standing_pose(P, knee=0.2)
FZ = OBSERVATION.slice("fz")
WEIGHT = P.total_mass * P.leg.gravity


def case(name: str) -> tuple[np.ndarray, np.ndarray, tuple[float, float], float]:
    """(q0, qd0, hip force (N), duration (s)) of a named case."""
    q0, qd0 = Q_HOLD.copy(), np.zeros(9)
    if name == "drop 5 cm":
        q0[1] += 0.05
        return q0, qd0, (0.0, 0.0), 1.5
    if name == "sliding landing":
        q0[1] += 0.02
        qd0[0] = 0.5
        return q0, qd0, (0.0, 0.0), 0.5
    return q0, qd0, (0.1 * P.contact.friction * WEIGHT, 0.0), 1.0  # standing push


def run(name: str, method: str, substeps: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Hip path (n x 2, m), total vertical ground force (n, N), wall time per step (s)."""
    q0, qd0, force, duration = case(name)
    sim = BipedSimulator(P, q0, qd0, substeps=substeps, method=method)
    n = round(duration / H)
    hip, fz = np.empty((n, 2)), np.empty(n)
    start = time.perf_counter()
    for k in range(n):
        tau = KP * (Q_HOLD[3:] - sim.q[3:]) - KD * sim.qd[3:]
        obs = sim.step(H, tau, force)
        hip[k] = sim.q[:2]
        fz[k] = obs[FZ].sum()
    return hip, fz, (time.perf_counter() - start) / n


def convergence() -> None:
    configurations = [("implicit", n) for n in (1, 2, 4, 8, 16)] + [("rk4", n) for n in (1, 2, 5, 10, 20)]
    for name in ("drop 5 cm", "sliding landing", "standing push"):
        ref_hip, ref_fz, _ = run(name, "rk4", 200)
        print(f"\n{name}: reference RK4 x 200, peak vertical force {ref_fz.max():.1f} N, "
              f"final {ref_fz[-1]:.2f} N (weight {WEIGHT:.2f} N), hip moved {1e3 * (ref_hip[-1, 0] - ref_hip[0, 0]):.2f} mm")
        print(f"{'method':>9} {'substeps':>8} {'hip error (mm)':>15} {'force error (N)':>16} {'us/step':>8}")
        for method, substeps in configurations:
            hip, fz, cost = run(name, method, substeps)
            bounded = np.isfinite(hip).all() and np.abs(hip).max() < 10
            if not bounded:
                print(f"{method:>9} {substeps:>8} {'unstable':>15}")
                continue
            print(f"{method:>9} {substeps:>8} {1e3 * np.abs(hip - ref_hip).max():15.4f} "
                  f"{np.abs(fz - ref_fz).max():16.3f} {1e6 * cost:8.1f}")


def cost() -> None:
    print(f"\nBipedSimulator.step at h = 1 ms, default (implicit, {DEFAULT_SUBSTEPS} substeps):")
    for label, lift in (("standing (4 contacts)", 0.0), ("in flight (no contact)", 0.5)):
        q0 = Q_HOLD.copy()
        q0[1] += lift
        sim = BipedSimulator(P, q0)
        tau = np.zeros(6)
        sim.step(H, tau)  # compiled
        n = 5000 if lift == 0.0 else 300  # the flight lands after 0.32 s
        start = time.perf_counter()
        for _ in range(n):
            sim.step(H, tau)
        print(f"  {label}: {1e6 * (time.perf_counter() - start) / n:.1f} us per step")


if __name__ == "__main__":
    convergence()
    cost()
