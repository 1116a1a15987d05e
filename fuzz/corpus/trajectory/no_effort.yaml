joint_names: [a, b]
points:
- positions: [1.0, 2.0]
  velocities: [0.0, 0.0]
  accelerations: [0.0, 0.0]
  time_from_start: {sec: 0, nanosec: 0}
