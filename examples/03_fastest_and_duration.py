"""Trajectories through a set: the fastest one from a state, one of a chosen duration,
and rest to rest in one call, each exported as a ROS 2 JointTrajectory.

    python examples/03_fastest_and_duration.py [OUT_DIR]

On the paper's UR5 path; writes fastest.yaml, slow.yaml and rest_to_rest.json into
OUT_DIR (a temporary folder by default).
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
    ras = kr.reach_avoid_set(problem, kr.Target(s=0.9, sd_min=2.0, sd_max=4.0), eps=0.01)

    x0 = [0.1, 2.0]
    shortest, longest = ras.duration_range(x0)     # longest is inf: the set lets it stop
    print(f"from x0 = {x0}: any duration in [{shortest:.4f}, {longest}] s")
    fast = ras.fastest(x0)                         # λ = 1 below Z_u, along Z_u where met
    slow = ras.trajectory(x0, duration=1.5 * fast.duration)
    print(f"fastest {fast.duration:.4f} s, chosen {slow.duration:.4f} s")

    t = np.linspace(0.0, fast.duration, 3)
    print("q(t) =", np.round(fast(t), 3).tolist())           # joints at any time
    print("tau(t) =", np.round(fast.torque(t), 1).tolist())  # torques along it

    rest = kr.time_optimal(problem)                # X_T = {1} x {0}, from rest, eps 1e-4
    print(f"rest to rest: {rest.duration:.4f} s")

    fast.write_yaml(out / "fastest.yaml", dt=0.01)
    slow.write_yaml(out / "slow.yaml", dt=0.01)
    rest.write_json(out / "rest_to_rest.json", dt=0.01)
    back = kr.read_joint_trajectory(out / "slow.yaml")
    print(f"wrote {out}: slow.yaml ends at {back['t'][-1]:.4f} s")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        folder = Path(sys.argv[1])
        folder.mkdir(parents=True, exist_ok=True)
        main(folder)
    else:
        with tempfile.TemporaryDirectory() as folder:
            main(Path(folder))
