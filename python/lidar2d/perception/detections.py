"""What a frame's perception produces: :class:`Detection` records and :class:`Detections`,
one frame's detections as arrays (what the Rust core computes) and as records."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray
from ..errors import InvalidInputError
from ._records import RecordArrays

Kind = Literal["wall", "square", "circle", "empty"]
KINDS: tuple[Kind, ...] = ("wall", "square", "circle", "empty")


@dataclass(frozen=True)
class Detection:
    """One classified cluster.

    Attributes:
        kind: ``"wall"``, ``"square"`` (a box), ``"circle"`` or ``"empty"`` (no points).
        center: ``(2,)`` centre (m) in ``frame``: wall segment midpoint, box centre, circle
            centre.
        size: wall ``(length,)``; box ``(width, height, angle)`` (m, m, rad; ``width`` along
            ``angle``); circle ``(radius,)``, all in m.
        n_points: points in the cluster.
        residual: RMS distance (m) of the points to the chosen shape (0 when not fitted).
        frame: the frame of ``center`` and ``angle`` (``"sensor"``, ``"robot"``, ``"world"``).
        label: the cluster label the detection comes from.
        angle: direction (rad) of a wall or of a box's first side, NaN for circles.
        occluded: an end of the cluster's outline is hidden behind something closer (from
            ``free_ends`` given to :func:`~lidar2d.classify`), so its size and centre are
            partial.
        extra: the classifier's own figures: ``"faces"`` (1 or 2) of a fitted box (with
            the default ``ClassifierConfig.square=None``, a second face too sparse at its
            end to measure is not counted), ``"total_angle"`` (eq. 21) of the paper's
            Algorithm 1.
    """

    kind: Kind
    center: FloatArray
    size: tuple[float, ...]
    n_points: int
    residual: float
    frame: str = "sensor"
    label: int = -1
    angle: float = float("nan")
    occluded: bool = False
    extra: dict[str, float] = field(default_factory=dict, compare=False, repr=False)

    @property
    def partial(self) -> bool:
        """Whether part of the outline was not seen, so that ``size`` is a lower bound: an
        occluded end, or a box seen by one face (its hidden side is unknown; with the
        default box model also a box whose second face was not measured to its end)."""
        return bool(self.occluded or (self.kind == "square" and self.extra.get("faces", 2.0) < 2))


class Detections(RecordArrays[Detection]):
    """One frame's detections in label order: a read-only sequence of :class:`Detection`
    backed by arrays, one row per detection. The arrays are what the pipeline computes (and
    what the tracker and the scores read); the records are made on first access.

    Attributes:
        kind_codes: ``(C,)`` int64 index of each detection's kind in :data:`KINDS`.
        centers: ``(C, 2)`` centres (m) in ``frame``.
        sizes: ``(C, 3)`` the ``size`` values (m, rad), zeros after ``size_len``.
        size_len: ``(C,)`` int64 number of ``size`` values in use.
        residuals: ``(C,)`` RMS residuals (m).
        angles: ``(C,)`` directions (rad), NaN for circles.
        n_points: ``(C,)`` int64 points per cluster.
        occluded: ``(C,)`` bool, see :attr:`Detection.occluded`.
        frame: the frame of every centre and angle.
        extra_key: the name of the classifier's figure in :attr:`Detection.extra` (``None``:
            none); ``extra`` holds its values, ``extra_mask`` where a detection has it.
    """

    __slots__ = (
        "angles", "centers", "extra", "extra_key", "extra_mask", "frame", "kind_codes", "n_points",
        "occluded", "residuals", "size_len", "sizes",
    )

    def __init__(
        self,
        kind_codes: NDArray[np.int64],
        centers: FloatArray,
        sizes: FloatArray,
        size_len: NDArray[np.int64],
        residuals: FloatArray,
        angles: FloatArray,
        n_points: NDArray[np.int64],
        occluded: NDArray[np.bool_],
        frame: str,
        extra_key: str | None = None,
        extra: FloatArray | None = None,
        extra_mask: NDArray[np.bool_] | None = None,
    ) -> None:
        super().__init__()
        n = len(kind_codes)
        self.kind_codes, self.centers, self.sizes, self.size_len = kind_codes, centers, sizes, size_len
        self.residuals, self.angles, self.n_points, self.occluded = residuals, angles, n_points, occluded
        self.frame, self.extra_key = frame, extra_key
        self.extra = np.zeros(n) if extra is None else extra
        self.extra_mask = np.zeros(n, dtype=bool) if extra_mask is None else extra_mask

    @classmethod
    def from_arrays(
        cls,
        arrays: tuple[Any, ...],
        frame: str,
        extra_key: str | None,
        extra_kind: Kind | None = None,
    ) -> Detections:
        """From the detection arrays of the extension (``kind, rows (C, 7), extra, n_size,
        n_points, occluded``); ``extra_key`` is carried by the detections of kind
        ``extra_kind``, or by all when that is ``None``."""
        kind, rows, extra, n_size, n_points, occluded = arrays
        mask = np.ones(len(kind), dtype=bool) if extra_kind is None else kind == KINDS.index(extra_kind)
        return cls(
            kind, rows[:, :2], rows[:, 2:5], n_size, rows[:, 5], rows[:, 6], n_points, occluded, frame,
            extra_key, extra, mask if extra_key is not None else None,
        )

    @classmethod
    def from_list(cls, detections: Sequence[Detection]) -> Detections:
        """The arrays of a list of :class:`Detection` (the records themselves are kept);
        ``frame`` is their common frame, or ``"mixed"``; ``extra`` is kept when the records
        carry one figure (as one classifier's do), so that :attr:`partial` is theirs."""
        items = list(detections)
        for i, d in enumerate(items):
            if not isinstance(d, Detection):
                raise InvalidInputError(f"detections[{i}] must be a Detection, got {type(d).__name__}")
        n = len(items)
        sizes = np.zeros((n, 3))
        for i, d in enumerate(items):
            sizes[i, : len(d.size[:3])] = d.size[:3]
        frames = {d.frame for d in items}
        keys = {k for d in items for k in d.extra}
        key = keys.pop() if len(keys) == 1 else None
        extra = np.array([d.extra.get(key, 0.0) if key else 0.0 for d in items], dtype=np.float64)
        mask = np.array([key in d.extra for d in items], dtype=bool) if key else None
        out = cls(
            np.array([KINDS.index(d.kind) for d in items], dtype=np.int64),
            np.array([d.center for d in items], dtype=np.float64).reshape(n, 2),
            sizes,
            np.array([min(len(d.size), 3) for d in items], dtype=np.int64),
            np.array([d.residual for d in items], dtype=np.float64),
            np.array([d.angle for d in items], dtype=np.float64),
            np.array([d.n_points for d in items], dtype=np.int64),
            np.array([d.occluded for d in items], dtype=bool),
            frames.pop() if len(frames) == 1 else ("mixed" if frames else "sensor"),
            key,
            extra,
            mask,
        )
        out._items = items
        return out

    def _make_records(self) -> list[Detection]:
        kinds = [KINDS[k] for k in self.kind_codes.tolist()]
        sizes, lens = self.sizes.tolist(), self.size_len.tolist()
        extra, mask, key = self.extra.tolist(), self.extra_mask.tolist(), self.extra_key
        residuals, angles, n_points, occluded = (
            self.residuals.tolist(), self.angles.tolist(), self.n_points.tolist(), self.occluded.tolist(),
        )
        return [
            Detection(
                kinds[i], self.centers[i], tuple(sizes[i][: lens[i]]), n_points[i], residuals[i], self.frame, i,
                angles[i], occluded[i], {key: extra[i]} if key is not None and mask[i] else {},
            )
            for i in range(len(kinds))
        ]

    @property
    def partial(self) -> NDArray[np.bool_]:
        """``(C,)`` bool, see :attr:`Detection.partial`."""
        one_face = (self.kind_codes == KINDS.index("square")) & (self.extra_key == "faces") & self.extra_mask & (
            self.extra < 2
        )
        return self.occluded | one_face

    def __len__(self) -> int:
        return len(self.kind_codes)

    def __repr__(self) -> str:
        counts = {k: int(np.count_nonzero(self.kind_codes == i)) for i, k in enumerate(KINDS)}
        shown = ", ".join(f"{n} {k}" for k, n in counts.items() if n)
        return f"Detections({len(self)} in frame {self.frame!r}: {shown or 'none'})"


def as_detections(detections: Sequence[Detection]) -> Detections:
    """``detections`` as :class:`Detections` (converted from a list of records)."""
    return detections if isinstance(detections, Detections) else Detections.from_list(detections)
