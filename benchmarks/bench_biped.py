"""Benchmark: how to integrate the biped's stiff ground contact at the 1 ms step, and what
`BipedSimulator.step` costs.

Three contact cases, the joints held by a PD law on the torques (recomputed every 1 ms step
and held, as a controller does): a drop from 5 cm, a landing from 2 cm while moving forward
at 0.5 m/s (friction stops the slide), and standing under a forward hip push of 0.1 mu m g
(the foot sticks, creeping by the friction regularisation). Each is run with the linearly
implicit Euler ("implicit"), the second-order Rosenbrock method ROS2 ("ros2") and classical
Runge-Kutta ("rk4") at several substep counts and
compared with RK4 at 200 substeps (5 us): largest hip position error over the run, largest
error of the total vertical ground force (N), and whether the run stayed bounded. Then the
cost of one step of each (standing on four contacts, and in the air). Run by hand:
`python benchmarks/bench_biped.py` (about a minute).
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


def run(name: str, method: str, substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """Hip path (n x 2, m) and total vertical ground force (n, N) of a case."""
    q0, qd0, force, duration = case(name)
    sim = BipedSimulator(P, q0, qd0, substeps=substeps, method=method)
    n = round(duration / H)
    hip, fz = np.empty((n, 2)), np.empty(n)
    for k in range(n):
        tau = KP * (Q_HOLD[3:] - sim.q[3:]) - KD * sim.qd[3:]
        obs = sim.step(H, tau, force)
        hip[k] = sim.q[:2]
        fz[k] = obs[FZ].sum()
    return hip, fz


def step_cost(method: str, substeps: int, lift: float = 0.0, steps: int = 100, repeats: int = 40) -> float:
    """Wall time (s) of one `BipedSimulator.step` standing (or `lift` m up, in the air),
    the best of `repeats` runs (the machine is shared)."""
    best = np.inf
    for _ in range(repeats):
        q0 = Q_HOLD.copy()
        q0[1] += lift
        sim = BipedSimulator(P, q0, substeps=substeps, method=method)
        tau = np.zeros(6)
        sim.step(H, tau)  # compiled
        start = time.perf_counter()
        for _ in range(steps):
            sim.step(H, tau)
        best = min(best, (time.perf_counter() - start) / steps)
    return best


CONFIGURATIONS = ([("implicit", n) for n in (1, 2, 4, 8, 16)] + [("ros2", n) for n in (1, 2, 4, 8)]
                  + [("rk4", n) for n in (1, 2, 5, 10, 20)])


def convergence() -> None:
    for name in ("drop 5 cm", "sliding landing", "standing push"):
        ref_hip, ref_fz = run(name, "rk4", 200)
        print(f"\n{name}: reference RK4 x 200, peak vertical force {ref_fz.max():.1f} N, "
              f"final {ref_fz[-1]:.2f} N (weight {WEIGHT:.2f} N), hip moved {1e3 * (ref_hip[-1, 0] - ref_hip[0, 0]):.2f} mm")
        print(f"{'method':>9} {'substeps':>8} {'hip error (mm)':>15} {'force error (N)':>16}")
        for method, substeps in CONFIGURATIONS:
            hip, fz = run(name, method, substeps)
            if not (np.isfinite(hip).all() and np.abs(hip).max() < 10):
                print(f"{method:>9} {substeps:>8} {'unstable':>15}")
                continue
            print(f"{method:>9} {substeps:>8} {1e3 * np.abs(hip - ref_hip).max():15.4f} "
                  f"{np.abs(fz - ref_fz).max():16.3f}")


def cost() -> None:
    print("\nBipedSimulator.step at h = 1 ms, us per step (best of 40 x 100 steps), standing / in the air:")
    for method, substeps in CONFIGURATIONS:
        default = " (default)" if (method, substeps) == ("implicit", DEFAULT_SUBSTEPS) else ""
        print(f"{method:>9} {substeps:>8} {1e6 * step_cost(method, substeps):8.1f} "
              f"{1e6 * step_cost(method, substeps, lift=0.5):8.1f}{default}")


if __name__ == "__main__":
    convergence()
    cost()
