"""Motion through a set: the Theorem 1 controller, trajectories and the closed loop.

- :mod:`~kinoreach.motion.control`: controllers λ(x) (Theorem 1, constant);
- :mod:`~kinoreach.motion.trajectory`: the fastest trajectory and one of a chosen
  duration, :class:`~kinoreach.PathTrajectory`;
- :mod:`~kinoreach.motion.closed_loop`: :func:`~kinoreach.motion.closed_loop` and
  :class:`~kinoreach.ClosedLoopTrajectory`.

Motion code sees a set only through :class:`~kinoreach.motion.view.SetView`.
"""
