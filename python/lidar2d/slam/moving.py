"""Points of moving objects for :class:`~lidar2d.Slam`, found by the free space scans saw.

A scan's returns say that the space in front of them was empty when it was taken. A point of
a new scan that lies where a recent keyframe saw through is something that moved in (a
walker): it is left out of registration and of the map. A point of a keyframe in the local
map that a new keyframe sees through has moved away since: it leaves the local map, the
loop-closure submaps and the occupancy grid. A walker standing still is static for as long
as it stands; its points go once a later keyframe sees the space empty.

Why free space and not the tracker: the mission runs SLAM over the whole log before
perception, and the tracker needs SLAM's poses to tell moving from static; free space needs
only the scans and the poses SLAM already has, works for any object (a door, a cart), and
its evidence (a beam passed through) does not depend on a classifier.

The test itself runs in the core (``localmap`` and ``visibility``): the nearest return among
a few neighbouring beams, so that points beside a depth edge are never taken for free space.
A new scan's points are tested there too, within its registration (``frontend``); this class
keeps the keyframes' free space and what it removed from them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import _core
from ..scan import Scan
from .config import MovingPointsConfig

IntArray = NDArray[np.int64]


class MovingPoints:
    """The free space of a SLAM run's keyframes and the moving points it reveals.

    Args:
        config: the settings.
        keyframes: the keyframes' points (the local map's store); moving points are removed
            from it.
        local_map_keyframes: how many of the last keyframes form the local map (those are
            cleared by each new keyframe's free space).
    """

    def __init__(self, config: MovingPointsConfig, keyframes: _core.LocalMapCore, local_map_keyframes: int) -> None:
        self.config = config
        self._keyframes = keyframes
        self._window = local_map_keyframes
        self._beams: list[IntArray] = []  # per keyframe: the beam of each point in the map
        self._dropped: list[IntArray] = []  # per keyframe: beams found moving
        self.dropped = 0
        """Points of keyframes removed from the map so far."""

    def add_keyframe(self, scan: Scan, beams: IntArray) -> bool:
        """The keyframe just added to the local map store holds the points of ``scan``'s
        ``beams``: its free space clears the moving points of the local map's other
        keyframes. True if any point was removed."""
        cfg = self.config
        k = len(self._beams)
        self._beams.append(beams)
        self._dropped.append(np.zeros(0, dtype=np.int64))
        if not cfg.enabled:
            return False
        ranges = np.where(scan.ranges >= scan.min_range, scan.ranges, np.inf)
        mount = scan.mount.tolist()
        self._keyframes.set_view(k, scan.angles, ranges, cfg.window, (mount[0], mount[1], mount[2]))
        removed = self._keyframes.clear_seen_by(k, max(0, k - self._window + 1), k, cfg.margin)
        for j, gone in removed:
            self._dropped[j] = np.concatenate([self._dropped[j], self._beams[j][gone]])
            self._beams[j] = self._beams[j][~gone]
            self.dropped += int(np.count_nonzero(gone))
        return bool(removed)

    def mapped(self, k: int, scan: Scan) -> Scan:
        """Keyframe ``k``'s ``scan`` as the occupancy grid takes it: its moving beams become
        beams without a return."""
        dropped = self._dropped[k] if k < len(self._dropped) else None
        if dropped is None or dropped.size == 0:
            return scan
        ranges = scan.ranges.copy()
        ranges[dropped] = np.inf
        return Scan(
            ranges,
            scan.angles,
            scan.time,
            scan.max_range,
            scan.min_range,
            mount=scan.mount,
            beam_times=scan.beam_times,
        )
