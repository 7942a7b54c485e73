# Theorem 1 holds from headings within a half circle; Fig. 12's law (18) from wider starts:
# initial headings drawn from [-a, a] for a up to pi, over the gain.
name: parallel-headings
description: "Fig. 12, law (18): parallel success from initial headings beyond a half circle, x kappa, 20 seeds"
base: ../paper/fig12_parallel_vision.yaml
# the bare law, as the paper's points: robots pass through each other, contacts counted
set: {safety.enabled: false, robots.on_contact: pass, criterion.allow_contact: true}
axes:
  heading: [[-1.4, 1.4], [-1.8, 1.8], [-2.2, 2.2], [-2.6, 2.6], [-3.0, 3.0], [-3.14159, 3.14159]]
  kappa: [-0.5, -1.0, -2.0]
  seed: {count: 20}
heatmaps: [[heading, kappa]]
