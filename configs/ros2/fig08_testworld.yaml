# Fig. 8 (balanced circle, complete graph, law (19)) on ROS 2 robots: here the test world
# (`fleet testworld configs/ros2/fig08_testworld.yaml`), in a lab its own bases and mocap.
# Scarab bodies and the safety filter on, real time only.
name: fig08-ros2
description: Fig. 8 on ROS 2 robots (the test world), Scarab bodies, safety on
seed: 8
duration_s: 60
robots:
  count: 5
  random: {area: [-1.2, 1.2, -1.2, 1.2], min_separation: 0.5}
topology: complete
law: {name: circular-vision, kappa: 0.1, omega0: 0.2}
safety: {enabled: true}
criterion: {kind: circle, center_tol: 0.1, radius_tol: 0.1, spacing_tol_deg: 10, hold_s: 3}
clock: {mode: realtime}
world:
  kind: ros2
  ros2:
    network: loopback          # system: the lab's DDS (README, Real robots)
    cmd_type: Twist
    topics:
      cmd: /{id}/cmd_vel
      odom: /{id}/odom
      mocap: /vrpn_mocap/{id}/pose
      truth: /testworld/{id}/truth   # the test world's ground truth; a lab has none: delete this line
    robots:
      r1: {mocap_name: scarab_a, offset: [0.03, 0.0, 90]}
