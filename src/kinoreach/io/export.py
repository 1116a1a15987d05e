"""A trajectory as text: trajectory.csv and the ROS 2 JointTrajectory files
(joint_trajectory.json / .yaml), written from templates (a JointTrajectory of
thousands of points is mostly numbers)."""

from __future__ import annotations

import csv
import io
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidInputError

if TYPE_CHECKING:
    from ..motion.closed_loop import ClosedLoopTrajectory
    from ..motion.path_trajectory import PathTrajectory


def trajectory_csv(trajectory: ClosedLoopTrajectory | PathTrajectory,
                   dt: float | None = None) -> str:
    """t, s, ṡ, s̈, λ and per joint q, q̇, q̈, τ: the columns a ROS JointTrajectory
    point needs (positions, velocities, accelerations, effort, time_from_start).

    A closed-loop run gives its own samples (λ of its controller); a
    :class:`~kinoreach.PathTrajectory` is sampled every ``dt`` seconds and at its end
    (λ its actuation level, :meth:`~kinoreach.PathTrajectory.sample`).
    """
    from ..motion.path_trajectory import PathTrajectory

    if isinstance(trajectory, PathTrajectory):
        if dt is None:
            raise InvalidInputError("dt: a PathTrajectory is written sampled every dt "
                                    "seconds; got dt = None", field="dt")
        smp = trajectory.sample(dt)
        columns = [smp[k] for k in ("t", "s", "sd", "sdd", "lam", "q", "qd", "qdd", "tau")]
    else:
        columns = [trajectory.t, trajectory.s, trajectory.sd, trajectory.sdd, trajectory.lam,
                   trajectory.q, trajectory.dq, trajectory.ddq, trajectory.tau]
    nv = columns[-1].shape[1]
    names = trajectory.joint_names or tuple(f"joint{j}" for j in range(nv))
    header = ["t", "s", "sd", "sdd", "lambda"]
    for prefix in ("q", "dq", "ddq", "tau"):
        header += [f"{prefix}_{n}" for n in names]
    data = np.column_stack(columns)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(header)  # names may need quoting
    # numbers never do: every row in one %-format (the text f"{v:.12g}" gives)
    row = ",".join(["%.12g"] * data.shape[1]) + "\n"
    buf.write((row * data.shape[0]) % tuple(data.ravel().tolist()))
    return buf.getvalue()
