"""A second commander on a robot's cmd_vel (a teleop left running): a test's helper process that
declares a Twist publisher on the topic, says 'ready', and stays until its stdin closes."""

import sys

from tests.ros2.helpers import ros_node


def main() -> int:
    topic, domain = sys.argv[1], int(sys.argv[2])
    rclpy, ctx, node = ros_node("teleop_twist_keyboard", domain)
    from geometry_msgs.msg import Twist

    node.create_publisher(Twist, topic, 10)
    print("ready", flush=True)
    try:
        sys.stdin.read()  # until the test closes it
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return 0


if __name__ == "__main__":
    sys.exit(main())
