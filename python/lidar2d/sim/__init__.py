"""Simulation: the world, the 2D LIDAR, the paper's robot and pedestrians, scenarios."""
