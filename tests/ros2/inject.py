"""Bad ROS 2 input for a running ros2 world (a test's helper process): each kind of bad fix and
odometry on one robot's topics, then 'done'."""

import math
import sys
import time

from tests.ros2.helpers import ros_node, wait_matched


def main() -> int:
    mocap_topic, odom_topic, domain = sys.argv[1], sys.argv[2], int(sys.argv[3])
    rclpy, ctx, node = ros_node("inject", domain)
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import qos_profile_sensor_data

    fix_pub = node.create_publisher(PoseStamped, mocap_topic, qos_profile_sensor_data)
    ghost = node.create_publisher(PoseStamped, "/vrpn_mocap/ghost_body/pose", qos_profile_sensor_data)
    odo_pub = node.create_publisher(Odometry, odom_topic, qos_profile_sensor_data)
    wait_matched(fix_pub, odo_pub)

    def fix(x=0.5, y=0.5, q=(0.0, 0.0, 0.0, 1.0), frame="world", dt_s=0.0):
        m = PoseStamped()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(time.time_ns() + int(dt_s * 1e9), 1_000_000_000)
        m.header.frame_id = frame
        m.pose.position.x, m.pose.position.y = x, y
        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = q
        return m

    bad = [fix(x=math.nan), fix(y=math.inf), fix(q=(0.0, 0.0, 0.0, 0.0)), fix(q=(0.0, 0.0, 0.5, 0.5)),
           fix(dt_s=5.0), fix(dt_s=-30.0), fix(frame="camera")]
    for _ in range(5):  # best effort: send each a few times
        for m in bad:
            fix_pub.publish(m)
        o = Odometry()
        o.header.stamp.sec, o.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)
        o.twist.twist.linear.x = math.nan
        odo_pub.publish(o)
        time.sleep(0.05)  # pacing bursts of datagrams, not synchronisation
    for _ in range(30):  # a rigid body no robot maps to, up while the tracker scans the graph (every 0.5 s)
        ghost.publish(fix())
        time.sleep(0.05)  # pacing
    print("done", flush=True)
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    return 0


if __name__ == "__main__":
    sys.exit(main())
