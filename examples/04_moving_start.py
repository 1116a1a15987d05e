"""Start from a moving state: a robot that is already moving (restarted, slowed or
pushed mid-path) asks the set whether its state is safe, and the Theorem 1 controller
brings it to the target from there.

    python examples/04_moving_start.py [OUT_DIR]

On the paper's UR5 path; writes closed_loop.json (the closed loop as a ROS 2
JointTrajectory) into OUT_DIR (a temporary folder by default).
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

import kinoreach as kr


def main(out: Path) -> None:
    robot = kr.robots.ur5()
    q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]
    problem = kr.Problem(robot, kr.JointLine(q0, np.zeros(6)), joint_velocity_limits=None)
    target = kr.Target(s=0.9, sd_min=2.0, sd_max=4.0)
    ras = kr.reach_avoid_set(problem, target, eps=0.01)
    lam = ras.controller()                          # λ(s, ṡ) in [0, 1], scalars or arrays

    # a state measured on the moving robot: inside R_ε, so the target is reachable
    s, sd = 0.1, 2.0
    print(f"x = ({s}, {sd}) safe: {bool(ras.contains(s, sd)[0])}; "
          f"safe speeds at s = {s}: [{ras.lower(s)[0]:.3f}, {ras.upper(s)[0]:.3f}]")
    D, A = problem.accel_bounds(s, sd)              # eqs. (2)-(3)
    u = D + lam(s, sd) * (A - D)                    # eq. (10): the commanded s̈
    print(f"command: s̈ = {float(u[0]):.3f} (D = {float(D[0]):.3f}, A = {float(A[0]):.3f})")

    run = kr.simulate(problem, lam, [s, sd], target)
    print(f"closed loop from ({s}, {sd}): {run.status} in {run.t_final:.3f} s")

    # pushed mid-path: halfway through the run the robot is suddenly 20 % faster
    k = run.t.size // 2
    pushed = [float(run.s[k]), 1.2 * float(run.sd[k])]
    if ras.contains(*pushed)[0]:
        again = kr.simulate(problem, lam, pushed, target)
        print(f"pushed to ({pushed[0]:.3f}, {pushed[1]:.3f}): {again.status} "
              f"in {again.t_final:.3f} s more")
    else:
        print(f"pushed to ({pushed[0]:.3f}, {pushed[1]:.3f}): outside R_eps, "
              f"above Z_u = {ras.upper(pushed[0])[0]:.3f}")

    # too fast to make it: the set says so before anything moves
    try:
        ras.fastest([0.1, 5.0])
    except kr.InfeasibleError as error:
        print("refused:", error)

    run.path_trajectory().write_json(out / "closed_loop.json", dt=0.01)
    print("wrote", out / "closed_loop.json")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        folder = Path(sys.argv[1])
        folder.mkdir(parents=True, exist_ok=True)
        main(folder)
    else:
        with tempfile.TemporaryDirectory() as folder:
            main(Path(folder))
