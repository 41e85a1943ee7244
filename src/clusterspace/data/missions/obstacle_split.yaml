name: obstacle_split
description: The obstacle lies 0.1 m left of robot 1's path, which takes robot 1 past it on the right with robot 3 and robot 2 on the left (paper Fig. 4).
duration: 90                     # s
seed: 1
cluster: triangle
robots:
  model: differential_drive
  max_speed: 0.5                 # m/s
  max_turn_rate: 2.0             # rad/s
  initial_poses:
    - [-5.85, -0.1, 0.0]         # robot 1 heads along y = -0.1: 0.1 m right of the obstacle's centre
    - [-7.0, 0.9, 0.0]
    - [-7.0, -1.1, 0.0]
obstacles:
  - position: [0.0, 0.0]         # m
    detection: 1.5               # R, m
    avoidance: 0.5               # r, m
    nu: 1.0                      # eq. 27: an ellipse, longer across the path than along it, as in
    xi: 1.2                      # the paper's Fig. 4; it does not decide the sides (docs/avoidance.md)
tracker:
  rate: 10
  position_noise: 0.05
  heading_noise: 0.02
  latency: 0.1
mission:
  type: move
  shape: {p: 2.0, q: 2.0, beta: 60deg}
  goal: {xc: 6.0, yc: -0.1, thetac: 90deg}
  speed: 0.25                    # m/s
avoidance:
  gain: [0.5, 0.5]
reshape:                         # the paper's experiment: the field alone deforms the formation
  enabled: false                 # (remove to let the formation turn and scale past the obstacle)
metrics:
  transient: 0
