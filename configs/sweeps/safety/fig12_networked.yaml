# Issue 22's networked check: fig12 with the safety filter on, fleet's default tracker noise
# (bias, correlated error, lost tracks, slips: ~2 cm fused), 5 seeds, each a real fleet run in
# lockstep (fleet sweep --networked). python -m bench.safety --networked runs them all.
name: safety-fig12-networked
description: "fig12: the safety filter on, default tracker noise, networked lockstep, 5 seeds"
base: ../../paper/fig12_parallel_vision.yaml
set:                         # fleet's default tracker, where the paper configs state the white one
  safety.enabled: true
  robots.on_contact: pass
  noise.enabled: true
  noise.camera.bias_xy: 0.01
  noise.camera.bias_theta_deg: 2.0
  noise.camera.correlated_xy: 0.015
  noise.camera.correlated_theta_deg: 4.0
  noise.camera.lost_rate_hz: 0.02
  noise.odometry.slip_rate_hz: 0.05
axes:
  seed: {count: 5}
