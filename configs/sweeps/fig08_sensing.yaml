# Beyond the paper (Sec. IX): Fig. 8 with a camera of limited field of view and range
# (fleet.config.Sensing): directed, switching graphs. range none = any distance.
name: fig08-sensing
description: "Fig. 8 with sensing: success (strict and loose) over field of view x range, 10 seeds a cell"
base: ../paper/fig08_circle_complete.yaml
# the bare law, as the paper's points: robots pass through each other, contacts counted
set: {safety.enabled: false, robots.on_contact: pass, criterion.allow_contact: true}
axes:
  fov: [60, 120, 180, 240, 300, 360]
  range: [1.0, 1.5, 2.5, null]
  seed: {count: 10}
heatmaps: [[fov, range]]
