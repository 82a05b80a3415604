"""Settings of the fitted shape classifier, validated once and shared by every frame."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import finite, integer
from ..errors import InvalidInputError


@dataclass(frozen=True)
class ClassifierConfig:
    """Settings of the fitted classifier (:func:`~lidar2d.classify` with ``method="fit"``),
    used whole by :func:`~lidar2d.classify` and by every frame of
    :func:`~lidar2d.run_perception`. Validated when built; frozen.

    The residual tolerance of a fit, ``2 * range_noise + 5 mm``, is derived: two noise
    standard deviations (an RMS over a few points scatters around the noise level) plus what
    noise does not explain (beams sample a curved outline as a polygon; fits on few points
    are biased).

    Attributes:
        range_noise: range noise standard deviation of the sensor (m), >= 0.
        max_box_side: largest box side (m) expected, > 0; sides up to 15 % longer are
            accepted (the end-point correction and noise lengthen the largest box's faces).
        max_radius: largest circle radius (m) expected, > 0.
        min_box_side: smallest box side (m) expected, >= 0; smaller straight or L-shaped
            pieces are circles seen by few beams, or bits of wall. 0.3 m: the generated
            suite's clutter scenes hold boxes from 0.3 m, which 0.4 left circles (clutter
            class accuracy 91.7 -> 95.0 %); 0.2 makes walkers' arcs boxes.
        square: how a box's two sides are reported. ``None`` (the default): the measured
            length and width of a box seen by two faces, each to a measured end (see
            ``measured_end_gap``); otherwise, as for a box seen by one face, both sides are
            the longer side seen (the paper's square obstacles) and the view is partial
            (:attr:`~lidar2d.Detection.partial`: one face counted, its size a lower bound).
            ``True``: boxes are squares (the paper's obstacles): both sides are always the
            longer side seen, so a face cut short by occlusion or sparse grazing returns
            does not shrink the box. ``False`` fits rectangles: a two-face view reports
            both measured sides, even where a face's end was not measured; the hidden side
            of a one-face view is unknown and taken as square.
        measured_end_gap: largest gap (m), >= 0, between a face's last return and the point
            where the next beam would meet the face's line, for that face's end to count as
            measured (``square=None``): the true end lies somewhere in that gap, and
            the end-point correction puts it in the middle, so the side's error is at most
            half the gap. 10 cm (at most 5 cm of error, 2.5 cm on average) passes faces
            seen at a reasonable incidence and refuses grazing faces and spurious second
            faces of a few returns where a face meets the wall or a corner.
        free_end_margin: depth jump (m), > 0, beyond a cluster's end beam that makes the end
            free (:func:`~lidar2d.perception.clustering.free_ends`), for the pipeline; 10 cm
            is well above the range noise and below the gap between an object and the wall
            behind it.
        dropout_beams: longest run of missing beams (dropouts) bridged inside one surface,
            >= 0; real sensors lose 1-2 % of beams, mostly singly, and three in a row is
            already rare, while a gap of more beams is where one object ends.
        spacing_ratio: consecutive returns ``k`` missing beams apart stay in one cluster
            when their distance is at most ``(k + 1) * spacing_ratio`` times the spacing of
            the returns beside them (plus three noise deviations), >= 0: a surface keeps its
            own spacing whatever the range and the incidence, so a grazing or far wall
            sparser than the clustering distance stays whole; 1.5 allows the spacing's growth
            along a grazing wall (a few percent per beam) with a wide margin, far below the
            jump from a walker to the wall behind it. 0 turns these links off. Links extend
            clusters of at least ``min_size`` returns; a chain of sparser parts is kept only
            when it is longer than any box (``1.15 * max_box_side``): a far wall seen at
            grazing incidence, where every return is its own part.
        split_occluders: whether the pipeline gives its own cluster to a stretch of a
            cluster seen in front of the rest of it, before the links along the scan:
            consecutive returns whose next return beyond each end is absent (more than
            ``dropout_beams`` missing) or a depth jump, farther in range by more than
            ``free_end_margin`` and farther away than the clustering distance. A walker
            within the clustering distance (0.15 m) of a wall or a post is joined to it by
            one Euclidean link elsewhere, though in scan order it stands in front of it; an
            object's own limb seen at grazing incidence steps away by less. The point
            clustering itself (:func:`~lidar2d.euclidean_clusters`) is unchanged. On the
            generated suite: all-40 class accuracy 96.5 -> 98 % (see
            docs/notes/2026-12-17-office.md).
        split_corners: whether the pipeline cuts a cluster where its outline turns away
            from the sensor (an inside corner, where two surfaces meet) next to a corner
            that turns towards it (a box's corner), after the links along the scan: a desk
            5 cm from a wall is within the clustering distance of it, and its side and
            front face then leave the wall as one piece. A convex object's outline never
            turns away, and a room's corner or a wall piece between a corner and a doorway
            has no box corner beside it, so they stay whole. Corners are those of the
            outline simplified at ``4 * range_noise + 1 cm`` (Douglas-Peucker), with legs of
            at least 0.15 m and three returns turning by at least 30 degrees. On the
            generated suite: office MOTA 0.797 -> 0.860 (see
            docs/notes/2026-12-17-office.md).
        track_class_hits: matches after which a confirmed track's class (its majority) and
            size replace a frame's square-or-circle call for the detection matched to it,
            and a box track's measured length and width replace a whole box detection's
            (:func:`~lidar2d.perception.tracking.with_track_classes`), >= 0 (0: off); ten
            frames (1 s) is where the majority has settled: on seed 0 of clutter, hall and
            room it gains 1-2 points of class accuracy and loses none on the paper scene.
        map_share: share of a cluster's points, in (0, 1], that must lie on one mapped
            structure for the map to relabel it (:func:`~lidar2d.perception.static_map.label_with_map`);
            0.6 lets a wall piece keep a few points off the map (noise, an end beam in the
            next cell) while a walker passing by a wall, whose points lie in cleared cells,
            stays off it.
    """

    range_noise: float = 0.01
    max_box_side: float = 1.5
    max_radius: float = 0.5
    min_box_side: float = 0.3
    square: bool | None = None
    measured_end_gap: float = 0.1
    free_end_margin: float = 0.1
    dropout_beams: int = 3
    spacing_ratio: float = 1.5
    split_occluders: bool = True
    split_corners: bool = True
    track_class_hits: int = 10
    map_share: float = 0.6

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: store the validated values
        set_(self, "range_noise", finite(self.range_noise, "range_noise", nonnegative=True))
        set_(self, "max_box_side", finite(self.max_box_side, "max_box_side", positive=True))
        set_(self, "max_radius", finite(self.max_radius, "max_radius", positive=True))
        set_(self, "min_box_side", finite(self.min_box_side, "min_box_side", nonnegative=True))
        if self.square is not None and not isinstance(self.square, (bool, np.bool_)):
            raise InvalidInputError(f"square must be True, False or None, got {self.square!r}")
        set_(self, "square", None if self.square is None else bool(self.square))
        set_(self, "measured_end_gap", finite(self.measured_end_gap, "measured_end_gap", nonnegative=True))
        set_(self, "free_end_margin", finite(self.free_end_margin, "free_end_margin", positive=True))
        set_(self, "dropout_beams", integer(self.dropout_beams, "dropout_beams", minimum=0))
        set_(self, "spacing_ratio", finite(self.spacing_ratio, "spacing_ratio", nonnegative=True))
        if not isinstance(self.split_occluders, (bool, np.bool_)):
            raise InvalidInputError(f"split_occluders must be True or False, got {self.split_occluders!r}")
        set_(self, "split_occluders", bool(self.split_occluders))
        if not isinstance(self.split_corners, (bool, np.bool_)):
            raise InvalidInputError(f"split_corners must be True or False, got {self.split_corners!r}")
        set_(self, "split_corners", bool(self.split_corners))
        set_(self, "track_class_hits", integer(self.track_class_hits, "track_class_hits", minimum=0))
        set_(self, "map_share", finite(self.map_share, "map_share", positive=True))
        if self.map_share > 1:
            raise InvalidInputError(f"map_share must be in (0, 1], got {self.map_share}")

    def replace(self, **changes: Any) -> ClassifierConfig:
        """A copy with ``changes`` applied (validated again); ``None`` values are ignored."""
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            raise InvalidInputError(f"unknown ClassifierConfig settings {unknown}")
        given = {k: v for k, v in changes.items() if v is not None}
        return dataclasses.replace(self, **given) if given else self
