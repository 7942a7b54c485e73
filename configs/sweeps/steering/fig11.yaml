# Issue 33's sweep: fig11 under the bare law (robots pass through each other, every contact
# counted), the brake-only filter of before (safety.steer false, deadlocks not resolved) and
# the steering filter, 20 seeds each. python -m bench.steering runs them all (docs/safety.md).
name: steering-fig11
description: "fig11: bare law, brake-only filter, steering filter; 20 seeds"
base: ../../paper/fig11_ring_avoidance.yaml
set: {robots.on_contact: pass, criterion.allow_contact: true}
axes:
  filter:
    - {enabled: false}
    - {enabled: true, steer: false, resolve_deadlocks: false}
    - {enabled: true}
  seed: {count: 20}
