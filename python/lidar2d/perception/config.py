"""Settings of the fitted shape classifier, validated once and shared by every frame."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from .._validate import finite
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
            pieces are circles seen by few beams, or bits of wall.
        square: boxes are squares (the paper's obstacles): both sides are the longer side
            seen, so a face cut short by occlusion or sparse grazing returns does not shrink
            the box. ``False`` fits rectangles, whose hidden side is unknown from one face.
        free_end_margin: depth jump (m), > 0, beyond a cluster's end beam that makes the end
            free (:func:`~lidar2d.perception.clustering.free_ends`), for the pipeline; 10 cm
            is well above the range noise and below the gap between an object and the wall
            behind it.
    """

    range_noise: float = 0.01
    max_box_side: float = 1.5
    max_radius: float = 0.5
    min_box_side: float = 0.4
    square: bool = True
    free_end_margin: float = 0.1

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: store the validated values
        set_(self, "range_noise", finite(self.range_noise, "range_noise", nonnegative=True))
        set_(self, "max_box_side", finite(self.max_box_side, "max_box_side", positive=True))
        set_(self, "max_radius", finite(self.max_radius, "max_radius", positive=True))
        set_(self, "min_box_side", finite(self.min_box_side, "min_box_side", nonnegative=True))
        set_(self, "square", bool(self.square))
        set_(self, "free_end_margin", finite(self.free_end_margin, "free_end_margin", positive=True))

    def replace(self, **changes: Any) -> ClassifierConfig:
        """A copy with ``changes`` applied (validated again); ``None`` values are ignored."""
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            raise InvalidInputError(f"unknown ClassifierConfig settings {unknown}")
        given = {k: v for k, v in changes.items() if v is not None}
        return dataclasses.replace(self, **given) if given else self
