"""A read-only sequence of records backed by arrays: the pipeline computes arrays, and the
records (frozen dataclasses) are made only when someone reads them."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import TypeVar, overload

T = TypeVar("T")


class RecordArrays(Sequence[T]):
    """Base of :class:`~lidar2d.perception.detections.Detections` and
    :class:`~lidar2d.perception.tracking.Tracks`: subclasses hold the arrays and make the
    records in :meth:`_make_records`; the records are made once, on first access."""

    __slots__ = ("_items",)

    def __init__(self, items: list[T] | None = None) -> None:
        self._items = items

    def _make_records(self) -> list[T]:
        raise NotImplementedError

    def _records(self) -> list[T]:
        if self._items is None:
            self._items = self._make_records()
        return self._items

    def __len__(self) -> int:
        raise NotImplementedError

    @overload
    def __getitem__(self, index: int) -> T: ...
    @overload
    def __getitem__(self, index: slice) -> list[T]: ...
    def __getitem__(self, index: int | slice) -> T | list[T]:
        return self._records()[index]

    def __iter__(self) -> Iterator[T]:
        return iter(self._records())

    def __eq__(self, other: object) -> bool:
        """Equal to a sequence of the same records, as a list would be."""
        if not isinstance(other, Sequence) or isinstance(other, str):
            return NotImplemented
        return self._records() == list(other)

    __hash__ = None  # type: ignore[assignment]  # compared by content, as a list
