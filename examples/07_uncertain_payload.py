"""A payload whose mass is only known to lie in a range: one set, controller and
trajectory for every mass in it, on the robot's computer as C.

A UR5 picks parts of 0 to 5 kg (centre of mass 8 cm off the flange axis) and follows
a 10-waypoint planner spline within its URDF's torque and velocity limits. Prints the
fastest rest-to-rest durations planned for the empty gripper, for the heaviest part
and for the whole range; checks each against 20 masses of the range with torques
recomputed by RNEA (the trajectory planned for either end breaks the limits at the
other); writes the robust controller as a C99 header into OUT_DIR (a temporary folder
by default).

    python examples/07_uncertain_payload.py [OUT_DIR]
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

import kinoreach as kr
from kinoreach.io.export_c import export_c

WAYPOINTS = np.array([  # a planner's waypoints (rad)
    [0.8, 0.81, 0.02, -0.57, -1.18, -0.31], [0.7, 0.8, 0.11, -0.47, -1.15, -0.49],
    [0.58, 0.77, 0.14, -0.36, -1.13, -0.68], [0.5, 0.79, 0.06, -0.28, -1.19, -0.87],
    [0.35, 0.81, 0.0, -0.24, -1.3, -1.02], [0.14, 0.72, -0.04, -0.3, -1.3, -1.09],
    [-0.05, 0.69, -0.11, -0.33, -1.29, -1.22], [-0.21, 0.66, -0.11, -0.41, -1.25, -1.38],
    [-0.34, 0.59, -0.03, -0.44, -1.08, -1.46], [-0.4, 0.58, 0.0, -0.47, -0.86, -1.55]])
FRAME, MASS, COM = "tool0", (0.0, 5.0), (0.0, 0.08, 0.06)


def worst_excess(ur5: kr.Robot, trajectory: kr.PathTrajectory, masses: np.ndarray) -> float:
    """The largest torque excess over the limits, relative to them, over ``masses``."""
    d = trajectory.sample(1e-3)
    lo, hi = ur5.torque_limits
    return max(float((np.maximum(tau - hi, lo - tau) / hi).max()) for tau in (
        ur5.with_payload(FRAME, m, com=COM).inverse_dynamics(d["q"], d["qd"], d["qdd"])
        for m in masses))


def main(out: Path) -> None:
    ur5 = kr.robots.ur5()
    path = kr.JointSpline(WAYPOINTS, knots="chord")
    masses = np.random.default_rng(0).uniform(*MASS, 20)
    robots = {"empty": ur5.with_payload(FRAME, MASS[0], com=COM),
              "5 kg": ur5.with_payload(FRAME, MASS[1], com=COM),
              "0-5 kg": ur5.with_payload(FRAME, MASS, com=COM)}   # the range
    for name, robot in robots.items():
        trajectory = kr.time_optimal(kr.Problem(robot, path))
        print(f"planned for {name:6s}: {trajectory.duration:.4f} s, worst torque over 20 "
              f"masses {100 * worst_excess(ur5, trajectory, masses):+.1f} % of the limit")

    robust = kr.Problem(robots["0-5 kg"], path)
    ras = kr.reach_avoid_set(robust, kr.Target(s=1.0, sd_min=0.0, sd_max=0.0), eps=1e-3)
    print("which end binds the set:", ras.payload_binding())
    export_c(ras, out / "ur5_any_payload.h", prefix="ur5")
    print("wrote", out / "ur5_any_payload.h")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        folder = Path(sys.argv[1])
        folder.mkdir(parents=True, exist_ok=True)
        main(folder)
    else:
        with tempfile.TemporaryDirectory() as folder:
            main(Path(folder))
