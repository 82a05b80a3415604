"""SLAM: scan matching, loop closure, pose-graph optimization and occupancy grids."""
