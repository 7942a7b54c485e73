# Issue 33's sweep: dense20 under the bare law (robots pass through each other, every contact
# counted), the brake-only filter of before (safety.steer false, deadlocks not resolved) and
# the steering filter, 20 seeds each. python -m bench.steering runs them all (docs/safety.md).
name: steering-dense20
description: "dense20: bare law, brake-only filter, steering filter; 20 seeds"
base: ../../safety/dense20.yaml
set: {robots.on_contact: pass, criterion.allow_contact: true}
axes:
  filter:
    - {enabled: false}
    - {enabled: true, steer: false, resolve_deadlocks: false}
    - {enabled: true}
  seed: {count: 20}
