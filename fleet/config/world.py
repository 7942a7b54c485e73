"""Where poses come from and commands go: fleet's emulator, or a lab's ROS 2 robots and
mocap (docs/ros2.md)."""

from __future__ import annotations

import re
from typing import Literal

from pydantic import Field, field_validator, model_validator

from fleet.config.base import Strict


ROS_TOPIC = r"^/?[A-Za-z_~{][A-Za-z0-9_/{}]*$"  # a ROS 2 topic name, with {id} placeholders
ROS_DOMAIN_MAX = 232  # ROS 2 domain ids a Fast DDS participant can take on Linux (0..232)
STOP_ACK_WAIT_S = 0.2  # how long a stop waits for one base to acknowledge one zero (a base gone never does)


def _topic(value: str, what: str, needs_id: bool) -> str:
    """A ROS 2 topic name (with {id} where one topic a robot is needed), or ValueError."""
    if not re.match(ROS_TOPIC, value) or "//" in value or value.endswith("/"):
        raise ValueError(f"{what} {value!r} is not a ROS 2 topic name")
    if needs_id and "{id}" not in value:
        raise ValueError(f"{what} {value!r} must contain {{id}} (one topic per robot)")
    rest = value.replace("{id}", "")
    if "{" in rest or "}" in rest:
        raise ValueError(f"{what} {value!r}: the only placeholder is {{id}}")
    return value


class Ros2Topics(Strict):
    """Per-robot topic templates; {id} is the robot's id (or its mocap name, for mocap)."""

    cmd: str = Field("/{id}/cmd_vel", description="commands out (Twist or TwistStamped: ros2.cmd_type)")
    odom: str = Field("/{id}/odom", description="nav_msgs/Odometry in: the base's wheel odometry")
    mocap: str = Field("/vrpn_mocap/{id}/pose", description="geometry_msgs/PoseStamped in, one per rigid body "
                                                          "(vrpn_mocap's naming); {id} is the mocap name")
    truth: str | None = Field(None, description="geometry_msgs/PoseStamped ground truth (the test world's; a lab "
                                                "has none): judged on it when given, on the mocap fixes otherwise")
    fused: str = Field("/fleet/{id}/pose", description="out: fleet's fused pose as PoseWithCovarianceStamped")

    @model_validator(mode="after")
    def _names(self):
        for what in ("cmd", "odom", "mocap", "truth", "fused"):
            value = getattr(self, what)
            if value is not None:
                _topic(value, f"topics.{what}", needs_id=True)
        return self


class Ros2Robot(Strict):
    """One robot's entries where they differ from the templates."""

    mocap_name: str | None = Field(None, max_length=128, description="its rigid body's name in the mocap "
                                                                     "(default: the robot id)")
    cmd: str | None = Field(None, description="its command topic (default: topics.cmd)")
    odom: str | None = Field(None, description="its odometry topic (default: topics.odom)")
    mocap: str | None = Field(None, description="its mocap topic (default: topics.mocap with its mocap name)")
    offset: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="where the marker frame sits in the body frame: dx, dy [m], dyaw [deg] "
                                     "(the fix is the marker's pose; the body's is fused)")

    @model_validator(mode="after")
    def _names(self):
        if self.mocap_name is not None and not re.match(r"^[A-Za-z0-9_]+$", self.mocap_name):
            raise ValueError(f"mocap_name {self.mocap_name!r} must be letters, digits and _ (a topic name part)")
        for what in ("cmd", "odom", "mocap"):
            value = getattr(self, what)
            if value is not None:
                _topic(value, what, needs_id=False)
        dx, dy, dyaw = self.offset
        if not (abs(dx) <= 10 and abs(dy) <= 10 and abs(dyaw) <= 360):
            raise ValueError("offset: |dx|, |dy| <= 10 m and |dyaw| <= 360 deg")
        return self


