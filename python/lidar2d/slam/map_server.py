"""ROS map_server maps: a YAML file naming an image (PGM, PNG, BMP, ...) with its resolution
(m per cell), origin ``[x, y, yaw]``, ``negate``, ``occupied_thresh`` / ``free_thresh`` and
``mode`` (``trinary``, ``scale`` or ``raw``), read and written as ROS (nav2's ``map_io``) does.

A pixel's *shade* is the mean of its colour channels in [0, 1] (in trinary mode an alpha
channel is averaged in as opacity); its occupancy is ``1 - shade`` (``shade`` when
``negate``). Trinary: occupied above ``occupied_thresh``, free below ``free_thresh``, unknown
between. Scale: the same, and in between the occupancy scaled linearly onto 0-100 %; a
transparent pixel is unknown. Raw: the pixel value (0-255) is the occupancy in percent,
values above 100 unknown. The origin is the pose of the image's lower-left pixel corner; its
yaw turns the image about that corner (counter-clockwise).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError

if TYPE_CHECKING:
    from .grid import OccupancyGrid

MODES = ("trinary", "scale", "raw")
#: Thresholds used when a YAML file leaves them out (ROS 1 map_saver's values).
DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196


def read_map_server(path: str | os.PathLike[str]) -> OccupancyGrid:
    """Read a map_server map (the YAML file; the image is found relative to it).

    Returns an :class:`~lidar2d.OccupancyGrid` whose occupied cells have probability 1, free
    cells 0, unknown cells 0.5 and, in scale and raw modes, the cells in between their
    percentage; ``origin_pose`` is the YAML's origin. Raises
    :class:`~lidar2d.InvalidInputError` naming the file and the problem for anything that is
    not a map.
    """
    from .grid import OccupancyGrid

    meta = _read_yaml(Path(path))
    percent = _occupancy_percent(meta)
    # Images have their top row at the highest y; grids keep row 0 at the lowest.
    p = np.where(percent < 0, 0.5, percent / 100.0)[::-1]
    return OccupancyGrid.from_probabilities(p, 1.0 / meta["resolution"], origin=meta["origin"])


def write_map_server(grid: OccupancyGrid, path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Write ``<path>.pgm`` (binary P5, trinary: free 254, unknown 205, occupied 0) and
    ``<path>.yaml`` for ``grid``; returns both paths. Values are written so that
    :func:`read_map_server` gives the same origin back, bit for bit."""
    base = Path(path)
    pgm, yaml = base.with_suffix(".pgm"), base.with_suffix(".yaml")
    img = grid.image()
    with pgm.open("wb") as fh:
        fh.write(f"P5\n{img.shape[1]} {img.shape[0]}\n255\n".encode("ascii"))
        fh.write(img.tobytes())
    x0, y0, yaw = (float(v) for v in grid.origin_pose)
    yaml.write_text(
        f"image: {pgm.name}\nmode: trinary\nresolution: {1.0 / grid.resolution!r}\n"
        f"origin: [{x0!r}, {y0!r}, {yaw!r}]\nnegate: 0\n"
        f"occupied_thresh: {DEFAULT_OCCUPIED_THRESH}\nfree_thresh: {DEFAULT_FREE_THRESH}\n",
        encoding="ascii",
    )
    return pgm, yaml


def _read_yaml(path: Path) -> dict[str, Any]:
    import yaml

    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, yaml.YAMLError) as exc:
        raise InvalidInputError(f"{path}: not a map_server YAML file: {exc}") from None
    if not isinstance(doc, dict):
        raise InvalidInputError(f"{path}: not a map_server YAML file (no key: value mapping)")
    for key in ("image", "resolution", "origin"):
        if key not in doc:
            raise InvalidInputError(f"{path}: missing key {key!r}")
    image = doc["image"]
    if not isinstance(image, str) or not image:
        raise InvalidInputError(f"{path}: image must be a file name, got {image!r}")
    resolution = _number(doc["resolution"], "resolution", path)
    if resolution <= 0:
        raise InvalidInputError(f"{path}: resolution must be > 0 m per cell, got {resolution}")
    origin = doc["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise InvalidInputError(f"{path}: origin must be [x, y, yaw], got {origin!r}")
    occupied = _number(doc.get("occupied_thresh", DEFAULT_OCCUPIED_THRESH), "occupied_thresh", path)
    free = _number(doc.get("free_thresh", DEFAULT_FREE_THRESH), "free_thresh", path)
    if not 0.0 <= free < occupied <= 1.0:
        raise InvalidInputError(
            f"{path}: need 0 <= free_thresh < occupied_thresh <= 1, got {free} and {occupied}"
        )
    mode = doc.get("mode", "trinary")
    if mode not in MODES:
        raise InvalidInputError(f"{path}: mode must be one of {', '.join(MODES)}, got {mode!r}")
    negate = doc.get("negate", 0)
    if negate not in (0, 1):  # True and False compare equal to 1 and 0
        raise InvalidInputError(f"{path}: negate must be 0 or 1, got {negate!r}")
    image_path = Path(image) if os.path.isabs(image) else path.parent / image
    return {
        "image": image_path,
        "resolution": resolution,
        "origin": tuple(_number(v, f"origin[{i}]", path) for i, v in enumerate(origin)),
        "occupied_thresh": occupied,
        "free_thresh": free,
        "mode": mode,
        "negate": bool(negate),
    }


def _number(value: Any, key: str, path: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InvalidInputError(f"{path}: {key} must be a finite number, got {value!r}")
    return float(value)


def _occupancy_percent(meta: dict[str, Any]) -> NDArray[np.float64]:
    """``(rows, cols)`` occupancy in percent (0-100) per pixel, -1 where unknown; row 0 is
    the image's top row."""
    shade, alpha = _shade(meta["image"], with_alpha=meta["mode"] == "trinary")
    mode = meta["mode"]
    if mode == "raw":
        value = np.rint(shade * 255.0)
        return np.where(value <= 100.0, value, -1.0)
    occ = shade if meta["negate"] else 1.0 - shade
    hi, lo = meta["occupied_thresh"], meta["free_thresh"]
    out = np.full(occ.shape, -1.0)
    if mode == "scale":
        between = np.rint((occ - lo) / (hi - lo) * 100.0)
        out = np.where((occ >= lo) & (occ <= hi), between, out)
    out[occ > hi] = 100.0
    out[occ < lo] = 0.0
    if mode == "scale" and alpha is not None:
        out[alpha < 1.0] = -1.0
    return out


def _shade(path: Path, with_alpha: bool) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Per-pixel brightness in [0, 1] (the colour channels' mean; with ``with_alpha`` the
    alpha channel is averaged in, as map_server does in trinary mode) and the alpha channel
    in [0, 1] (``None`` without one)."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            im.load()
            mode = im.mode
            if mode in ("I", "I;16", "I;16B", "I;16L"):
                gray = np.asarray(im, dtype=np.float64) / 65535.0
                return gray, None
            if mode == "F":
                raise InvalidInputError(f"{path}: floating-point images are not map images")
            has_alpha = "A" in im.getbands() or "transparency" in im.info
            rgba = np.asarray(im.convert("RGBA"), dtype=np.float64) / 255.0
    except FileNotFoundError:
        raise InvalidInputError(f"{path}: the map's image file does not exist") from None
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
        raise InvalidInputError(f"{path}: not an image: {exc}") from None
    alpha = rgba[..., 3] if has_alpha else None
    if with_alpha and alpha is not None:
        return rgba.mean(axis=2), alpha
    return rgba[..., :3].mean(axis=2), alpha
