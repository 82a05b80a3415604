"""LIDAR presets of real 2D scanners, for :func:`~lidar2d.sim.generate_scenario` and for
scenarios of one's own (``Scenario.from_dict({..., "lidar": {...}})`` or TOML).

Beams, field of view, range limits and sweep timing follow the makers' datasheets; range
noise is the datasheet's statistical error (1 sigma) where it gives one, else its accuracy
read as about 1 sigma. Dropout (the share of beams without a return on ordinary indoor
surfaces: dark, glossy or at grazing incidence) is not a datasheet figure; it is our
estimate, larger for the cheap triangulation and phase scanners. ``docs/scenario.md`` has
the table.

Sweep timing: a rotating scanner measures its beams one after the other, ``time_increment``
apart (ROS ``LaserScan.time_increment`` = scan period / steps per turn). The ``"paper"``
sensor is the paper's idealised one (MATLAB's ``rangeSensor``): every beam at once.
"""

from __future__ import annotations

import math
from types import MappingProxyType

from .scenario import LidarSpec

_DEG = math.pi / 180

SENSORS: MappingProxyType[str, LidarSpec] = MappingProxyType(
    {
        # The paper's sensor and the paper scene's: 720 beams over a full turn, 18 m.
        "paper": LidarSpec(beams=720, fov=2 * math.pi, max_range=18.0, range_noise=0.01),
        # SICK LMS1xx (LMS111/151) at 50 Hz: 0.5 deg over 270 deg, 0.5-20 m, statistical
        # error 12 mm; one turn in 20 ms = 720 steps.
        "sick-lms1xx": LidarSpec(
            beams=541, fov=270 * _DEG, max_range=20.0, min_range=0.5, range_noise=0.012,
            dropout=0.002, time_increment=0.020 / 720,
        ),
        # Hokuyo UTM-30LX: steps 0-1080 of 1440 per turn (270 deg, 0.25 deg), 0.1-30 m,
        # +-30 mm up to 10 m; 25 ms per turn.
        "hokuyo-utm30lx": LidarSpec(
            beams=1081, fov=270 * _DEG, max_range=30.0, min_range=0.1, range_noise=0.015,
            dropout=0.005, time_increment=0.025 / 1440,
        ),
        # Hokuyo URG-04LX: steps 44-725 of 1024 per turn (682 beams over 240 deg), 0.02-5.6 m,
        # +-10 mm below 1 m and 1 % beyond; 600 rpm (100 ms per turn).
        "hokuyo-urg04lx": LidarSpec(
            beams=682, fov=682 / 1024 * 2 * math.pi, max_range=5.6, min_range=0.02, range_noise=0.015,
            dropout=0.02, time_increment=0.100 / 1024,
        ),
        # Slamtec RPLIDAR A2 (A2M8) at 10 Hz and 8000 samples/s: 800 beams over 360 deg
        # (0.45 deg), 0.15-12 m, resolution under 1 % of the distance.
        "rplidar-a2": LidarSpec(
            beams=800, fov=2 * math.pi, max_range=12.0, min_range=0.15, range_noise=0.02,
            dropout=0.02, time_increment=0.100 / 800,
        ),
    }
)
"""The sensor presets by name (read-only): ``"paper"``, ``"sick-lms1xx"``,
``"hokuyo-utm30lx"``, ``"hokuyo-urg04lx"``, ``"rplidar-a2"``. Values are
:class:`~lidar2d.sim.scenario.LidarSpec` (mount at the robot's point C)."""

__all__ = ["SENSORS"]
