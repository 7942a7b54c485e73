# A short networked smoke run: five robots, complete graph, bearing-only law (19).
name: quick-circle
seed: 1
duration_s: 20.0             # [s]
robots:
  count: 5
  radius: 0.15               # [m] Scarab's body
  random: {area: [-1.0, 1.0, -1.0, 1.0], min_separation: 0.3}
topology: complete
law: {name: circular-vision, kappa: 0.05, omega0: 0.2}
safety: {enabled: true}      # the barrier filter: no two bodies touch
criterion: {kind: none}
noise: {enabled: false}
clock: {mode: lockstep}
