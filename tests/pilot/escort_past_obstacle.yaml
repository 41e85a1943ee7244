name: escort_past_obstacle
description: The pilot's screenshots - three robots start in formation around a target that drives along +x past an obstacle.
duration: 120
seed: 2
cluster: triangle
robots:
  model: differential_drive
  max_speed: 0.5
  max_turn_rate: 2.0
  initial_poses:                 # the formation (p = q = 2 m, β = 60°, θc = 0) about the target
    - [-3.0, 1.155, 0.0]
    - [-4.0, -0.577, 0.0]
    - [-2.0, -0.577, 0.0]
target:
  waypoints: [[-3.0, 0.0], [12.0, 0.0]]
  speed: 0.15
obstacles:
  - position: [1.5, 2.6]
    detection: 1.5
    avoidance: 0.5
tracker: {rate: 10, position_noise: 0.02, heading_noise: 0.01, latency: 0.1}
mission:
  type: escort
  shape: {p: 2.0, q: 2.0, beta: 60deg}
  orientation: 0deg
avoidance:
  target: {detection: 1.0, avoidance: 0.4}
metrics:
  transient: 10
