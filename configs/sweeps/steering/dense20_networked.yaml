# Issue 33's networked check: dense20 under the steering filter in fleet run (lockstep; router,
# tracker, 20 agent processes), fleet's default tracker noise, 5 seeds, 120 s: contacts on
# estimates a few cm off. python -m bench.steering --networked
name: steering-dense20-networked
description: "dense20, steering filter, fleet run in lockstep with the default tracker noise, 5 seeds"
base: ../../safety/dense20.yaml
set: {duration_s: 120, criterion.kind: none}
axes:
  seed: {count: 5}
