"""What arrives from a lab's ROS 2 graph for a ROS 2 world: its subscriptions, taken from once a
tick (never spun), each message decoded and checked (tracker_sim.worlds.ros2_checks), and what
a start and ``fleet doctor`` say of each source: how many came and since when, why any were
refused, the clock offset of its stamps (stamp against DDS's receipt), its frame, height and
tilt. The world (tracker_sim.worlds.ros2) applies what passed."""

from __future__ import annotations

import collections
import math
import time

from tracker_sim.worlds import ros2_cdr
from tracker_sim.worlds.ros2_checks import check_fix, check_odometry, tilt_deg

SUB_DEPTH = 50  # messages a subscription keeps between two ticks (a 120 Hz mocap: 6 a tick at 20 Hz)
OFFSET_SAMPLES = 64  # stamp-against-receipt samples kept per source for its clock offset
KIND_TYPES = {"odom": ("nav_msgs/msg/Odometry", "Odometry"), "mocap": ("geometry_msgs/msg/PoseStamped", "PoseStamped"),
              "truth": ("geometry_msgs/msg/PoseStamped", "PoseStamped")}  # what each subscription carries


def _never_called(_msg) -> None:  # subscriptions are taken from, never spun
    pass


class Inbox:
    def __init__(self, node, exp, topics: dict, counts: dict, msg: dict, markers: list):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.serialization import deserialize_message

        self.cfg = exp.world.ros2
        self.counts = counts
        self.msg = msg
        self.markers = markers
        self.speed_bound = 10.0 * exp.robots.speed + 1.0
        self._de = deserialize_message
        n = len(topics)
        # sensor data (best effort: matches reliable and best-effort publishers), deep enough for a tick
        sensor = QoSProfile(depth=SUB_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT,
                            history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
        self.subs = []
        for k, tp in enumerate(topics.values()):
            for kind, (_name, cls) in KIND_TYPES.items():
                if tp[kind] is not None:
                    sub = node.create_subscription(msg[cls], tp[kind], _never_called, sensor, raw=True)
                    self.subs.append((kind, k, tp[kind], sub))
        # why each robot's messages were refused: (kind, reason) -> [count, an example]
        self.refused: list[dict[tuple[str, str], list]] = [{} for _ in range(n)]
        # each source's stamp minus its receipt [ns] (its clock's offset, less the transport's delay)
        self.offset_ns = {(kind, k): collections.deque(maxlen=OFFSET_SAMPLES) for kind in ("mocap", "odom")
                          for k in range(n)}
        # (kind, k) -> count, first and last receipt, the newest frame, marker height and tilt
        self.seen: dict[tuple[str, int], dict] = {}

    def _taken(self):
        """Everything the subscriptions hold now: (kind, robot, topic, CDR bytes, receipt time
        (monotonic, this call's), receipt time by DDS (wall clock [ns]; 0 if the RMW gives none))."""
        now = time.monotonic()
        for kind, k, topic, sub in self.subs:
            with sub.handle:
                while True:
                    got = sub.handle.take_message(sub.msg_type, True)
                    if got is None:
                        break
                    yield kind, k, topic, got[0], now, int(got[1].get("received_timestamp") or 0)

    def checked(self, unrecorded: list | None):
        """Decode and check everything queued; yield what passed: (kind, robot, stamp [ns], what
        it says (a body pose, or odometry's (v, omega)), monotonic receipt). Each message's
        bytes go to unrecorded as they came, also if dropped (forensics)."""
        now_ns = time.time_ns()
        cfg = self.cfg
        for kind, k, topic, data, received, rx_ns in self._taken():
            type_name, cls = KIND_TYPES[kind]
            if unrecorded is not None:
                unrecorded.append((topic, type_name, data))
            read = self._read(cls, data)
            if read is None:
                self.counts["ros_malformed"] += 1
                continue
            sec, nsec, frame, a, b = read
            stamp = sec * 1_000_000_000 + nsec
            rx_ns = rx_ns or now_ns  # an RMW without receipt stamps: judged against this drain
            if kind != "truth":
                self._saw(kind, k, frame, a, b, received)
                self.offset_ns[(kind, k)].append(stamp - rx_ns)
            if kind == "odom":
                got = check_odometry(a, b, stamp, now_ns, cfg.max_fix_age_s, cfg.future_s, self.speed_bound,
                                     received_ns=rx_ns)
            else:
                got = check_fix(a, b, frame, stamp, now_ns, cfg.frame_id, cfg.max_fix_age_s, cfg.future_s,
                                self.markers[k] if kind == "mocap" else (0.0, 0.0, 0.0), rx_ns, cfg.max_tilt_deg)
            if isinstance(got, str):
                self.counts[f"ros_{got}"] += 1
                self._refused(k, kind, got, frame, stamp - rx_ns)
                continue
            yield kind, k, stamp, got, received

    def _saw(self, kind: str, k: int, frame: str, a, b, received: float) -> None:
        s = self.seen.setdefault((kind, k), {"count": 0, "first": received})
        s.update(count=s["count"] + 1, last=received, frame=frame)
        if kind == "mocap" and all(math.isfinite(v) for v in (*a, *b)):
            s.update(z=a[2], tilt=tilt_deg(*b))

    def _refused(self, k: int, kind: str, reason: str, frame: str, ahead_ns: int) -> None:
        """Keep a count and the newest example of why robot k's messages of this kind are refused."""
        slot = self.refused[k].setdefault((kind, reason), [0, None])
        slot[0] += 1
        slot[1] = (frame if reason == "frame" else ahead_ns / 1e9 if reason in ("future", "old")
                   else self.seen.get((kind, k), {}).get("tilt") if reason == "tilted" else None)

    def _read(self, cls: str, data: bytes):
        """(sec, nanosec, frame_id, a, b) of a message: a PoseStamped's position and quaternion,
        an Odometry's twist linear.x and angular.z; None if it does not decode as its type.
        The plain CDR every Fast DDS publisher writes is read directly (ros2_cdr); anything
        else goes through rclpy's decoder, which decides."""
        fast = ros2_cdr.odometry(data) if cls == "Odometry" else ros2_cdr.pose_stamped(data)
        if fast is not None:
            return fast
        try:
            m = self._de(data, self.msg[cls])
        except Exception:  # noqa: BLE001 - a payload that is not what the topic says
            return None
        h = m.header
        if cls == "Odometry":
            tw = m.twist.twist
            return h.stamp.sec, h.stamp.nanosec, h.frame_id, tw.linear.x, tw.angular.z
        p, q = m.pose.position, m.pose.orientation
        return h.stamp.sec, h.stamp.nanosec, h.frame_id, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w)
