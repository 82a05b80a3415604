"""Localization in a known map: global localization, tracking, recovery when kidnapped."""

from __future__ import annotations

from .config import LocalizerConfig
from .localizer import Localization, Localizer

__all__ = ["Localization", "Localizer", "LocalizerConfig"]
