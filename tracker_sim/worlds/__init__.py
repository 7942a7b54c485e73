"""Worlds: where the robots are and what their sensors say (docs/design.md, Worlds).

The tracker (tracker_sim.core: EKF per robot, gating, re-acquisition, the watchdog) talks to
one world through a small surface, so nothing above it (agents, keys, ACL, verdict, recording
layout) can tell which world it runs in:

- ``state`` (n, 3): the best true poses the world has (the plant in ``sim``; in ``ros2`` the
  test world's ground truth topic when configured, else the mocap fixes in the body frame);
  ``truth_source`` says which. ``bodies``: contacts judged on that state.
- ``held()``: robots the world holds still whatever their command (a contact stop, a lost
  sensor).
- sim (``live = False``): ``move`` integrates one substep of the plant under the commands,
  ``sense`` returns that substep's odometry (v, omega measured) and the camera frames that
  arrived (capture time, robots, fixes).
- ros2 (``live = True``): ``command`` sends the held commands to the robots, ``observe``
  returns what arrived since the last call (odometry samples and fixes, stamped with their
  capture time on the tracker's clock); ``after_views`` does what no agent waits for, once
  the tick's views are out (the fused poses to ROS 2, the tick's ROS 2 input to the
  recording); ``stop_all`` commands zero to every robot, more than once; ``close`` ends its
  ROS 2 node.

``sim`` is fleet's emulator (tracker_sim.worlds.sim); ``ros2`` a lab's robots and mocap over
rclpy (tracker_sim.worlds.ros2, imported only when chosen: the base install has no ROS). They
are one table by name (WORLDS), as the experiment's ``world.kind`` names them.
"""

from __future__ import annotations

import importlib

# the worlds by the name an experiment gives (world.kind): each module's class takes
# (exp, counts, log) and offers the surface above; a module is imported only when chosen
WORLDS = {
    "sim": ("tracker_sim.worlds.sim", "SimWorld"),
    "ros2": ("tracker_sim.worlds.ros2", "Ros2World"),  # rclpy: the [ros2] extra
}


def make_world(exp, counts: dict, log=None):
    """The world the experiment asks for (exp resolved)."""
    module, name = WORLDS[exp.world.kind]
    return getattr(importlib.import_module(module), name)(exp, counts, log)
