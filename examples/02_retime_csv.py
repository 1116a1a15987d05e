"""Retime a planner's waypoints: a CSV of joint positions and a URDF in, a ROS 2
JointTrajectory out, rest to rest and within the URDF's torque and velocity limits.

    python examples/02_retime_csv.py [OUT_DIR] [--csv WAYPOINTS.csv] [--urdf ROBOT.urdf]

By default the 50 UR10 waypoints shipped beside this file and example-robot-data's
UR10 URDF. Writes joint_trajectory.yaml, joint_trajectory.json and trajectory.csv
(t, s and per joint q, q̇, q̈, τ every millisecond) into OUT_DIR (a temporary folder
by default).
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np
from example_robot_data.robots_loader import getModelPath

import kinoreach as kr

UR10_URDF = Path(getModelPath("ur_description/urdf"), "ur_description/urdf/ur10_robot.urdf")
UR10_CSV = Path(__file__).with_name("ur10_50_waypoints.csv")


def main(out: Path, csv_file: Path, urdf: Path) -> None:
    robot = kr.Robot.from_urdf(urdf)            # torque limits from the URDF's effort
    # a header row of joint names is matched to the robot's joints, in any order; a C²
    # spline with chord knots through the waypoints, then the fastest trajectory from
    # rest to rest inside the set, within the URDF's torque and velocity limits
    traj = kr.retime(csv_file, robot)
    print(f"{robot.name}: {robot.nv} joints, retimed to {traj.duration:.3f} s")

    # the same in its steps: the path, the problem with its limits, the set and its
    # fastest trajectory (kr.time_optimal), for when you need the set itself
    path = kr.JointSpline.from_csv(csv_file, robot, knots="chord")
    problem = kr.Problem(robot, path, joint_velocity_limits="robot")
    ras = kr.reach_avoid_set(problem, kr.Target(s=1.0, sd_min=0.0, sd_max=0.0), eps=1e-4)
    print(f"in steps: {ras.fastest([0.0, 0.0]).duration:.3f} s; "
          f"the set admits up to {ras.upper(0.0)[0]:.3f} 1/s at the start")

    samples = traj.sample(0.001)
    peak = np.abs(samples["qd"]).max(axis=0) / robot.velocity_limits
    print("peak |dq| / velocity limit per joint:", np.round(peak, 3))

    traj.write_yaml(out / "joint_trajectory.yaml", dt=0.01)   # trajectory_msgs/JointTrajectory
    traj.write_json(out / "joint_trajectory.json", dt=0.01)
    names = robot.joint_names
    header = ["t", "s"] + [f"{k}_{n}" for k in ("q", "qd", "qdd", "tau") for n in names]
    np.savetxt(out / "trajectory.csv", np.c_[samples["t"], samples["s"], samples["q"],
                                            samples["qd"], samples["qdd"], samples["tau"]],
               delimiter=",", header=",".join(header), comments="")
    back = kr.read_joint_trajectory(out / "joint_trajectory.yaml")
    print(f"wrote {out}: {len(back['t'])} points, last at {back['t'][-1]:.3f} s")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", type=Path, help="output folder (default: a temporary one)")
    parser.add_argument("--csv", type=Path, default=UR10_CSV, help="waypoints, one row each")
    parser.add_argument("--urdf", type=Path, default=UR10_URDF, help="the robot's URDF")
    args = parser.parse_args()
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        main(args.out, args.csv, args.urdf)
    else:
        with tempfile.TemporaryDirectory() as folder:
            main(Path(folder), args.csv, args.urdf)
