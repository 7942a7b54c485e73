"""Hide one rigid body from the test world's mocap for a while (a test's helper process)."""

import sys
import time

from tracker_sim.worlds import dds


def main() -> int:
    body, seconds, domain = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
    dds.confine("loopback")
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from tracker_sim.testworld.mocap import SILENCE_TOPIC

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("silence", context=ctx)
    pub = node.create_publisher(String, SILENCE_TOPIC, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    end = time.monotonic() + 10
    while pub.get_subscription_count() < 1 and time.monotonic() < end:
        time.sleep(0.02)  # matching status is polled: rclpy has no event for it
    pub.publish(String(data=f"{body} {seconds}"))
    from rclpy.duration import Duration

    pub.wait_for_all_acked(Duration(seconds=2.0))
    print("done", flush=True)
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    return 0


if __name__ == "__main__":
    sys.exit(main())
