name: move
description: The cluster drives to a goal 12 m away along a straight path, turning the formation by 90 degrees as it sets off.
duration: 90                     # s
seed: 1
cluster: triangle
robots:
  model: differential_drive
  max_speed: 0.5                 # m/s
  max_turn_rate: 2.0             # rad/s
  initial_poses:
    - [-6.0, 1.2, 0.0]
    - [-7.0, -0.6, 0.0]
    - [-5.0, -0.6, 0.0]
tracker:
  rate: 10
  position_noise: 0.05
  heading_noise: 0.02
  latency: 0.1
mission:
  type: move
  shape: {p: 2.0, q: 2.0, beta: 60deg}
  goal: {xc: 6.0, yc: 0.0, thetac: 90deg}
  speed: 0.2                     # m/s along the straight path to the goal
metrics:
  transient: 0
