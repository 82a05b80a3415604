"""The paper's experiment end to end: :func:`run_mission` and its outputs."""

from .run import MissionResult, run_mission

__all__ = ["MissionResult", "run_mission"]
