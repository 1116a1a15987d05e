"""Print the path dynamics summary of the paper's UR5 path."""

import numpy as np

import kinoreach as kr

q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]
problem = kr.Problem(kr.robots.ur5(), kr.JointLine(q0, np.zeros(6)))
s = np.array([0.0, 0.25, 0.5, 0.75, 0.9])
print("s      C_u(s)")
for si, cu in zip(s, problem.velocity_limit(s)):
    print(f"{si:4.2f}  {cu:.9f}")
print("kinks of C_u:", np.round(problem.kinks(), 6))
