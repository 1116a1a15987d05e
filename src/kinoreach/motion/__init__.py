"""Motion through a set: the Theorem 1 controller, trajectories and the closed loop.

- :mod:`~kinoreach.motion.control`: controllers λ(x) (Theorem 1, constant);
- :mod:`~kinoreach.motion.path_trajectory`: :class:`~kinoreach.PathTrajectory`, a
  motion along the path in time;
- :mod:`~kinoreach.motion.joint_trajectory`: its ROS 2 JointTrajectory (document,
  JSON and YAML writer, reader);
- :mod:`~kinoreach.motion.profiles`: the fastest trajectory and one of a chosen
  duration;
- :mod:`~kinoreach.motion.closed_loop`: :func:`~kinoreach.simulate` and
  :class:`~kinoreach.ClosedLoopTrajectory`.

Motion code sees a set only through :class:`~kinoreach.motion.view.SetView`.
"""
