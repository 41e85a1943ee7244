name: entrapment
description: Three robots surround a slowly moving target and contract the formation from 4 m to 2 m sides.
duration: 200                    # s
seed: 1
cluster: triangle
robots:
  model: differential_drive
  max_speed: 0.5                 # m/s
  max_turn_rate: 2.0             # rad/s
  initial_poses:
    - [-1.0, 5.0, -1.57]
    - [-5.0, -3.0, 0.0]
    - [4.0, -3.5, 3.14]
target:
  waypoints: [[0.0, 0.0], [6.0, 3.0]]   # m
  speed: 0.05                    # m/s
  start_time: 20                 # s
tracker:
  rate: 10
  position_noise: 0.05
  heading_noise: 0.02
  latency: 0.1
mission:
  type: entrapment
  shape: {p: 4.0, q: 4.0, beta: 60deg}
  orientation: 0deg
  final_shape: {p: 2.0, q: 2.0, beta: 60deg}
  contract_time: 60              # s
  contract_start: 50             # s
avoidance:
  target: {detection: 1.0, avoidance: 0.4}
metrics:
  transient: 40
