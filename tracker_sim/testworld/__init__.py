"""A ROS 2 test world that knows nothing of fleet: it stands in for a lab's hardware.

One process per robot (robot.py: a unicycle with the robot's limits and a cmd_vel timeout,
wheel odometry with noise and slip, its ground truth on a topic of its own) and one for the
mocap (mocap.py: fixes of every rigid body with latency, noise and dropouts, in the marker
frame). They speak only ROS 2 (rclpy, geometry_msgs, nav_msgs); nothing here imports fleet's
keys, config or Zenoh. ``fleet testworld CONFIG.yaml`` (launch.py) starts one for an
experiment, so a lab can rehearse on it before the hardware.
"""
