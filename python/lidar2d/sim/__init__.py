"""Simulation: the world, the 2D LIDAR, the paper's robot and pedestrians, scenarios, and
generated scenarios of five kinds seen by the sensors of :data:`SENSORS`."""

from .generate import DEFAULT_FRAMES, ODOMETRY, generate_scenario
from .layouts import KINDS
from .sensors import SENSORS

__all__ = ["DEFAULT_FRAMES", "KINDS", "ODOMETRY", "SENSORS", "generate_scenario"]
