"""Readers and writers of real laser logs and trajectories; every reader returns a LaserLog."""

from __future__ import annotations

from .auto import read_log
from .breezyslam import read_breezyslam
from .carmen import carmen_flaser_angles, read_carmen, sick_interlaced_beam_times
from .dpslam import read_dpslam
from .laserlog import LaserLog
from .odometry import OdometryCheck, check_odometry
from .rosbag import read_rosbag
from .tum import read_tum, tum_has_clock, write_tum

__all__ = [
    "LaserLog",
    "OdometryCheck",
    "carmen_flaser_angles",
    "check_odometry",
    "read_breezyslam",
    "read_carmen",
    "read_dpslam",
    "read_log",
    "read_rosbag",
    "read_tum",
    "sick_interlaced_beam_times",
    "tum_has_clock",
    "write_tum",
]
