name: patrol
description: Three robots patrol around a target on a straight line, the formation turning at 6 deg/s (paper Fig. 7).
duration: 260                    # s
seed: 1
cluster: triangle
robots:
  model: differential_drive
  max_speed: 0.5                 # m/s
  max_turn_rate: 2.0             # rad/s
  initial_poses:                 # [x, y, yaw] per robot: m, m, rad
    - [-2.0, 3.0, 0.0]
    - [-4.0, -1.5, 0.0]
    - [1.0, -2.5, 1.57]
target:
  waypoints: [[0.0, 0.0], [17.0, 0.0]]   # m
  speed: 0.1                     # m/s
  start_time: 30                 # s
tracker:
  rate: 10                       # Hz
  position_noise: 0.05           # m, 1 sigma
  heading_noise: 0.02            # rad, 1 sigma
  latency: 0.1                   # s
mission:
  type: patrol
  shape: {p: 2.0, q: 2.0, beta: 60deg}
  orientation: 0deg              # θ0: θc = θ0 + ω t
  rate: 6deg/s                   # ω
avoidance:
  target: {detection: 1.0, avoidance: 0.4}
metrics:
  transient: 40                  # s
