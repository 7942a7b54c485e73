# Fig. 8 with law (19) written as a custom law (circle19.py beside this file): the same truth,
# bit for bit, as configs/paper/fig08_circle_complete.yaml with the built-in circular-vision.
name: fig08-custom19
description: "Fig. 8 with law (19) as a custom law: n=5, complete graph, circle of radius 1 m"
seed: 1                      # seeds the initial poses (and the tracker's noise)
duration_s: 150.0            # [s] long enough for the strict criterion below to hold
dt_s: 0.05                   # [s] fleet sim step
robots:
  count: 5                   # ids r1..r5
  speed: 0.2                 # v [m/s], Scarab top speed
  omega_max: 1.5             # [rad/s], Scarab turn-rate limit
  radius: 0.15               # [m] Scarab's body (20 x 22.2 cm): two robots touch closer than 0.30 m
  random:                    # seeded uniform initial poses
    area: [-1.0, 1.0, -1.0, 1.0]   # xmin, xmax, ymin, ymax [m]
    min_separation: 0.3      # [m]
topology: complete           # complete | ring | path | star | {edges: [[r1, r2], ...]}
law:
  name: custom               # eq. (19): omega = omega0 - kappa * sum cos(beta_ij), in circle19.py
  function: circle19:omega
  params: {kappa: 0.05, omega0: 0.2}   # radius = speed / omega0 = 1 m
avoidance:
  enabled: false
  d0: 1.454                  # only used for the potential metric (Fig. 9a)
safety:                      # the barrier filter under the law (fleet.control.safety): it limits
  orbit: 1.0                 # the law's circle [m] (speed / omega0), by which the filter prices a turn
  enabled: true               # speed only when robots come near, so the paper's bare law runs
                              # unchanged until then; off (with criterion.allow_contact) for the
                              # bare law, whose robots touch in most seeds (docs/safety.md)
criterion:
  kind: circle               # the positions on one circle of radius 1 m (+- 5 cm), phases evenly
  radius: 1.0                # spaced within 5 deg, holding for 5 s (a custom law has no omega0)
  hold_s: 5.0
clock:
  mode: lockstep             # fleet run: deterministic, as fast as the network allows
tracker:
  pose_hz: 20.0              # control ticks [Hz]
noise:                       # the tracker the paper states: white camera noise (2 cm, 5 deg, 5 %
  camera:                    # dropouts) and white wheel noise. fleet's default tracker adds what
    bias_xy: 0.0             # real overhead trackers have (bias, correlated error, lost tracks,
    bias_theta_deg: 0.0      # wheel slip; ~2 cm / 2 deg fused): these zeros turn it off. How the
    correlated_xy: 0.0       # paper's formations fare under the default: docs/paper-notes.md
    correlated_theta_deg: 0.0
    lost_rate_hz: 0.0
  odometry:
    slip_rate_hz: 0.0
