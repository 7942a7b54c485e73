# Paper Fig. 12: five Scarabs reach a parallel formation with the vision-based law (18)
# (bearing, optical flow and loom only). The paper shows it in Gazebo; no time is given.
name: fig12-parallel-vision
description: "Fig. 12: n=5, complete graph, law (18), parallel formation"
seed: 1
duration_s: 60.0             # [s]
dt_s: 0.05                   # [s]
robots:
  count: 5
  speed: 0.2                 # [m/s]
  omega_max: 1.5             # [rad/s]
  radius: 0.15               # [m] Scarab's body (20 x 22.2 cm): two robots touch closer than 0.30 m
  random:
    area: [-1.0, 1.0, -1.0, 1.0]     # [m]
    min_separation: 0.3              # [m]
    heading: [-1.4, 1.4]     # [rad]: a half circle, Theorem 1's region of attraction
topology: complete
law:
  name: parallel-vision      # eq. (18)
  kappa: -1.0                # < 0; equals (12) with gain kappa * v = -0.2
  form: no-division          # (17) solved with the robot's own turn rate; 'printed' divides
avoidance:
  enabled: false
  d0: 0.5                    # [m] (potential metric only)
safety:                      # the barrier filter under the law (fleet.control.safety): it limits
  enabled: true               # speed only when robots come near, so the paper's bare law runs
                              # unchanged until then; off (with criterion.allow_contact) for the
                              # bare law, whose robots touch in most seeds (docs/safety.md)
criterion:
  kind: parallel
  heading_tol_deg: 2.0       # every heading within 2 deg of the mean, holding 5 s: the paper's,
                             # set (3 x this tracker's heading error would be 2.4 deg: law (18)
                             # turns by velocities fitted to fused positions; fleet.analysis.tolerances)
  hold_s: 5.0
clock:
  mode: lockstep
tracker:
  pose_hz: 20.0
noise:                       # the tracker the paper states: white camera noise (2 cm, 5 deg, 5 %
  camera:                    # dropouts) and white wheel noise. fleet's default tracker adds what
    bias_xy: 0.0             # real overhead trackers have (bias, correlated error, lost tracks,
    bias_theta_deg: 0.0      # wheel slip; ~2 cm / 2 deg fused): these zeros turn it off. How the
    correlated_xy: 0.0       # paper's formations fare under the default: docs/paper-notes.md
    correlated_theta_deg: 0.0
    lost_rate_hz: 0.0
  odometry:
    slip_rate_hz: 0.0
