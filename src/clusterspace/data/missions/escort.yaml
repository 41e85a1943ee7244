name: escort
description: Three robots escort a target on a straight line; the target stops at t = 200 s.
duration: 260                    # s
seed: 1
cluster: triangle
robots:
  model: differential_drive      # differential_drive | holonomic
  max_speed: 0.5                 # m/s
  max_turn_rate: 2.0             # rad/s
  initial_poses:                 # [x, y, yaw] per robot: m, m, rad
    - [-2.0, 3.0, 0.0]
    - [-4.0, -1.5, 0.0]
    - [1.0, -2.5, 1.57]
target:
  waypoints: [[0.0, 0.0], [17.0, 0.0]]   # m
  speed: 0.1                     # m/s
  start_time: 30                 # s: waits, moves, stops at the last waypoint
tracker:
  rate: 10                       # Hz; the control loop runs at this rate
  position_noise: 0.05           # m, 1 sigma
  heading_noise: 0.02            # rad, 1 sigma
  latency: 0.1                   # s
mission:
  type: escort                   # escort | patrol | oriented_escort | entrapment | move
  shape: {p: 2.0, q: 2.0, beta: 60deg}
  orientation: 0deg              # escort: the constant θc
avoidance:
  target: {detection: 1.0, avoidance: 0.4}   # m: R and r of eq. 28 around the target
metrics:
  transient: 40                  # s left out of the tracking statistics
