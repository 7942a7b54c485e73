# Dense start: ten Scarabs drawn into a 2 x 2 m square (bodies 0.30 m across), the paper's law
# (19) on the complete graph, under the safety filter. Without the filter every seed touches
# (docs/safety.md has the sweep); with it, none does, and some seeds stall short of the circle.
name: dense10
description: "n=10 in a 2 x 2 m area, complete graph, law (19), safety filter on"
seed: 1
duration_s: 300.0            # [s]
dt_s: 0.05                   # [s] fleet sim step
robots:
  count: 10
  speed: 0.2                 # [m/s]
  omega_max: 1.5             # [rad/s]
  radius: 0.15               # [m] Scarab's body
  random: {area: [-1.0, 1.0, -1.0, 1.0], min_separation: 0.3}
topology: complete
law: {name: circular-vision, kappa: 0.05, omega0: 0.2}    # eq. (19); circle radius v/omega0 = 1 m
safety: {enabled: true}      # range 1 m, margin 5 cm, gain 5/s (fleet.config.Safety)
criterion: {kind: circle}
clock: {mode: lockstep}
tracker: {pose_hz: 20.0}
