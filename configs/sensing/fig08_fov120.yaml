# Beyond the paper (Sec. IX): Fig. 8's set-up, each robot seeing only a 120-degree cone ahead.
# Measured (docs/sensing.md): the phases balance (|p| -> 0) but no common circle forms.
name: fig08-fov120
description: "Fig. 8 with a 120-degree camera: neighbours are the robots within +-60 deg of the heading (directed, switching)"
seed: 1                      # seeds the initial poses (and the tracker's noise)
duration_s: 150.0            # [s] long enough for the strict criterion below to hold
dt_s: 0.05                   # [s] fleet sim step
robots:
  count: 5                   # ids r1..r5
  speed: 0.2                 # v [m/s], Scarab top speed
  omega_max: 1.5             # [rad/s], Scarab turn-rate limit
  radius: 0.15               # [m] Scarab's body; a study of the bare law: robots pass through
  on_contact: pass           # each other, and the contacts are counted and reported (allow_contact)
  random:                    # seeded uniform initial poses
    area: [-1.0, 1.0, -1.0, 1.0]   # xmin, xmax, ymin, ymax [m]
    min_separation: 0.3      # [m]
topology: complete           # complete | ring | path | star | {edges: [[r1, r2], ...]}
sensing: {fov_deg: 120}   # fleet.config.Sensing: range [m], fov_deg, occlusion; the tracker sends views
law:
  name: circular-vision      # eq. (19): omega = omega0 - kappa * sum cos(beta_ij)
  kappa: 0.05                # sign(kappa) = sign(omega0) for circular laws
  omega0: 0.2                # [rad/s]; radius = speed / omega0 = 1 m
avoidance:
  enabled: false
  d0: 1.454                  # only used for the potential metric (Fig. 9a)
criterion:
  allow_contact: true        # the bare law's contacts are reported, not failed
  kind: circle               # one common circle: centres within 5 cm, radius 1 m +- 5 cm, phases
                             # evenly spaced within 5 deg, holding for 5 s (the paper's tolerances,
                             # which 3 x this tracker's fused error is within: fleet.analysis.tolerances)
  hold_s: 5.0
clock:
  mode: lockstep             # fleet run: deterministic, as fast as the network allows
tracker:
  pose_hz: 20.0              # control ticks [Hz]
plots:
  at: [0, 2, 11, 25]            # [s] snapshot moments of the paper's Fig. 8(e)-(h)
noise:                       # the tracker the paper states: white camera noise (2 cm, 5 deg, 5 %
  camera:                    # dropouts) and white wheel noise. fleet's default tracker adds what
    bias_xy: 0.0             # real overhead trackers have (bias, correlated error, lost tracks,
    bias_theta_deg: 0.0      # wheel slip; ~2 cm / 2 deg fused): these zeros turn it off. How the
    correlated_xy: 0.0       # paper's formations fare under the default: docs/paper-notes.md
    correlated_theta_deg: 0.0
    lost_rate_hz: 0.0
  odometry:
    slip_rate_hz: 0.0
