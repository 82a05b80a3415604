from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import LineString, box

import lidar2d
from lidar2d import OccupancyGrid, Scan


def _cell_boxes(grid: OccupancyGrid):
    rows, cols = grid.logodds.shape
    x0, y0 = grid.origin
    s = 1.0 / grid.resolution
    for j in range(rows):
        for i in range(cols):
            yield j, i, box(x0 + i * s, y0 + j * s, x0 + (i + 1) * s, y0 + (j + 1) * s)


@pytest.mark.parametrize("end", [(1.37, 0.52), (-0.83, 1.21), (0.45, -1.33), (1.5, 0.0)])
def test_beam_touches_exactly_the_cells_shapely_finds(end: tuple[float, float]) -> None:
    g = OccupancyGrid(resolution=10.0)
    origin = (0.03, 0.04)
    g.insert_rays(origin, [end], [True])
    seg = LineString([origin, end])
    lo = g.logodds
    x0, y0 = g.origin
    end_cell = (int(np.floor((end[1] - y0) * 10)), int(np.floor((end[0] - x0) * 10)))
    for j, i, cell in _cell_boxes(g):
        # Shapely counts a touch at a corner; the traversal passes through interiors only.
        crossed = seg.intersection(cell).length > 1e-9 or cell.contains(seg.interpolate(0.0))
        if (j, i) == end_cell:
            assert lo[j, i] > 0
        elif crossed:
            assert lo[j, i] < 0, (j, i)
        else:
            assert lo[j, i] == 0, (j, i)


def test_log_odds_accumulate_and_clamp() -> None:
    g = OccupancyGrid(resolution=5.0, clamp=(-2.0, 3.0))
    for n in range(1, 10):
        g.insert_rays((0.1, 0.1), [(2.1, 0.1)], [True])
        assert g.logodds.max() == pytest.approx(min(3.0, n * 0.847), abs=1e-5)
    assert g.logodds.min() == pytest.approx(-2.0)
    p = g.probabilities
    assert p.max() == pytest.approx(1 / (1 + np.exp(-3.0)), abs=1e-6)


def test_grid_grows_without_moving_cells() -> None:
    g = OccupancyGrid(resolution=10.0)
    g.insert_rays((0.0, 0.0), [(1.05, 0.05)], [True])
    hit_world = np.array([1.05, 0.05])
    g.insert_rays((0.0, 0.0), [(-40.0, 30.0)], [True])
    x0, y0 = g.origin
    j, i = int(np.floor((hit_world[1] - y0) * 10)), int(np.floor((hit_world[0] - x0) * 10))
    assert g.logodds[j, i] > 0
    xmin, xmax, _ymin, ymax = g.extent
    assert xmin <= -40 and ymax >= 30 and xmax >= 1.05


def test_scan_insertion_and_map_server_files(tmp_path) -> None:
    angles = np.linspace(-np.pi / 2, np.pi / 2, 181)
    # A wall at x = 2 in front of the robot; the beams beyond +-60 deg see nothing.
    ranges = np.where(np.abs(angles) < np.radians(60), 2.0 / np.cos(angles), np.inf)
    g = OccupancyGrid(resolution=20.0, max_range=18.0)
    g.insert_scan(Scan(ranges, angles), (0.0, 0.0, 0.0))
    img = g.image()
    x0, y0 = g.origin
    rows = img.shape[0]

    def pixel(x: float, y: float) -> int:
        j, i = int(np.floor((y - y0) * 20)), int(np.floor((x - x0) * 20))
        return int(img[rows - 1 - j, i])  # images have the highest y on top

    assert pixel(2.01, 0.51) == 0
    assert pixel(1.0, 0.2) == 254
    assert pixel(-1.0, 0.0) == 205
    pgm, yaml = g.save_map_server(tmp_path / "map")
    data = pgm.read_bytes()
    header = data.split(b"\n", 3)
    assert header[0] == b"P5" and header[1] == f"{img.shape[1]} {img.shape[0]}".encode()
    np.testing.assert_array_equal(np.frombuffer(header[3], np.uint8).reshape(img.shape), img)
    text = yaml.read_text()
    # Written exactly (shortest round-trip repr), so that the map reads back bit for bit.
    assert "resolution: 0.05\n" in text and f"origin: [{float(x0)!r}, {float(y0)!r}, 0.0]" in text
    g.save_png(tmp_path / "map.png")
    assert (tmp_path / "map.png").stat().st_size > 0


def test_bad_input() -> None:
    g = OccupancyGrid()
    with pytest.raises(lidar2d.InvalidInputError, match="ends"):
        g.insert_rays((0, 0), [[np.nan, 1.0]], [True])
    with pytest.raises(lidar2d.InvalidInputError, match="hits"):
        g.insert_rays((0, 0), [[1.0, 1.0]], [True, False])
    with pytest.raises(lidar2d.InvalidInputError, match="resolution"):
        OccupancyGrid(resolution=0)
