"""Sets and fastest trajectories robust to a payload mass range, against the nominal
ones at both ends of the range (issue #26).

    python benchmarks/bench_payload.py

For UR5 (0–5 kg), UR10 (0–10 kg) and Panda (0–3 kg) at the tool frame, on a
10-waypoint chord-knot planner spline with the robots' URDF velocity limits: the time
of R_ε (ε = 1e-3, a moving target at s = 0.9) and of ``time_optimal`` rest to rest,
nominal at m_lo, nominal at m_hi and robust; the durations; the largest torque excess
(relative to the limits, RNEA) of each fastest trajectory over 20 masses of the
range; and which end bounds the robust set. A robust trajectory's excess is ≤ 0; a
nominal one's is > 0 at the other end.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import kinoreach as kr

#: tool frame, mass range and the seed of the planner spline (UR5's: one on which the
#: heavy end's nominal trajectory breaks the limits at the light end)
ARMS = {"ur5": ("tool0", (0.0, 5.0), 5), "ur10": ("tool0", (0.0, 10.0), 6),
        "panda": ("panda_hand_tcp", (0.0, 3.0), 7)}
COM = (0.0, 0.08, 0.06)


def planner_path(robot: kr.Robot, seed: int, m: int = 10) -> kr.JointSpline:
    """A chord-knot spline through a smooth random walk in the middle of the joint ranges."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.position_limits
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    mid, span = 0.5 * (lo + hi), 0.35 * (hi - lo)
    q = mid + rng.uniform(-0.3, 0.3, lo.size) * span
    wp, d = [q], rng.normal(size=lo.size)
    for _ in range(m - 1):
        d = 0.7 * d + 0.3 * rng.normal(size=lo.size)
        q = np.clip(q + 0.25 * d / np.linalg.norm(d), mid - span, mid + span)
        wp.append(q)
    return kr.JointSpline(np.array(wp), knots="chord")


def excess(base: kr.Robot, frame: str, masses: np.ndarray, traj) -> float:
    """The largest torque excess over the limits (relative) of ``traj`` over ``masses``."""
    d = traj.sample(2e-3)
    lo, hi = base.torque_limits
    scale = np.maximum(np.abs(lo), np.abs(hi))
    return max(float((np.maximum(tau - hi, lo - tau) / scale).max())
               for tau in (base.with_payload(frame, m, com=COM).inverse_dynamics(
                   d["q"], d["qd"], d["qdd"]) for m in masses))


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    print("| arm | problem | set (s) | time_optimal (s) | duration (s) | worst excess, 20 masses |")
    print("|---|---|---|---|---|---|")
    for name, (frame, mass, seed) in ARMS.items():
        base = kr.robots.load(name)
        path = planner_path(base, seed)
        masses = np.concatenate([mass, np.random.default_rng(1).uniform(*mass, 18)])
        robots = {f"{mass[0]:g} kg": base.with_payload(frame, mass[0], com=COM),
                  f"{mass[1]:g} kg": base.with_payload(frame, mass[1], com=COM),
                  "robust": base.with_payload(frame, mass, com=COM)}
        for tag, robot in robots.items():
            problem = kr.Problem(robot, path)
            cu = float(kr.Problem(robots["robust"], path).velocity_limit([0.9])[0])
            t0 = time.perf_counter()
            ras = kr.reach_avoid_set(problem, kr.Target(0.9, 0.2 * cu, 0.5 * cu), eps=1e-3)
            t1 = time.perf_counter()
            traj = kr.time_optimal(problem)
            t2 = time.perf_counter()
            print(f"| {name} | {tag} | {t1 - t0:.2f} | {t2 - t1:.2f} | {traj.duration:.5f} | "
                  f"{excess(base, frame, masses, traj):+.2e} |")
            if tag == "robust":
                print(f"| {name} | binding | {ras.payload_binding()} | | | |")


if __name__ == "__main__":
    main()
