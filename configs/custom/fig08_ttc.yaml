# Fig. 8's robots with a custom law that sets v too (ttc_circle.py beside this file): law (19)
# turns them, and each slows to keep its time to collision with any robot ahead above 4 s.
name: fig08-ttc
description: "law (19) with a time-to-collision speed: n=5, complete graph, circle of radius 1 m"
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
  name: custom
  function: ttc_circle:command         # (v, omega)
  params: {kappa: 0.05, omega0: 0.2, horizon: 4.0}   # radius = speed / omega0 = 1 m at full speed
  rates: true                # it reads loom: the agents fit a track per neighbour
avoidance:
  enabled: false
  d0: 1.454                  # only used for the potential metric (Fig. 9a)
safety:                      # the barrier filter under the law (fleet.control.safety): it limits
  orbit: 1.0                 # the law's circle [m] (speed / omega0), by which the filter prices a turn
  enabled: true              # braking for what looms ahead does not stop a robot that is driven
                             # into from the side: without the filter r1 and r2 touch at 2.8 s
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
