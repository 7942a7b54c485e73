"""Hide one rigid body from the test world's mocap for a while (a test's helper process)."""

import sys

from tests.ros2.helpers import ros_node, wait_matched


def main() -> int:
    body, seconds, domain = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
    rclpy, ctx, node = ros_node("silence", domain)
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from tracker_sim.testworld.mocap import SILENCE_TOPIC

    pub = node.create_publisher(String, SILENCE_TOPIC, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    wait_matched(pub)
    pub.publish(String(data=f"{body} {seconds}"))
    from rclpy.duration import Duration

    pub.wait_for_all_acked(Duration(seconds=2.0))
    print("done", flush=True)
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    return 0


if __name__ == "__main__":
    sys.exit(main())
