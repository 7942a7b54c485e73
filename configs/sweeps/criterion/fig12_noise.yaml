# Does the noise-derived strict criterion call formed runs formed? The paper's experiment under
# the paper's white camera, fleet's default camera and twice its bias and correlated error,
# 5 seeds each, networked (fleet sweep --networked: the tracker's real noise). bench/criterion.py
name: fig12-criterion-noise
description: "fig12_parallel_vision: the strict criterion's tolerances follow the tracker's fused error"
base: ../../paper/fig12_parallel_vision.yaml
set: {duration_s: 120, criterion.heading_tol_deg: null}   # 60 s is the white tracker's; the tolerance derived
axes:
  noise.camera:                # the paper's odometry (white, no slips) under each camera
    - {bias_xy: 0.0, bias_theta_deg: 0.0, correlated_xy: 0.0, correlated_theta_deg: 0.0, lost_rate_hz: 0.0}
    - {}                       # fleet's default camera: bias, correlated error, lost tracks
    - {bias_xy: 0.02, bias_theta_deg: 4.0, correlated_xy: 0.03, correlated_theta_deg: 8.0}
  seed: {from: 1, count: 5}
