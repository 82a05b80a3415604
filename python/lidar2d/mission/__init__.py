"""The paper's experiment end to end: :func:`run_mission` computes a :class:`MissionResult`
(:mod:`.run`, :mod:`.result`), :mod:`.figures` draws it and :mod:`.outputs` writes it."""

from .result import MissionResult
from .run import run_mission

__all__ = ["MissionResult", "run_mission"]
