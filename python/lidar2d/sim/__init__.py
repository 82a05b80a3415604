"""Simulation: the world, the 2D LIDAR, the paper's robot and pedestrians, scenarios, and
the sensor presets of :data:`SENSORS`."""

from .sensors import SENSORS

__all__ = ["SENSORS"]
