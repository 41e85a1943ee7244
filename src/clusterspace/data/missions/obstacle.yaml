name: obstacle
description: The cluster drives to a goal past an obstacle at (0, 0); the formation deforms and recovers (paper Fig. 3).
duration: 90                     # s
seed: 1
cluster: triangle
robots:
  model: differential_drive
  max_speed: 0.5                 # m/s
  max_turn_rate: 2.0             # rad/s
  initial_poses:                 # robot 1 leads toward +x; robot 3 (right-hand side) meets the obstacle
    - [-5.85, 1.35, 0.0]
    - [-7.0, 2.35, 0.0]
    - [-7.0, 0.35, 0.0]
obstacles:
  - position: [0.0, 0.0]         # m
    detection: 1.5               # R, m
    avoidance: 0.5               # r, m
tracker:
  rate: 10
  position_noise: 0.05
  heading_noise: 0.02
  latency: 0.1
mission:
  type: move
  shape: {p: 2.0, q: 2.0, beta: 60deg}
  goal: {xc: 6.0, yc: 1.35, thetac: 90deg}   # θc = 90°: robot 1 ahead along +x
  speed: 0.25                    # m/s
avoidance:
  gain: [0.5, 0.5]               # k_ax, k_ay
reshape:                         # the paper's experiment: the field alone deforms the formation
  enabled: false                 # (remove to let the formation turn and scale past the obstacle)
metrics:
  transient: 0
