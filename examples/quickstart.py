"""The README's Python example: the paper's UR5 experiment in ten lines."""

import numpy as np

import kinoreach as kr

robot = kr.robots.ur5()
q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]
problem = kr.Problem(robot, kr.JointLine(q0, np.zeros(6)))
target = kr.Target(s=0.9, sd_min=2.0, sd_max=4.0)
ras = kr.reach_avoid_set(problem, target, eps=0.01)
print(ras.situation, ras.upper([0.0, 0.5]), ras.contains(0.1, 2.0))
run = kr.simulate(problem, ras.controller(), [0.1, 2.0], target)
print(run.status, run.t_final, run.max_torque_violation())
