# Fig. 8 under a real overhead tracker's errors, not only the paper's white noise: a constant
# per-robot bias, time-correlated (Gauss-Markov) error, lost tracks of a second or more, and
# wheel slip. Calibrated so the fused pose error is ~2 cm and ~2 deg RMS (measured by
# tests/unit/test_tracker_core.py and printed by fleet run as "tracker fused pose error").
name: fig08-tracker-noise
description: "Fig. 8: n=5, complete graph, law (19), circle of radius v/omega0 = 1 m"
seed: 1                      # seeds the initial poses (and the tracker's noise)
duration_s: 150.0            # [s] long enough for the strict criterion below to hold
dt_s: 0.05                   # [s] fleet sim step
robots:
  count: 5                   # ids r1..r5
  speed: 0.2                 # v [m/s], Scarab top speed
  omega_max: 1.5             # [rad/s], Scarab turn-rate limit
  random:                    # seeded uniform initial poses
    area: [-1.0, 1.0, -1.0, 1.0]   # xmin, xmax, ymin, ymax [m]
    min_separation: 0.3      # [m]
topology: complete           # complete | ring | path | star | {edges: [[r1, r2], ...]}
law:
  name: circular-vision      # eq. (19): omega = omega0 - kappa * sum cos(beta_ij)
  kappa: 0.05                # sign(kappa) = sign(omega0) for circular laws
  omega0: 0.2                # [rad/s]; radius = speed / omega0 = 1 m
avoidance:
  enabled: false
  d0: 1.454                  # only used for the potential metric (Fig. 9a)
criterion:
  kind: circle               # one common circle (centres within 5 cm), radius 1 m +- 5 cm,
  center_tol: 0.05           # phases evenly spaced within 5 deg, holding for 5 s
  radius_tol: 0.05
  spacing_tol_deg: 5.0
  hold_s: 5.0
clock:
  mode: lockstep             # fleet run: deterministic, as fast as the network allows
tracker:
  pose_hz: 20.0              # control ticks [Hz]
noise:
  enabled: true
  camera:
    sigma_xy: 0.02           # [m] white, per fix (paper: 2 cm)
    sigma_theta_deg: 5.0     # [deg] white, per fix (paper: 5 deg)
    dropout: 0.05
    bias_xy: 0.01            # [m] per-robot constant offset (sigma per axis)
    bias_theta_deg: 2.0      # [deg]
    correlated_xy: 0.015     # [m] Gauss-Markov, stationary sigma
    correlated_theta_deg: 4.0
    correlation_s: 1.0       # [s]
    lost_rate_hz: 0.02       # lost tracks per robot per second (one every 50 s)
    lost_s: 1.5              # [s] mean length, at least 1 s
  odometry:
    slip_rate_hz: 0.05       # slip events per robot per second
    slip_s: 0.5              # [s]
    slip_fraction: 0.3       # one wheel's encoder off by up to 30 %
