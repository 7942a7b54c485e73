# Theorem 3 / Fig. 11: which star polygon {5/d} a 5-ring settles in, over the spacing gain and d0
# (the paper: "simulations suggest" {5/2} or {5/3}, from one run).
name: ring5-polygon
description: "5-ring + avoidance: the final polygon over kappa_p x d0, 10 seeds a cell"
base: ../paper/fig11_ring_avoidance.yaml
# the bare law, as the paper's points: robots pass through each other, contacts counted
set: {safety.enabled: false, robots.on_contact: pass, criterion.allow_contact: true}
axes:
  kappa_p: [0.02, 0.05, 0.1, 0.2, 0.4]
  d0: [0.6, 1.0, 1.4, 1.902, 2.4]
  seed: {count: 10}
heatmaps: [[kappa_p, d0]]
polygons: d0
