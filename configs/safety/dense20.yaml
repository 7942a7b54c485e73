# Dense start (issue 33): 20 Scarabs drawn into a 2.5 x 2.5 m square (bodies 0.30 m across,
# min_separation 0.31 m), the paper's law (19) on the complete graph, under the safety filter,
# on a circle of radius v/omega0 = 1.75 m: one the filter lets 20 robots hold, its balanced circle
# passing the filter untouched (fleet.control.ring_fit; a smaller one is refused).
# The brake-only filter froze such fleets; the steering one keeps them moving (docs/safety.md).
name: dense20
description: "n=20 in a 2.5 x 2.5 m area, complete graph, law (19) on a 1.75 m circle, safety filter on"
seed: 1
duration_s: 600.0            # [s]
dt_s: 0.05                   # [s] fleet sim step
robots:
  count: 20
  speed: 0.2                 # [m/s]
  omega_max: 1.5             # [rad/s]
  radius: 0.15               # [m] Scarab's body
  random: {area: [-1.25, 1.25, -1.25, 1.25], min_separation: 0.31}
topology: complete
law: {name: circular-vision, kappa: 0.05, omega0: 0.1143}   # eq. (19); circle radius v/omega0 = 1.75 m
safety: {enabled: true}      # steering filter, deadlocks resolved (fleet.config.Safety)
criterion: {kind: circle}
clock: {mode: lockstep}
tracker: {pose_hz: 20.0}
