# Cyclic pursuit with a custom law (pursuit.py beside this file): five robots on a directed
# cycle, each turning towards the next at k times its bearing, at constant speed. The theory
# (Marshall, Broucke & Francis 2004) predicts the regular pentagon of radius
# rho = v n / (k pi) = 0.2 * 5 / (0.3183 pi) = 1.0 m (docs/laws.md).
name: cyclic-pursuit
description: "Cyclic pursuit, n = 5 on a directed cycle, omega = k beta, pentagon of radius 1 m"
seed: 1
duration_s: 150.0
robots:
  count: 5
  speed: 0.2
  omega_max: 1.5
  radius: 0.15
  random:
    area: [-1.0, 1.0, -1.0, 1.0]
    min_separation: 0.3
topology: cycle              # r1 senses r2, ..., r5 senses r1
law:
  name: custom
  function: pursuit:omega    # pursuit.py beside this file
  params: {k: 0.3183}        # [1/s]: rho = v n / (k pi) = 1.0 m
safety:                      # the barrier filter: pursuit's transient brings robots together, and
  enabled: true              # bodies that touch stop (robots.on_contact); unfiltered, the robots
  orbit: 1.0                 # touch from this start. orbit: the predicted circle, by which the
                             # filter prices a turn (a custom law has no omega0 to give it)
criterion:
  kind: circle
  radius: 1.0                # the predicted polygon's radius [m]
  hold_s: 5.0
clock:
  mode: lockstep
tracker:
  pose_hz: 20.0
noise:                       # the paper's tracker: white camera and wheel noise (as Fig. 8's config)
  camera:
    bias_xy: 0.0
    bias_theta_deg: 0.0
    correlated_xy: 0.0
    correlated_theta_deg: 0.0
    lost_rate_hz: 0.0
  odometry:
    slip_rate_hz: 0.0
