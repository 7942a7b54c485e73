"""Experiment configuration: the pydantic models by section, and their resolution.

Every field carries its unit and default in ``Field(description=...)``; unknown keys are
refused everywhere (``extra="forbid"``). ``resolve`` draws seeded initial poses and fixes ids
and edges, so a resolved experiment is fully explicit and is what the recording stores as
``fleet.config``. One module a section: ``robots``, ``topology`` (and sensing), ``law`` (and
avoidance), ``criterion``, ``safety`` (and the arena), ``tracker`` (camera, odometry, clock,
agent, record, plots), ``world`` (the ROS 2 side) and ``experiment``, which ties them;
``base`` holds what they share. Reading files and metadata records: fleet.config_io.
"""

from fleet.config.base import (BODY_RADIUS, MAX_ANGLE, MAX_CONFIG_BYTES, MAX_COORD, MAX_TICKS, Angle, Coord,
                               Strict)
from fleet.config.criterion import Criterion
from fleet.config.experiment import Experiment, circle_capacity, resolve, safe_distance
from fleet.config.law import FUNCTION_PATTERN, LAWS, SIM_ONLY_LAWS, Avoidance, Law, LawParam
from fleet.config.robots import PoseSpec, RandomInit, Robots, check_fits, draw_poses
from fleet.config.safety import Arena, Safety, check_arena
from fleet.config.topology import Sensing, Topology
from fleet.config.tracker import VIEW_ABOVE_DEGREE, Agent, Camera, Clock, Noise, Odometry, Plots, Record, Tracker
from fleet.config.world import ROS_DOMAIN_MAX, ROS_TOPIC, Ros2, Ros2Robot, Ros2Topics, World

__all__ = ["BODY_RADIUS", "MAX_ANGLE", "MAX_CONFIG_BYTES", "MAX_COORD", "MAX_TICKS", "Angle", "Coord", "Strict",
           "Criterion", "Experiment", "circle_capacity", "resolve", "safe_distance", "FUNCTION_PATTERN", "LAWS",
           "SIM_ONLY_LAWS", "Avoidance", "Law", "LawParam", "PoseSpec", "RandomInit", "Robots", "check_fits",
           "draw_poses", "Arena", "Safety", "check_arena", "Sensing", "Topology", "VIEW_ABOVE_DEGREE", "Agent",
           "Camera", "Clock", "Noise", "Odometry", "Plots", "Record", "Tracker", "ROS_DOMAIN_MAX", "ROS_TOPIC",
           "Ros2", "Ros2Robot", "Ros2Topics", "World"]
