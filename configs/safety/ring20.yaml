# Twenty Scarabs on a ring whose spacing term (22) asks for d0 = 0.30 m between neighbours:
# below the 0.35 m the safety filter keeps (2 x 0.15 m bodies + 5 cm margin). The law pulls
# neighbours into contact; the filter holds them apart. docs/safety.md has the sweep.
name: ring20
description: "n=20 ring, law (24) with d0 below the safe distance, safety filter on"
seed: 1
duration_s: 300.0            # [s]
dt_s: 0.05                   # [s]
robots:
  count: 20
  speed: 0.2                 # [m/s]
  omega_max: 1.5             # [rad/s]
  radius: 0.15               # [m]
  random: {area: [-2.0, 2.0, -2.0, 2.0], min_separation: 0.4}
topology: ring
law: {name: circular-vision, kappa: 0.05, omega0: 0.1}    # circle radius v/omega0 = 2 m
avoidance: {enabled: true, kappa_p: 0.05, d0: 0.3}        # (22): neighbours wanted 0.30 m apart
safety: {enabled: true}
criterion: {kind: none}      # no circle of 20 is expected on a ring; the question is contact
clock: {mode: lockstep}
tracker: {pose_hz: 20.0}
