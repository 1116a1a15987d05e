"""The paper's experiment (Section VI): a UR5 on a straight joint-space path.

Prints the path's velocity limit C_u(s) and its kinks, the reach-avoid set
R_ε(X_T) of X_T = {0.9} × [2, 4] (Algorithms 1 and 2, Situation 6 of Fig. 2), and
the closed loop of Theorem 1 from x0 = (0.1, 2); draws the phase plane (the paper's
Fig. 5) into OUT_DIR (a temporary folder by default).

    python examples/01_paper_ur5.py [OUT_DIR]
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

import kinoreach as kr


def main(out: Path) -> None:
    robot = kr.robots.ur5()                    # the manufacturer's torque limits
    q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]
    # the paper's setting: torque limits only, no joint velocity limits
    problem = kr.Problem(robot, kr.JointLine(q0, np.zeros(6)), joint_velocity_limits=None)

    s = np.array([0.0, 0.25, 0.5, 0.75, 0.9])
    print("s     C_u(s)")
    for si, cu in zip(s, problem.velocity_limit(s)):
        print(f"{si:4.2f}  {cu:.6f}")
    print("kinks of C_u:", np.round(problem.kinks(), 4))

    target = kr.Target(s=0.9, sd_min=2.0, sd_max=4.0)     # X_T = {0.9} x [2, 4]
    ras = kr.reach_avoid_set(problem, target, eps=0.01)
    print("situation:", ras.situation)
    print("I_in / I_out on each boundary:", ras.interval_counts())
    print("x_a =", np.round(ras.x_a, 4), " x_d =", np.round(ras.x_d, 4))

    run = kr.simulate(problem, ras.controller(), [0.1, 2.0], target)   # Theorem 1
    print(f"closed loop: {run.status} in {run.t_final:.3f} s, "
          f"torque excess {run.max_torque_violation():.1e} N·m")

    from kinoreach.io import plot

    figure = plot.phase_plane(ras, run)
    figure.savefig(out / "phase_plane.png", dpi=100)
    print("wrote", out / "phase_plane.png")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        folder = Path(sys.argv[1])
        folder.mkdir(parents=True, exist_ok=True)
        main(folder)
    else:
        with tempfile.TemporaryDirectory() as folder:
            main(Path(folder))
