"""A lab's world over ROS 2 (rclpy, Fast DDS): the robots' bases and the mocap.

Per robot: commands out on its cmd_vel (Twist or TwistStamped, reliable, depth 1), wheel
odometry in (nav_msgs/Odometry), mocap fixes in (geometry_msgs/PoseStamped, best effort /
sensor data), and fleet's fused pose out (PoseWithCovarianceStamped) for RViz and
``ros2 topic echo``. It lives in the tracker's process, beside its Zenoh session: a fix goes
to the EKF and the command goes to the base without a hop between processes, and the tracker's
own identity in the ACL covers it (docs/design.md, Worlds).

No executor and no thread: once a tick the tracker's main thread takes what each subscription
holds (raw CDR bytes, a queue per topic: ros2_inbox), decodes it, checks it
(tracker_sim.worlds.ros2_checks) and drops what fails, counted by reason. What the agents do
not wait for goes out after their views (``after_views``): the bytes to the recording as they
came, and fleet's fused poses. (rclpy's executor, woken once a message, cost the tracker about a
third of a core at n = 5 and fell behind at n = 20: docs/ros2.md.) Stamps are the lab's
clock (ROS time = the system clock): a fix's capture time on the tracker's clock is
(stamp - t0), t0 the wall time of tick 0.

Stopping: every exit path of the tracker ends in ``stop_all`` (zero velocity to every robot,
``stop_repeats`` times, each waited for until the bases acknowledged it); a robot whose
odometry or fixes stop arriving for ``sensor_timeout_s`` is held at zero (and the others with
it under ``on_sensor_loss: stop-all``). A tracker killed outright sends nothing: the bases'
own cmd_vel timeout stops them (README, Real robots).
"""

from __future__ import annotations

import math
import re
import sys
import threading
import time

import numpy as np

from fleet.config.world import STOP_ACK_WAIT_S
from fleet.control.bodies import Bodies
from tracker_sim.worlds import dds, ros2_cdr
from tracker_sim.worlds import ros2_ready as ready
from tracker_sim.worlds.ros2_checks import quaternion_of_yaw
from tracker_sim.worlds.ros2_inbox import Inbox

# the variance given to the fused pose's z, roll and pitch, which a planar EKF does not estimate:
# large, as REP 105 consumers (robot_localization, RViz) read "unknown", never 0 ("known exactly")
UNESTIMATED_VARIANCE = 1e6
KEEPALIVE_S = 0.2  # a base's held command is sent again at least this often (its cmd_vel timeout: 0.5 s)
SCAN_S = 0.5  # how often the ROS graph is scanned (unmapped rigid bodies, each cmd_vel's readers and writers) [s]
REASONS = ("nonfinite", "quaternion", "tilted", "frame", "future", "old", "implausible", "malformed", "unmapped")


def topics_for(exp) -> dict[str, dict[str, str | None]]:
    """Each robot's topics: its overrides, else the templates with its id (its mocap name for mocap)."""
    cfg = exp.world.ros2
    out = {}
    for rid in exp.robots.id_list():
        r = cfg.robots.get(rid)
        name = (r.mocap_name if r is not None else None) or rid
        t = cfg.topics
        out[rid] = {"cmd": (r and r.cmd) or t.cmd.replace("{id}", rid),
                    "odom": (r and r.odom) or t.odom.replace("{id}", rid),
                    "mocap": (r and r.mocap) or t.mocap.replace("{id}", name),
                    "truth": t.truth.replace("{id}", rid) if t.truth else None,
                    "fused": t.fused.replace("{id}", rid)}
    return out


