# Fig. 8's law (19) on the complete graph: which gains and fleet sizes form the balanced circle,
# and how fast (the paper shows one run: kappa 0.05, n 5). fleet sweep configs/sweeps/fig08_kappa_n.yaml
name: fig08-kappa-n
description: "Fig. 8: success and settling of the balanced circle over kappa x n, 10 seeds a cell"
base: ../paper/fig08_circle_complete.yaml
# the bare law, as the paper's points: robots pass through each other, contacts counted
set: {safety.enabled: false, robots.on_contact: pass, criterion.allow_contact: true}
axes:
  kappa: [0.02, 0.05, 0.1, 0.2, 0.5]
  n: [3, 5, 8, 12]
  seed: {count: 10}
heatmaps: [[kappa, n]]