class Ros2(Strict):
    """A lab's ROS 2 robots and mocap (tracker_sim.worlds.ros2; README, Real robots)."""

    domain_id: int = Field(0, ge=0, le=ROS_DOMAIN_MAX, description="ROS_DOMAIN_ID of fleet's ROS 2 node")
    network: Literal["loopback", "system"] = Field(
        "loopback", description="loopback: DDS confined to 127.0.0.1 (rehearsal on one machine, tests); "
                                "system: the lab's own DDS set-up (its environment, FASTDDS_* and ROS_* variables)")
    cmd_type: Literal["Twist", "TwistStamped"] = Field("Twist", description="the bases' cmd_vel message type")
    frame_id: str = Field("world", max_length=128, description="the mocap's frame: fixes in any other frame are "
                                                               "dropped and counted")
    topics: Ros2Topics = Ros2Topics()
    robots: dict[str, Ros2Robot] = Field(default_factory=dict, description="per-robot overrides, by robot id")
    fix_sigma_xy: float = Field(0.005, gt=0, le=1.0, description="the mocap fix's position noise the EKF assumes [m]")
    fix_sigma_theta_deg: float = Field(2.0, gt=0, le=90.0, description="its heading noise [deg]")
    odom_sigma_v: float = Field(0.02, gt=0, le=10.0, description="odometry speed noise the EKF assumes [m/s]")
    odom_sigma_omega: float = Field(0.1, gt=0, le=100.0, description="odometry turn-rate noise [rad/s]")
    max_fix_age_s: float = Field(0.5, gt=0, le=5.0, description="a fix captured longer ago than this is dropped "
                                                                "(and the EKF keeps this much history) [s]")
    future_s: float = Field(0.05, ge=0, le=1.0, description="a stamp further than this in the future (clock "
                                                            "skew) is dropped [s]")
    sensor_timeout_s: float = Field(1.0, gt=0, le=60.0, description="a robot with no odometry or no fix for this "
                                                                   "long is a fault: it is stopped [s]")
    on_sensor_loss: Literal["stop-all", "stop-robot"] = Field(
        "stop-all", description="a lost robot stops; stop-all: the others too, and the run ends (failed); "
                                "stop-robot: the others go on (the run still fails)")
    start_timeout_s: float = Field(10.0, gt=0, le=600.0, description="wait this long for every robot's first fix "
                                                                    "and odometry [s]")
    discovery_s: float = Field(2.0, gt=0, le=60.0, description="the start judges the ROS graph (a base on each "
                                                              "cmd_vel, no other publisher there) no sooner than "
                                                              "this after fleet's node joined it: DDS discovery [s]")
    max_clock_ahead_s: float = Field(0.01, ge=0, le=1.0, description="a source whose stamps run ahead of this "
                                                                    "host's clock by more (its median, stamp against "
                                                                    "receipt) keeps the run from starting [s]")
    max_clock_behind_s: float = Field(0.25, gt=0, le=5.0, description="the same, behind this host's clock (skew "
                                                                     "and transport delay together) [s]")
    max_tilt_deg: float = Field(30.0, gt=0, le=90.0, description="a fix whose body z is further than this from "
                                                                "the mocap's z is refused (a Y-up mocap) [deg]")
    stop_repeats: int = Field(3, ge=2, le=100, description="zero velocity is sent this many times at every stop")

    def stop_s(self, robots: int) -> float:
        """The longest the tracker's stop may take sending the zeros: every repeat waits for
        every base's acknowledgement, up to STOP_ACK_WAIT_S each."""
        return self.stop_repeats * robots * STOP_ACK_WAIT_S

    @field_validator("frame_id")
    @classmethod
    def _frame(cls, v):
        if not v or not re.match(r"^[A-Za-z0-9_/]+$", v):
            raise ValueError(f"frame_id {v!r} must be letters, digits, _ and /")
        if v.startswith("/"):
            raise ValueError(f"frame_id {v!r} must not start with / (tf2 refuses such frame ids: {v.lstrip('/')!r})")
        return v

    def bad_topic(self, ids) -> str | None:
        """The first topic a robot's id or mocap name makes that is not a ROS 2 name (a token
        starting with a digit, a '-'), said with what to change; None if every one is."""
        for rid in ids:
            r = self.robots.get(rid)
            name = (r.mocap_name if r is not None else None) or rid
            for what, template, given, put in (("cmd", self.topics.cmd, r and r.cmd, rid),
                                                ("odom", self.topics.odom, r and r.odom, rid),
                                                ("mocap", self.topics.mocap, r and r.mocap, name)):
                topic = given or template.replace("{id}", put)
                tokens = [t for t in topic.lstrip("~/").split("/")]
                if not all(re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", t) for t in tokens):
                    cause = (f"mocap_name {put!r}" if what == "mocap" and put != rid else f"robot id {rid!r}")
                    return (f"{cause} makes the {what} topic {topic!r}, which is not a ROS 2 topic name (each "
                            f"part starts with a letter or _ and holds letters, digits and _ only): rename it, or "
                            f"give world.ros2.robots.{rid}.{what}")
        return None


class World(Strict):
    """Where the poses come from and where the commands go (docs/design.md, Worlds)."""

    kind: Literal["sim", "ros2"] = Field("sim", description="sim: fleet's emulator (plant, camera, odometry); "
                                                           "ros2: a lab's robots and mocap over ROS 2")
    ros2: Ros2 | None = Field(None, description="the ROS 2 side (kind ros2; defaults when left out)")

    @model_validator(mode="after")
    def _kind(self):
        if self.kind == "sim" and self.ros2 is not None:
            raise ValueError("world.ros2 given with kind sim; use kind: ros2")
        if self.kind == "ros2" and self.ros2 is None:
            return self.model_copy(update={"ros2": Ros2()})
        return self
