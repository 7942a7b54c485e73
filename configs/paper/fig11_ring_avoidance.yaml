# Paper Fig. 11: five Scarabs on a ring graph with avoidance, law (24).
# Paper result: the star polygon {5/3} on a circle of radius 1 m "at about 80 s".
name: fig11-ring-avoidance
description: "Fig. 11: n=5, ring graph, law (24), star polygon"
seed: 1                      # seeds the initial poses (and the tracker's noise)
duration_s: 300.0            # [s]: the ring is the slowest to settle (bench.sweep: median 143 s)
dt_s: 0.05                   # [s] fleet sim step
robots:
  count: 5                   # ids r1..r5
  speed: 0.2                 # v [m/s], Scarab top speed
  omega_max: 1.5             # [rad/s], Scarab turn-rate limit
  radius: 0.15               # [m] Scarab's body (20 x 22.2 cm): two robots touch closer than 0.30 m
  random:                    # seeded uniform initial poses
    area: [-1.0, 1.0, -1.0, 1.0]   # xmin, xmax, ymin, ymax [m]
    min_separation: 0.3      # [m]
topology: ring               # r1~r2~r3~r4~r5~r1
law:
  name: circular-vision      # eq. (19): omega = omega0 - kappa * sum cos(beta_ij)
  kappa: 0.1                 # sign(kappa) = sign(omega0) for circular laws (0.1 settles a 5-ring fastest of 0.05-0.2)
  omega0: 0.2                # [rad/s]; radius = speed / omega0 = 1 m
avoidance:
  enabled: true
  kappa_p: 0.1                # > 0
  d0: 1.902                  # [m]: the side of the {5/2} star on a 1 m circle
safety:                      # the barrier filter under the law (fleet.control.safety): it limits
  enabled: true               # speed only when robots come near, so the paper's bare law runs
                              # unchanged until then; off (with criterion.allow_contact) for the
                              # bare law, whose robots touch in most seeds (docs/safety.md)
criterion:
  kind: circle               # one common circle: centres within 5 cm, radius 1 m +- 5 cm, phases
                             # evenly spaced within 5 deg, holding for 5 s (the paper's tolerances,
                             # which 3 x this tracker's fused error is within: fleet.analysis.tolerances)
  hold_s: 5.0
clock:
  mode: lockstep             # fleet run: deterministic, as fast as the network allows
tracker:
  pose_hz: 20.0              # control ticks [Hz]
plots:
  at: [0, 16, 40, 80]            # [s] snapshot moments of the paper's Fig. 11(a)-(d)
noise:                       # the tracker the paper states: white camera noise (2 cm, 5 deg, 5 %
  camera:                    # dropouts) and white wheel noise. fleet's default tracker adds what
    bias_xy: 0.0             # real overhead trackers have (bias, correlated error, lost tracks,
    bias_theta_deg: 0.0      # wheel slip; ~2 cm / 2 deg fused): these zeros turn it off. How the
    correlated_xy: 0.0       # paper's formations fare under the default: docs/paper-notes.md
    correlated_theta_deg: 0.0
    lost_rate_hz: 0.0
  odometry:
    slip_rate_hz: 0.0
