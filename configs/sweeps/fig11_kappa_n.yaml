# Fig. 11's ring with avoidance (24): success and settling over kappa x n (the paper: n 5 only).
# d0 stays the 5-ring's 1.902 m; the criterion's radius follows the polygon (fleet.control.equilibria).
name: fig11-kappa-n
description: "Fig. 11: ring + avoidance, success and settling over kappa x n, 10 seeds a cell"
base: ../paper/fig11_ring_avoidance.yaml
# the bare law, as the paper's points: robots pass through each other, contacts counted
set: {safety.enabled: false, robots.on_contact: pass, criterion.allow_contact: true}
axes:
  kappa: [0.05, 0.1, 0.2, 0.5]
  n: [4, 5, 6, 8]
  seed: {count: 10}
heatmaps: [[kappa, n]]
polygons: n