class Ros2World:
    live = True

    def __init__(self, exp, counts: dict, log=None, commanding: bool = True, node_name: str = "fleet_tracker"):
        """commanding False (fleet doctor): no publisher at all, so nothing on the lab's graph
        changes and a run in progress sees no second commander."""
        self.exp = exp
        self.commanding = commanding
        self.node_name = node_name
        self.cfg = cfg = exp.world.ros2
        self.counts = counts
        self.log = log or (lambda msg: print(f"tracker: {msg}", file=sys.stderr, flush=True))
        self.ids = exp.robots.id_list()
        n = len(self.ids)
        self.truth_source = "truth topic" if cfg.topics.truth else "mocap"
        counts.update({f"ros_{r}": 0 for r in REASONS}, ros_fixes=0, ros_odometry=0, ros_truth=0,
                      ros_cmd_sent=0, ros_stops=0, ros_stops_unheard=0, ros_base_left=0, ros_other_commander=0,
                      ros_mocap_offset_us=0, ros_odom_offset_us=0, sensor_lost=0)
        self.record = None  # set by the tracker node: (topic, type name, bytes) -> None
        self._unrecorded: list = []  # this tick's ROS 2 input, recorded after the views went out
        self.faults: list[str] = []  # new fault lines for tracker/events, taken by the node
        self.warnings: list[str] = []  # new warning lines (an unmapped rigid body), taken by the node
        self.stops_unheard: set[str] = set()  # robots whose final stop no base subscribed to
        self.unmapped: set[str] = set()
        self._scanned = -math.inf
        self.started = False  # commanding began (first_poses): the graph's cmd_vel is watched from then
        self.ended = False  # stop-all after a lost sensor: every robot held, the run is over
        self.state = np.array([[p.x, p.y, p.theta] for p in exp.robots.poses], float)
        self.markers = [(cfg.robots[rid].offset if rid in cfg.robots else (0.0, 0.0, 0.0)) for rid in self.ids]
        self.horizon_s = cfg.max_fix_age_s
        sxy, sth = cfg.fix_sigma_xy, math.radians(cfg.fix_sigma_theta_deg)
        self.fix_sigma = (sxy, sth)
        self.R = np.diag([sxy ** 2, sxy ** 2, sth ** 2])
        self.Q = np.diag([cfg.odom_sigma_v ** 2, cfg.odom_sigma_omega ** 2])
        self.P_new = 4.0 * self.R  # a new track: the fix's own uncertainty, with room for the marker offset's
        self.agree_m = 4 * math.sqrt(2) * sxy + 2 * exp.robots.speed * 0.1
        lim = exp.robots
        self.bodies = Bodies(n, lim.radius, lim.on_contact, None if exp.arena is None else exp.arena.area,
                             reach=2 * lim.speed / exp.tracker.pose_hz)
        self.lost = np.zeros(n, bool)
        self.t0_ns = time.time_ns()
        self.now_t = 0.0
        mono = time.monotonic()
        self.last_fix = np.full(n, mono)  # monotonic receipt of each robot's newest good fix / odometry
        self.last_odom = np.full(n, mono)
        self.heard_once = np.zeros(n, bool)  # a base was subscribed to its cmd_vel (its loss is then a fault)
        self.fix_pose = np.full((n, 3), np.nan)  # newest good fix, body frame
        self.odom_vw = np.zeros((n, 2))  # held odometry twist
        self._sent: list = [None] * n  # each base's last command (v, omega) and when it went out
        self._sent_at = np.full(n, -math.inf)
        self._odom_pending: list = []  # odometry samples (t, k, v, omega) not yet reached by the EKF
        self.topics = topics_for(exp)
        self.mocap_pattern = re.compile("^" + re.escape(cfg.topics.mocap).replace(re.escape("{id}"), "[A-Za-z0-9_]+")
                                         + "$")
        self._start_ros()

    # -- the ROS 2 side
    def _start_ros(self) -> None:
        dds.confine(self.cfg.network)
        if (rmw := dds.missing_rmw()) is not None:
            from fleet.errors import StartupError

            raise StartupError(f"world.ros2: ROS 2 did not start with RMW_IMPLEMENTATION={rmw}: no lib{rmw}.so in "
                               f"fleet's environment (fleet installs rmw_fastrtps_cpp: unset RMW_IMPLEMENTATION, or "
                               f"install that RMW's ros- package into fleet's environment)")
        try:
            import rclpy
            from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
            from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist, TwistStamped
            from nav_msgs.msg import Odometry
        except ImportError as exc:  # the base install has no ROS: say how to get it
            from fleet.errors import StartupError

            raise StartupError(f"world.kind ros2 needs ROS 2 for Python (pip install -e '.[ros2]'): {exc}") from None
        self.msg = {"PoseStamped": PoseStamped, "Odometry": Odometry, "Twist": Twist, "TwistStamped": TwistStamped,
                    "PoseWithCovarianceStamped": PoseWithCovarianceStamped}
        from rclpy.signals import SignalHandlerOptions

        self.ctx = rclpy.Context()
        try:
            # the tracker owns SIGINT and SIGTERM (its stop event): rclpy's handlers would shut the
            # context down first, and the last zeros could not be sent
            rclpy.init(context=self.ctx, domain_id=self.cfg.domain_id, signal_handler_options=SignalHandlerOptions.NO)
            self.node = rclpy.create_node(self.node_name, context=self.ctx)
        except Exception as exc:  # noqa: BLE001 - an RMW that is not installed, a broken DDS profile: one line
            import os

            from fleet.errors import StartupError

            rmw = os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp (the default)")
            raise StartupError(f"world.ros2: ROS 2 did not start with RMW_IMPLEMENTATION={rmw}: "
                               f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__} (fleet installs "
                               f"rmw_fastrtps_cpp: unset RMW_IMPLEMENTATION, or install that RMW's ros- package "
                               f"into fleet's environment)") from None
        self.joined = time.monotonic()
        reliable1 = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        cmd_type = self.msg[self.cfg.cmd_type]
        self.cmd_type_name = f"geometry_msgs/msg/{self.cfg.cmd_type}"
        self.cmd_pubs, self.fused_pubs = [], []
        if self.commanding:
            for rid in self.ids:
                tp = self.topics[rid]
                self.cmd_pubs.append(self.node.create_publisher(cmd_type, tp["cmd"], reliable1))
                self.fused_pubs.append(self.node.create_publisher(PoseWithCovarianceStamped, tp["fused"], reliable1))
        self.inbox = Inbox(self.node, self.exp, self.topics, self.counts, self.msg, self.markers)
        # what the start's lines and the doctor's table read (ros2_ready)
        self.refused, self.offset_ns, self.seen = self.inbox.refused, self.inbox.offset_ns, self.inbox.seen

    # -- what arrived
    def _drain(self) -> tuple[list, list]:
        """Apply everything queued that passed its checks (ros2_inbox): (odometry [(t, k, v,
        omega)], fixes [(t, k, z)])."""
        odometry, fixes = [], []
        for kind, k, stamp, got, received in self.inbox.checked(self._unrecorded if self.record else None):
            t = (stamp - self.t0_ns) / 1e9
            if kind == "odom":
                self.counts["ros_odometry"] += 1
                self.last_odom[k] = received
                odometry.append((t, k, *got))
            elif kind == "truth":
                self.counts["ros_truth"] += 1
                self.state[k] = got
            else:
                self.counts["ros_fixes"] += 1
                self.last_fix[k] = received
                self.fix_pose[k] = got
                if self.truth_source == "mocap":
                    self.state[k] = got
                fixes.append((t, k, got))
        return odometry, fixes

    def scan(self) -> None:
        """Every SCAN_S: the ROS graph's rigid bodies that no robot maps to (ros2_ready.scan_bodies),
        and once running, each cmd_vel's readers and writers (ros2_ready.watch_commands)."""
        now = time.monotonic()
        if now - self._scanned < SCAN_S:
            return
        self._scanned = now
        ready.scan_bodies(self)
        if self.started:
            ready.watch_commands(self)
        for kind in ("mocap", "odom"):  # each source's clock offset, the median over the robots, for the summary
            got = [o for k in range(len(self.ids)) if (o := ready.offset_s(self, k, kind)) is not None]
            if got:
                self.counts[f"ros_{kind}_offset_us"] = int(round(float(np.median(got)) * 1e6))

    def settle(self, timeout_s: float, stop: threading.Event, at_least_s: float) -> None:
        """Take what arrives and look at the graph until every robot is complete (ros2_ready)
        and at_least_s have passed since the node joined, or timeout_s; then once more, graph
        included, so what is judged is the newest."""
        end = time.monotonic() + timeout_s
        while not stop.is_set():
            self._drain()
            self.scan()
            now = time.monotonic()
            if (ready.complete(self) and now - self.joined >= at_least_s) or now > end:
                break
            stop.wait(0.02)  # polling the subscriptions and the graph (a start, or the doctor's look)
        self._drain()
        self._scanned = -math.inf
        self.scan()

    def wait_ready(self, timeout_s: float, stop: threading.Event) -> list[str]:
        """Wait until every robot has a fix, odometry and a base subscribed to its commands, and
        the graph has had discovery_s to show what else is on it (or timeout_s); then what keeps
        the run from starting, one line a problem (ros2_ready.problems): empty if nothing."""
        self.settle(timeout_s, stop, self.cfg.discovery_s)
        return ready.problems(self)

    def first_poses(self) -> np.ndarray:
        """Tick 0: the tracker's clock starts now; every track at its robot's newest fix."""
        self.t0_ns = time.time_ns()
        self.started = True
        self.heard_once[:] = [p.get_subscription_count() > 0 for p in self.cmd_pubs]
        now = time.monotonic()
        self.last_fix[:] = np.maximum(self.last_fix, now - 1e-3)
        self.last_odom[:] = np.maximum(self.last_odom, now - 1e-3)
        return np.where(np.isfinite(self.fix_pose), self.fix_pose, self.state)

    def observe(self, t_now: float):
        """What arrived since the last call: (odometry(t) -> (v, omega) arrays held at time t,
        fixes [(capture t, robot, body pose)] on the tracker's clock); the sensor watchdog and
        the contacts on the world's state, as of t_now."""
        prev_xy = self.state[:, :2].copy()
        t_prev = self.now_t
        odometry, fixes = self._drain()
        self.scan()
        self.now_t = t_now
        self._sensor_watch()
        if self.bodies.active:
            self.bodies.near_pairs(prev_xy)
            self.bodies.step(prev_xy, self.state[:, :2].copy(), t_prev, t_now)
            self.counts["contacts"] = self.bodies.count
            self.counts["contact_stops"] = int(self.bodies.crashed.sum())
        pending = self._odom_pending
        pending.extend(odometry)
        pending.sort(key=lambda s: s[0])
        held = self.odom_vw

        def at(t: float):
            """The twist each robot's odometry held at t; samples stamped later wait for the next tick."""
            used = 0
            while used < len(pending) and pending[used][0] <= t + 1e-9:
                _, k, v, om = pending[used]
                held[k] = (v, om)
                used += 1
            del pending[:used]
            return held[:, 0].copy(), held[:, 1].copy()
        return at, fixes

    def _sensor_watch(self) -> None:
        now = time.monotonic()
        timeout = self.cfg.sensor_timeout_s
        for k, rid in enumerate(self.ids):
            if self.lost[k]:
                continue
            what = [w for w, last in (("mocap fix", self.last_fix[k]), ("odometry", self.last_odom[k]))
                    if now - last > timeout]
            if what:
                self.counts["sensor_lost"] += 1
                self.lose(k, f"robot {rid} lost: no {' and no '.join(what)} for {timeout:g} s at t = {self.now_t:.2f} s")

    def lose(self, k: int, cause: str) -> None:
        """Robot k can no longer be seen or commanded safely: held at zero from now on, and under
        on_sensor_loss stop-all every robot with it (the run ends); a fault line says why."""
        self.lost[k] = True
        others = "; every robot stopped, the run ends" if self.cfg.on_sensor_loss == "stop-all" else ""
        self.faults.append(f"world: {cause}; stopped{others}")
        if self.cfg.on_sensor_loss == "stop-all":
            self.ended = True

    def held(self) -> np.ndarray:
        if self.ended:
            return np.ones(len(self.ids), bool)
        return self.lost | self.bodies.crashed

    # -- what goes out
    def _twist(self, v: float, om: float) -> bytes:
        """The command's CDR bytes, published as they are and recorded as they went out."""
        if self.cfg.cmd_type == "TwistStamped":
            sec, nsec = divmod(time.time_ns(), 1_000_000_000)
            return ros2_cdr.twist_stamped(sec, nsec, "base_link", float(v), float(om))
        return ros2_cdr.twist(float(v), float(om))

    def command(self, v, om, force: bool = False) -> None:
        """Each robot's held command to its base, now: a tick's. A robot whose base got this very
        command less than KEEPALIVE_S ago (its agent's answer, sent as it arrived) is skipped,
        unless forced (the stops): half the publishes of a run that keeps real time."""
        now = time.monotonic()
        for k in range(len(self.cmd_pubs)):
            vk, wk = float(v[k]), float(om[k])
            if not force and self._sent[k] == (vk, wk) and now - self._sent_at[k] < KEEPALIVE_S:
                continue
            self.command_one(k, vk, wk)

    def command_one(self, k: int, v: float, om: float) -> None:
        """One robot's command to its base now (a tick's, or an agent's answer as it arrives);
        NaN never reaches a motor."""
        v, om = (v if math.isfinite(v) else 0.0), (om if math.isfinite(om) else 0.0)
        data = self._twist(v, om)
        self.cmd_pubs[k].publish(data)
        self._sent[k], self._sent_at[k] = (v, om), time.monotonic()
        if self.record is not None:
            self.record(self.topics[self.ids[k]]["cmd"], self.cmd_type_name, data)
        self.counts["ros_cmd_sent"] += 1

    def after_views(self, t: float, ests) -> None:
        """The tick's work the agents do not wait for, once their views are out: fleet's fused
        poses on ROS 2, and the tick's ROS 2 input to the recording."""
        self.publish_estimates(t, ests)
        self._flush_records()

    def _flush_records(self) -> None:
        got, self._unrecorded = self._unrecorded, []
        for topic, type_name, data in got:
            self.record(topic, type_name, data)

    def publish_estimates(self, t: float, ests) -> None:
        """fleet's fused poses on the lab's ROS 2 network (PoseWithCovarianceStamped), to
        each topic somebody subscribes to (RViz, a logger; `ros2 topic echo` is one too)."""
        sec, nsec = divmod(self.t0_ns + int(round(t * 1e9)), 1_000_000_000)
        for k, e in enumerate(ests):
            pub = self.fused_pubs[k]
            if pub.get_subscription_count() == 0:  # 1.7 us: nobody listens, nothing to build
                continue
            cov = [0.0] * 36
            cov[14] = cov[21] = cov[28] = UNESTIMATED_VARIANCE  # z, roll, pitch: not estimated, not known
            for i, a in enumerate((0, 1, 5)):  # x, y, yaw of the 6x6 (x y z roll pitch yaw)
                for j, b in enumerate((0, 1, 5)):
                    cov[6 * a + b] = e.cov[3 * i + j]
            pub.publish(ros2_cdr.pose_with_covariance_stamped(sec, nsec, self.cfg.frame_id, e.x, e.y,
                                                              quaternion_of_yaw(e.theta), cov))

    def stop_all(self) -> None:
        """Zero velocity to every robot, stop_repeats times, each waited for until the bases
        acknowledged it (reliable QoS; a base that is gone acknowledges nothing: STOP_ACK_WAIT_S each).
        A stop with no base subscribed is acknowledged by nobody, whatever rclpy's wait says:
        once robots were commanded, the robots whose stop nobody received are a world fault
        (their own cmd_vel timeout is all that stops them), counted as ros_stops_unheard."""
        from rclpy.duration import Duration

        if not self.ctx.ok():
            return
        n = len(self.ids)
        unheard = [rid for rid, pub in zip(self.ids, self.cmd_pubs)
                   if rid not in self.stops_unheard and pub.get_subscription_count() == 0]
        if unheard and self.counts["ros_cmd_sent"] > 0:
            self.stops_unheard.update(unheard)
            self.counts["ros_stops_unheard"] = len(self.stops_unheard)
            self.faults.append(f"world: the stop reached no base of {', '.join(unheard)}: nothing subscribes to "
                               f"their cmd_vel (a driver gone?); only the bases' own cmd_vel timeout stops them")
        for _ in range(self.cfg.stop_repeats):
            self.command(np.zeros(n), np.zeros(n), force=True)
            for pub in self.cmd_pubs:
                try:
                    pub.wait_for_all_acked(Duration(seconds=STOP_ACK_WAIT_S))
                except Exception:  # noqa: BLE001 - the context is going: the next repeat or the base timeout
                    pass
        self.counts["ros_stops"] += 1

    def close(self) -> None:
        try:
            self.stop_all()  # first, whatever else fails
            self._flush_records()  # input a tick took but did not get to record (an error between)
        finally:
            import rclpy

            if self.ctx.ok():
                self.node.destroy_node()
                rclpy.shutdown(context=self.ctx)
