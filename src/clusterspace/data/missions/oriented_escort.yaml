name: oriented_escort
description: Robot 1 leads the formation along the target's direction of travel round an L-shaped path.
duration: 300                    # s
seed: 1
cluster: triangle
robots:
  model: differential_drive
  max_speed: 0.5                 # m/s
  max_turn_rate: 2.0             # rad/s
  initial_poses:
    - [-2.0, 3.0, 0.0]
    - [-4.0, -1.5, 0.0]
    - [1.0, -2.5, 1.57]
target:
  waypoints: [[0.0, 0.0], [12.0, 0.0], [12.0, 10.0]]   # m
  speed: 0.1                     # m/s
  start_time: 30                 # s
tracker:
  rate: 10
  position_noise: 0.05
  heading_noise: 0.02
  latency: 0.1
mission:
  type: oriented_escort
  shape: {p: 2.0, q: 2.0, beta: 60deg}
  orientation: 90deg             # θc before the target first moves (robot 1 toward +x)
  min_speed: 0.03                # m/s: below this the last orientation holds
avoidance:
  target: {detection: 1.0, avoidance: 0.4}
metrics:
  transient: 40
