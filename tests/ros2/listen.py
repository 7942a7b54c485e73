"""Listen to one of fleet's fused-pose topics as RViz would (a test's helper process): each
PoseWithCovarianceStamped as a JSON line (stamp, frame, x, y, yaw, var x) in a file, until SIGTERM."""

import json
import sys

from tests.ros2.helpers import ros_node
from tracker_sim.testworld.common import run_every, stop_event, yaw


def main() -> int:
    topic, domain, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    stop = stop_event()
    rclpy, ctx, node = ros_node("listen", domain)
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    f = open(out, "a", buffering=1)

    def got(m):
        f.write(json.dumps({"stamp_ns": m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec,
                            "frame": m.header.frame_id, "x": m.pose.pose.position.x, "y": m.pose.pose.position.y,
                            "yaw": yaw(m.pose.pose.orientation),
                            "var_x": m.pose.covariance[0],
                            "var_z_roll_pitch": [m.pose.covariance[k] for k in (14, 21, 28)]}) + "\n")
    node.create_subscription(PoseWithCovarianceStamped, topic, got,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    print("ready", flush=True)
    run_every(rclpy, ctx, node, stop, 0.02, lambda: None)
    f.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
