name: escort_square
description: Four robots in a square escort a target on a straight line; the target stops at t = 200 s.
duration: 260                    # s
seed: 1
cluster: square
robots:
  model: differential_drive
  max_speed: 0.5                 # m/s
  max_turn_rate: 2.0             # rad/s
  initial_poses:                 # [x, y, yaw] per robot: m, m, rad
    - [-1.0, 3.5, 0.0]
    - [-4.0, 0.5, 0.0]
    - [-1.5, -3.0, 1.57]
    - [2.5, -1.0, 3.14]
target:
  waypoints: [[0.0, 0.0], [17.0, 0.0]]   # m
  speed: 0.1                     # m/s
  start_time: 30                 # s
tracker:
  rate: 10
  position_noise: 0.05           # m, 1 sigma
  heading_noise: 0.02            # rad, 1 sigma
  latency: 0.1                   # s
mission:
  type: escort
  # A square of side 2.5 m: every robot 1.77 m from the centroid, robots 2 and 3 at 90 and 180 degrees
  # counter-clockwise from robot 1 (robot 4 follows from the centroid).
  shape: {r1: 1.77, r2: 1.77, a2: 90deg, r3: 1.77, a3: 180deg}
  orientation: 0deg
avoidance:
  target: {detection: 1.0, avoidance: 0.4}
metrics:
  transient: 40
