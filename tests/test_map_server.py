"""map_server maps: written by the project and read back, and hand-made ones (yawed origin,
negate, trinary / scale / raw modes, PNG with alpha) read as ROS's map_io reads them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

import lidar2d
from lidar2d import OccupancyGrid, Scan


def _write(tmp_path, pixels: np.ndarray, name: str = "m.pgm", **keys) -> str:
    Image.fromarray(pixels).save(tmp_path / name)
    meta = {"image": name, "resolution": 0.1, "origin": "[0.0, 0.0, 0.0]", **keys}
    text = "".join(f"{k}: {v}\n" for k, v in meta.items())
    (tmp_path / "m.yaml").write_text(text)
    return str(tmp_path / "m.yaml")


def test_a_map_written_by_the_project_reads_back(tmp_path) -> None:
    angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    g = OccupancyGrid(resolution=20.0)
    for x in (0.0, 0.3, 0.6):
        ranges = np.where(np.abs(angles) < 1.0, (2.0 - x) / np.cos(angles), np.inf)
        g.insert_scan(Scan(ranges, angles, max_range=18.0), (x, 0.1, 0.0))
    g.save_map_server(tmp_path / "map")
    back = OccupancyGrid.load_map_server(tmp_path / "map.yaml")
    assert back.resolution == g.resolution
    np.testing.assert_array_equal(back.origin_pose, [*g.origin, 0.0])
    np.testing.assert_array_equal(back.image(), g.image())
    assert back.extent == g.extent


def test_hand_made_map_with_a_yawed_origin(tmp_path) -> None:
    # 4 rows x 5 columns; the top image row is the highest y. One black pixel: row 1 from the
    # top, column 3 -> grid row 2, column 3.
    img = np.full((4, 5), 254, np.uint8)
    img[1, 3] = 0
    img[3, 0] = 205
    yaw = math.radians(30.0)
    path = _write(tmp_path, img, origin=f"[1.5, -2.0, {yaw}]", negate=0, occupied_thresh=0.65, free_thresh=0.196)
    g = OccupancyGrid.load_map_server(path)
    assert g.resolution == pytest.approx(10.0)
    np.testing.assert_allclose(g.origin_pose, [1.5, -2.0, yaw])
    p = g.probabilities
    assert p.shape == (4, 5) and p[2, 3] > 0.9 and p[0, 0] == 0.5 and p[3, 0] < 0.1
    # The centre of the free cell in grid row 0, column 1, (1.5, 0.5) cells along the grid's
    # axes, lies in the world at the origin plus that offset turned by the yaw: a beam ending
    # there (world frame) marks that cell and no other.
    c, s = math.cos(yaw), math.sin(yaw)
    centre = np.array([1.5 + 0.1 * (c * 1.5 - s * 0.5), -2.0 + 0.1 * (s * 1.5 + c * 0.5)])
    before = g.logodds.copy()
    g.insert_rays(centre - [0.0, 0.001], [centre], [True])
    assert np.argwhere(g.logodds != before).tolist() == [[0, 1]]
    # Written back, the origin keeps its yaw.
    g.save_map_server(tmp_path / "again")
    np.testing.assert_array_equal(OccupancyGrid.load_map_server(tmp_path / "again.yaml").origin_pose, g.origin_pose)


def test_negate_and_thresholds(tmp_path) -> None:
    img = np.array([[0, 100, 160, 255]], np.uint8)
    plain = OccupancyGrid.load_map_server(_write(tmp_path, img, occupied_thresh=0.65, free_thresh=0.25)).probabilities
    # occupancy = 1 - shade: 1.0, 0.61, 0.37, 0.0 -> occupied, unknown, unknown, free
    np.testing.assert_array_equal(plain[0] > 0.9, [True, False, False, False])
    np.testing.assert_array_equal(plain[0] < 0.1, [False, False, False, True])
    np.testing.assert_array_equal(plain[0] == 0.5, [False, True, True, False])
    neg = OccupancyGrid.load_map_server(_write(tmp_path, img, negate=1, occupied_thresh=0.65, free_thresh=0.25)).probabilities
    # occupancy = shade: 0.0, 0.39, 0.63, 1.0
    np.testing.assert_array_equal(neg[0] > 0.9, [False, False, False, True])
    np.testing.assert_array_equal(neg[0] < 0.1, [True, False, False, False])


def test_scale_and_raw_modes_and_alpha(tmp_path) -> None:
    # Scale: between the thresholds the occupancy maps linearly onto 0-100 %; a transparent
    # pixel is unknown.
    rgba = np.zeros((1, 4, 4), np.uint8)
    rgba[0, :, :3] = np.array([255, 150, 90, 0])[:, None]
    rgba[0, :, 3] = [255, 255, 255, 0]
    path = _write(tmp_path, rgba, name="m.png", mode="scale", occupied_thresh=0.65, free_thresh=0.196)
    p = OccupancyGrid.load_map_server(path).probabilities[0]
    occ = 1.0 - np.array([255, 150, 90]) / 255.0
    expected = np.where(occ > 0.65, 1.0, np.where(occ < 0.196, 0.0, np.rint((occ - 0.196) / (0.65 - 0.196) * 100) / 100))
    np.testing.assert_allclose(p[:3], np.clip(expected, 0.018, 0.982), atol=1e-3)
    assert p[3] == 0.5
    # Raw: the pixel value is the occupancy in percent; above 100 unknown.
    raw = np.array([[0, 40, 100, 101, 255]], np.uint8)
    q = OccupancyGrid.load_map_server(_write(tmp_path, raw, mode="raw")).probabilities[0]
    np.testing.assert_allclose(q[:3], [0.018, 0.4, 0.982], atol=1e-3)
    assert q[3] == 0.5 and q[4] == 0.5


def test_files_that_are_not_maps(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("image: [unclosed\n")
    with pytest.raises(lidar2d.InvalidInputError, match="not a map_server YAML"):
        OccupancyGrid.load_map_server(bad)
    bad.write_text("just text\n")
    with pytest.raises(lidar2d.InvalidInputError, match="not a map_server YAML"):
        OccupancyGrid.load_map_server(bad)
    bad.write_text("image: m.pgm\nresolution: 0.05\n")
    with pytest.raises(lidar2d.InvalidInputError, match="origin"):
        OccupancyGrid.load_map_server(bad)
    bad.write_text("image: nothere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(lidar2d.InvalidInputError, match="does not exist"):
        OccupancyGrid.load_map_server(bad)
    (tmp_path / "text.pgm").write_text("this is no image")
    bad.write_text("image: text.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(lidar2d.InvalidInputError, match="not an image"):
        OccupancyGrid.load_map_server(bad)
    for line, what in (
        ("resolution: -1\norigin: [0, 0, 0]", "resolution"),
        ("resolution: 0.05\norigin: [0, 0]", "origin"),
        ("resolution: 0.05\norigin: [0, 0, 0]\nmode: fancy", "mode"),
        ("resolution: 0.05\norigin: [0, 0, 0]\nnegate: 2", "negate"),
        ("resolution: 0.05\norigin: [0, 0, 0]\nfree_thresh: 0.7", "free_thresh"),
    ):
        bad.write_text(f"image: text.pgm\n{line}\n")
        with pytest.raises(lidar2d.InvalidInputError, match=what):
            OccupancyGrid.load_map_server(bad)
