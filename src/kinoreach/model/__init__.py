"""What the user brings (Section II of the paper): the robot, its path and limits.

- :mod:`~kinoreach.model.robot`: :class:`~kinoreach.Robot` (URDF, Pinocchio models,
  locks, payloads);
- :mod:`~kinoreach.model.catalog`: robots by name (``kr.robots``);
- :mod:`~kinoreach.model.path`: geometric paths q(s), s ∈ [0, 1];
- :mod:`~kinoreach.model.dynamics`: the path dynamics M(s) s̈ + C(s) ṡ² + g(s) = τ
  and its certified cache;
- :mod:`~kinoreach.model.limits`: torque, joint velocity and acceleration, energy,
  tool-speed and user limits.
"""
