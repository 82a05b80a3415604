"""What SLAM adds to a ROS bag: ``/map`` at each optimisation and at the end, ``/path/slam``."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..io.rosbag_writer import RosbagWriter
from .grid import OccupancyGrid
from .slam import Optimization, Slam


def map_at(slam: Slam, optimization: Optimization) -> OccupancyGrid:
    """The occupancy grid as it was right after ``optimization``: the keyframes up to then at
    the poses it gave them."""
    grid = OccupancyGrid(slam.config.map_resolution, slam.config.max_lidar_range)
    for scan, pose in zip(slam.keyframe_scans(), optimization.keyframe_poses):
        grid.insert_scan(scan, pose)
    return grid


def write_slam(bag: RosbagWriter, slam: Slam, times: Any) -> None:
    """``/map`` after each pose-graph optimisation and the final map at the last scan's time,
    ``/path/slam`` (the final trajectory, a pose per scan at ``times``) at that time too."""
    t = np.asarray(times, dtype=np.float64)
    for opt in slam.optimizations():
        bag.grid(opt.time, map_at(slam, opt))
    end = float(t[-1])
    bag.grid(end, slam.occupancy_grid())
    bag.path("/path/slam", end, t, slam.trajectory(), bag.frames.map)


def write_log_rosbag(path: Any, log: Any, slam: Slam, *, odometry: bool = True) -> dict[str, int]:
    """A SLAM run on a recorded :class:`~lidar2d.io.LaserLog` as a ROS 2 bag folder (MCAP):
    ``/scan`` (REP 117 codes restored), ``/odom`` and ``/path/odometry`` when the run used
    odometry, ``/tf`` (``map -> odom`` from SLAM's online estimate; without odometry ``odom``
    is ``map`` and ``odom -> base_link`` is that estimate), ``/tf_static``, and what
    :func:`write_slam` writes. Returns the messages per topic."""
    from ..io.rosbag_writer import odom_in_map
    from ..se2 import compose

    t = log.times
    online = slam.online_trajectory()
    with RosbagWriter(path) as bag:
        bag.mount(float(t[0]), log.mount)
        bag.scans(
            t, log.ranges, log.angles, min_range=log.min_range, max_range=log.max_range,
            beam_times=log.beam_times, intensities=log.intensities, beam_status=log.beam_status,
        )
        if odometry and log.odometry is not None:
            om = odom_in_map(online, log.odometry)
            bag.odometry(t, log.odometry)
            bag.transforms(t, log.odometry, om)
            bag.path("/path/odometry", float(t[-1]), t, compose(om[0], log.odometry), bag.frames.map)
        else:
            bag.transforms(t, online, np.zeros_like(online))
        write_slam(bag, slam, t)
    return dict(bag.counts)
