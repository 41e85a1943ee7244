name: patrol_hexagon
description: Six robots on a regular hexagon patrol around a target on a straight line, turning at 6 deg/s.
duration: 260                    # s
seed: 1
cluster: {name: polygon, n: 6}
robots:
  model: differential_drive
  max_speed: 0.5                 # m/s
  max_turn_rate: 2.0             # rad/s
  initial_poses:
    - [0.0, 3.5, 0.0]
    - [-3.0, 2.0, 0.0]
    - [-3.5, -1.5, 0.0]
    - [-0.5, -3.5, 1.57]
    - [3.0, -2.5, 3.14]
    - [3.5, 1.5, 3.14]
target:
  waypoints: [[0.0, 0.0], [17.0, 0.0]]   # m
  speed: 0.1                     # m/s
  start_time: 30                 # s
tracker:
  rate: 10
  position_noise: 0.05
  heading_noise: 0.02
  latency: 0.1
mission:
  type: patrol
  # A regular hexagon of circumradius 1.5 m: robot i at (i - 1) x 60 degrees counter-clockwise from robot 1.
  shape: {r1: 1.5, r2: 1.5, a2: 60deg, r3: 1.5, a3: 120deg, r4: 1.5, a4: 180deg, r5: 1.5, a5: 240deg}
  orientation: 0deg
  rate: 6deg/s
avoidance:
  target: {detection: 1.0, avoidance: 0.4}
metrics:
  transient: 40
