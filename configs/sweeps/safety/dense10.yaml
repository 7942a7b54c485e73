# Issue 22's sweep: dense10 with the safety filter off (the bare law; robots pass through each
# other so that every contact is counted) and on, 20 seeds each. python -m bench.safety runs all
# of them and writes the table and figure of docs/safety.md.
name: safety-dense10
description: "dense10: contacts, formation and settling with the safety filter off and on, 20 seeds"
base: ../../safety/dense10.yaml
set: {robots.on_contact: pass}
axes:
  safety: [false, true]
  seed: {count: 20}
heatmaps: [[safety, seed]]
