"""Keeping DDS on one machine (pure: files and environment, no ROS import).

DDS discovers its peers by multicast on every interface unless told otherwise: one
unconfined rclpy process sends discovery packets out of every network interface. A
``loopback`` ROS 2 side (tests, a rehearsal on the test world) runs with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a Fast DDS profile whose only transport is UDPv4
on 127.0.0.1, the builtin transports (shared memory, every interface) off and 127.0.0.1 as the
initial peer. A lab opens it to its network with ``world.ros2.network: system``, which leaves
the environment as the lab set it (README, Real robots).
"""

from __future__ import annotations

import os
from pathlib import Path

PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>fleet_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      <maxInitialPeersRange>32</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="fleet_loopback_only" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>fleet_loopback</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
        </discovery_config>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
"""


def profile_path(folder: str | os.PathLike | None = None) -> Path:
    """Write the loopback profile (once) and return its path: in folder, or in a per-user
    folder under the temporary directory."""
    import tempfile

    folder = Path(folder) if folder is not None else Path(tempfile.gettempdir()) / f"fleet-dds-{os.getuid()}"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "fastdds-loopback.xml"
    if not path.exists() or path.read_text() != PROFILE:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(PROFILE)
        tmp.replace(path)
    return path


def loopback_env(folder=None) -> dict[str, str]:
    """The environment that confines every ROS 2 (Fast DDS) process started with it to loopback."""
    return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "FASTDDS_DEFAULT_PROFILES_FILE": str(profile_path(folder)),
            "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}


def confine(network: str, folder=None) -> None:
    """Set this process's environment for its ROS 2 side before rclpy starts (loopback), or
    leave the lab's as it is (system)."""
    if network == "loopback":
        os.environ.update(loopback_env(folder))
        os.environ.pop("ROS_STATIC_PEERS", None)


def missing_rmw() -> str | None:
    """The RMW_IMPLEMENTATION this process names when no library of it can be found (rcl would
    exit the process with code 102 as rclpy loads, past any handler); None when it is unset or
    found beside this Python's packages, on LD_LIBRARY_PATH or under AMENT_PREFIX_PATH."""
    import sys

    rmw = os.environ.get("RMW_IMPLEMENTATION", "").strip()
    if not rmw:
        return None
    dirs = [Path(sys.prefix) / "lib", *(Path(d) for d in os.environ.get("LD_LIBRARY_PATH", "").split(":") if d),
            *(Path(d) / "lib" for d in os.environ.get("AMENT_PREFIX_PATH", "").split(":") if d)]
    return None if any((d / f"lib{rmw}.so").exists() for d in dirs) else rmw
