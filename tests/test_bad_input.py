"""Bad input to every public function and CLI command.

Each case gets :class:`~lidar2d.InvalidInputError` (a ``ValueError``) naming the argument, or a
documented result. None may crash, panic, hang, return NaN silently or modify the caller's
arrays; a non-contiguous or Fortran-order array gives the same result as a C-ordered copy.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import gzip
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import lidar2d
from lidar2d import InvalidInputError
from lidar2d.cli import main
from lidar2d.eval import align_se2, ate, read_relations, relations_error, rpe
from lidar2d.io import read_breezyslam, read_carmen, read_dpslam, read_log, read_tum, write_tum
from lidar2d.perception.clustering import free_ends
from lidar2d.slam import CorrelativeMatcher, IcpTarget

# --- The public functions, each with valid arguments and the kind of each array argument ----


def _room_points(n: int = 60) -> np.ndarray:
    """A wall and a box corner seen from the origin: (n, 2) points, m."""
    t = np.linspace(0.0, 1.0, n // 2)
    wall = np.column_stack([np.full_like(t, 3.0), -1.5 + 3.0 * t])
    box = np.column_stack([1.0 + 0.5 * t, np.full_like(t, 1.0)])
    return np.vstack([wall, box])


P = _room_points()
LABELS = np.repeat([0, 1], len(P) // 2)
ANGLES = np.linspace(-np.pi, np.pi, 90, endpoint=False)
RANGES = 2.0 + 0.5 * np.cos(3 * ANGLES)
POSES = np.column_stack([np.linspace(0, 2, 10), np.linspace(0, 1, 10), np.linspace(0, 0.5, 10)])
WORLD = lidar2d.World(walls=[[[0, 0], [4, 0]], [[4, 0], [4, 3]]], boxes=[[2, 1, 0.5, 0.5, 0.3]], circles=[[1, 2, 0.2]])
MATCHER = CorrelativeMatcher(P, resolution=10.0)


def _scan() -> lidar2d.Scan:
    return lidar2d.Scan(RANGES, ANGLES, time=0.0, max_range=10.0)


def _detections() -> list[lidar2d.Detection]:
    return lidar2d.classify(P, LABELS, frame="robot")


@dataclasses.dataclass
class Call:
    """One public function: ``fn(**args)`` with valid ``args``; ``arrays`` maps each array
    argument to its kind (``points`` (N, 2), ``vector`` (N,), ``pose`` (3,), ``poses``
    (N, 3), ``labels`` int (N,), ``matrix`` (3, 3)); ``nonfinite`` lists the array arguments
    documented to take NaN/inf (no-return ranges, unclustered points)."""

    fn: Callable[..., Any]
    args: dict[str, Any]
    arrays: dict[str, str]
    nonfinite: tuple[str, ...] = ()


def _slam_add_scan(scan: Any, odometry: Any) -> bool:
    return lidar2d.Slam().add_scan(scan, odometry)


def _grid_insert_rays(origin: Any, ends: Any, hits: Any) -> None:
    lidar2d.OccupancyGrid(resolution=10.0, max_range=10.0).insert_rays(origin, ends, hits)


def _grid_insert_scan(pose: Any) -> None:
    lidar2d.OccupancyGrid(resolution=10.0, max_range=10.0).insert_scan(_scan(), pose)


def _set_dynamic(ids: Any, centers: Any, radii: Any) -> None:
    w = lidar2d.World(walls=[[[0, 0], [4, 0]]])
    w.set_dynamic(ids, centers, radii)


def _graph_edge(measurement: Any, information: Any) -> int:
    g = lidar2d.PoseGraph()
    g.add_node([0, 0, 0])
    g.add_node([1, 0, 0])
    return g.add_edge(0, 1, measurement, information)


def _tracker(robot_pose: Any) -> list[lidar2d.Track]:
    return lidar2d.Tracker().update(_detections(), robot_pose, 0.0)


def _relations(poses: Any) -> Any:
    times = np.arange(len(POSES), dtype=float)
    rel = np.array([[0.0, 3.0, 0.5, 0.2, 0.1], [2.0, 5.0, 0.4, 0.1, 0.05]])
    return relations_error(times, poses, rel)


def _robot_step(command: Any) -> None:
    lidar2d.DiffDriveRobot().step(command, 0.1)


@functools.cache
def _map() -> lidar2d.OccupancyGrid:
    grid = lidar2d.OccupancyGrid(resolution=10.0, max_range=10.0)
    grid.insert_scan(_scan(), (0.0, 0.0, 0.0))
    return grid


CALLS: dict[str, Call] = {
    "euclidean_clusters": Call(lidar2d.euclidean_clusters, {"points": P, "tolerance": 0.15}, {"points": "points"}, ("points",)),
    "knn_clusters": Call(lidar2d.knn_clusters, {"points": P, "k": 5, "tolerance": 0.15}, {"points": "points"}, ("points",)),
    "knn": Call(lidar2d.knn, {"points": P, "queries": P[:5], "k": 3}, {"points": "points", "queries": "points"}),
    "jump_segments": Call(lidar2d.jump_segments, {"ranges": RANGES, "angles": ANGLES}, {"ranges": "vector", "angles": "vector"}, ("ranges",)),
    "free_ends": Call(free_ends, {"ranges": RANGES, "labels": np.repeat([0, 1, 2], 30)}, {"ranges": "vector", "labels": "labels"}, ("ranges",)),
    "classify_fit": Call(lidar2d.classify, {"points": P, "labels": LABELS}, {"points": "points", "labels": "labels"}, ("points",)),
    "classify_paper": Call(lidar2d.classify, {"points": P, "labels": LABELS, "method": "paper"}, {"points": "points", "labels": "labels"}, ("points",)),
    "icp": Call(lidar2d.icp, {"source": P, "target": P + 0.02, "initial": np.zeros(3)}, {"source": "points", "target": "points", "initial": "pose"}),
    "IcpTarget": Call(IcpTarget, {"points": P}, {"points": "points"}),  # errors say "target points"
    "CorrelativeMatcher": Call(CorrelativeMatcher, {"points": P}, {"points": "points"}),
    "match_scan": Call(lambda points, initial: lidar2d.match_scan(MATCHER, points, initial), {"points": P, "initial": np.zeros(3)}, {"points": "points", "initial": "pose"}),
    "Scan": Call(lidar2d.Scan, {"ranges": RANGES, "angles": ANGLES}, {"ranges": "vector", "angles": "vector"}, ("ranges",)),
    "Scan.points": Call(lambda pose: _scan().points("world", pose), {"pose": np.zeros(3)}, {"pose": "pose"}),
    "Scan.from_laserscan": Call(lidar2d.Scan.from_laserscan, {"ranges": RANGES, "angle_min": -np.pi, "angle_increment": 0.07}, {"ranges": "vector"}, ("ranges",)),
    "World": Call(lidar2d.World, {"circles": np.array([[1.0, 2.0, 0.2], [3.0, 1.0, 0.3]])}, {"circles": "rows3"}),
    "World.raycast": Call(lambda origins, angles: WORLD.raycast(origins, angles, 10.0), {"origins": P[:10], "angles": ANGLES[:10]}, {"origins": "points", "angles": "vector"}),
    "World.surface_distances": Call(WORLD.surface_distances, {"points": P}, {"points": "points"}),
    "World.set_dynamic": Call(_set_dynamic, {"ids": np.array([5, 6]), "centers": P[:2], "radii": np.array([0.2, 0.3])}, {"ids": "labels", "centers": "points", "radii": "vector"}),
    "World.scan_batch": Call(lambda poses, angles: WORLD.scan_batch(poses, angles, 10.0, [], []), {"poses": POSES, "angles": ANGLES}, {"poses": "poses", "angles": "vector"}),
    "Lidar.measure": Call(lambda poses: lidar2d.Lidar(beams=90).measure(WORLD, poses), {"poses": POSES}, {"poses": "poses"}),
    "Lidar.scan": Call(lambda pose: lidar2d.Lidar(beams=90).scan(WORLD, pose), {"pose": np.array([1.0, 1.0, 0.0])}, {"pose": "pose"}),
    "OccupancyGrid.insert_rays": Call(_grid_insert_rays, {"origin": np.zeros(2), "ends": P, "hits": np.ones(len(P), bool)}, {"origin": "vector2", "ends": "points"}),
    "OccupancyGrid.insert_scan": Call(_grid_insert_scan, {"pose": np.zeros(3)}, {"pose": "pose"}),
    "PoseGraph.add_edge": Call(_graph_edge, {"measurement": np.array([1.0, 0, 0]), "information": np.eye(3)}, {"measurement": "pose", "information": "matrix"}),
    "Slam.add_scan": Call(_slam_add_scan, {"scan": _scan(), "odometry": np.zeros(3)}, {"odometry": "pose"}),
    "Tracker.update": Call(_tracker, {"robot_pose": np.zeros(3)}, {"robot_pose": "pose"}),
    "ate": Call(ate, {"estimate": POSES, "ground_truth": POSES + 0.01}, {"estimate": "poses", "ground_truth": "poses"}),
    "rpe": Call(rpe, {"estimate": POSES, "ground_truth": POSES + 0.01}, {"estimate": "poses", "ground_truth": "poses"}),
    "align_se2": Call(align_se2, {"estimate": POSES, "ground_truth": POSES + 0.01}, {"estimate": "poses", "ground_truth": "poses"}),
    "relations_error": Call(_relations, {"poses": POSES}, {"poses": "poses"}),
    "WheelOdometry.integrate": Call(lambda true_poses: lidar2d.WheelOdometry(seed=0).integrate(true_poses), {"true_poses": POSES}, {"true_poses": "poses"}),
    "PathFollower": Call(lambda waypoints: lidar2d.PathFollower(waypoints, 0.1, 0.25), {"waypoints": P[:5]}, {"waypoints": "points"}),
    "DiffDriveRobot.step": Call(_robot_step, {"command": np.array([0.1, 0.0])}, {"command": "vector2"}),
    "Localizer": Call(lambda initial_pose: lidar2d.Localizer(_map(), initial_pose=initial_pose), {"initial_pose": np.zeros(3)}, {"initial_pose": "pose"}),
    "Localizer.update": Call(lambda odometry: lidar2d.Localizer(_map(), initial_pose=(0, 0, 0)).update(_scan(), odometry), {"odometry": np.zeros(3)}, {"odometry": "pose"}),
}

GOOD_SHAPES = {"points": (-1, 2), "vector": (-1,), "pose": (3,), "poses": (-1, 3), "labels": (-1,), "matrix": (3, 3), "rows3": (-1, 3), "vector2": (2,)}


def _variants(kind: str, good: np.ndarray) -> Iterator[tuple[str, Any]]:
    """(name, value) of the bad and the unusual values of one array argument."""
    g = np.array(good)
    for label, value in (("nan", np.nan), ("+inf", np.inf), ("-inf", -np.inf), ("huge", 1e300)):
        v = g.astype(np.float64)
        v.flat[min(1, v.size - 1)] = value
        yield label, v
    yield "tiny", g.astype(np.float64) * 1e-300
    yield "str", g.astype(str)
    yield "object", np.array([None] * g.size, dtype=object).reshape(g.shape)
    yield "complex", g.astype(np.complex128) + 1j
    yield "extra_dim", g[..., None]
    yield "scalar", np.float64(1.0)
    if kind in ("points", "poses", "rows3"):
        yield "wrong_columns", np.column_stack([g, g[:, :1]])
    if GOOD_SHAPES[kind][0] == -1:
        yield "empty", g[:0]
        yield "one", g[:1]
    wide = np.repeat(g, 2, axis=-1) if g.ndim > 1 else np.repeat(g, 2)
    yield "non_contiguous", wide[..., ::2] if g.ndim > 1 else wide[::2]
    if g.ndim > 1:
        yield "fortran", np.asfortranarray(g)


MUST_REFUSE = {"nan", "+inf", "-inf", "str", "object", "complex", "extra_dim", "scalar", "wrong_columns"}
LAYOUT = {"non_contiguous", "fortran"}


def _nan_free(value: Any, path: str = "result") -> None:
    """No NaN anywhere in a result, except the documented ones (a circle's angle)."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "fc":
            assert not np.isnan(value).any(), f"{path} holds NaN"
    elif isinstance(value, float):
        assert not math.isnan(value), f"{path} is NaN"
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _nan_free(v, f"{path}[{i}]")
    elif isinstance(value, dict):
        for k, v in value.items():
            _nan_free(v, f"{path}[{k!r}]")
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            if f.name in ("angle", "extra") and isinstance(value, lidar2d.Detection):
                continue  # documented NaN for circles
            _nan_free(getattr(value, f.name), f"{path}.{f.name}")


def _comparable(value: Any) -> Any:
    """A result reduced to plain values for comparing two calls."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Sequence) and not isinstance(value, (str, bytes)):  # lists, Tracks, Detections
        return [_comparable(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    if isinstance(value, IcpTarget):
        return _comparable((value.points, value.normals))
    if isinstance(value, CorrelativeMatcher):
        return _comparable(value.table())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _comparable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, lidar2d.Scan):
        return {k: _comparable(getattr(value, k)) for k in lidar2d.Scan.__slots__}
    if hasattr(value, "__dict__"):
        return {k: _comparable(v) for k, v in vars(value).items() if not k.startswith("_")}
    return value


def _call(call: Call, args: dict[str, Any]) -> tuple[Any, BaseException | None]:
    snapshot = {k: np.copy(v) for k, v in args.items() if isinstance(v, np.ndarray)}
    try:
        result, error = call.fn(**args), None
    except InvalidInputError as exc:
        result, error = None, exc
    for k, before in snapshot.items():  # the caller's arrays are never modified
        after = args[k]
        assert after.shape == before.shape and after.dtype == before.dtype, k
        same = np.array_equal(after, before, equal_nan=True) if before.dtype.kind in "fc" else np.array_equal(after, before)
        assert same, f"{k} was modified"
    return result, error


ARRAY_CASES = [
    (name, arg, label)
    for name, call in CALLS.items()
    for arg, kind in call.arrays.items()
    for label, _ in _variants(kind, np.asarray(call.args[arg]))
]


@pytest.mark.parametrize(("name", "arg", "label"), ARRAY_CASES, ids=[f"{n}-{a}-{v}" for n, a, v in ARRAY_CASES])
def test_array_argument(name: str, arg: str, label: str) -> None:
    call = CALLS[name]
    value = dict(_variants(call.arrays[arg], np.asarray(call.args[arg])))[label]
    result, error = _call(call, {**call.args, arg: value})
    refuse = label in MUST_REFUSE and not (label in ("nan", "+inf", "-inf") and arg in call.nonfinite)
    if error is not None:
        assert arg in str(error), f"the error does not name {arg}: {error}"
        assert label not in LAYOUT, f"a valid {label} array was refused: {error}"
        return
    assert not refuse, f"{name}({arg}={label}) was accepted"
    _nan_free(result)
    if label in LAYOUT:
        expected, _ = _call(call, {**call.args, arg: np.ascontiguousarray(value)})
        assert _comparable(result) == _comparable(expected)


SCALARS: dict[str, tuple[Callable[..., Any], dict[str, Any], str]] = {
    # name: (fn, good kwargs, argument); every bad value must be refused naming it.
    "euclidean_clusters.tolerance": (lidar2d.euclidean_clusters, {"points": P, "tolerance": 0.15}, "tolerance"),
    "euclidean_clusters.min_size": (lidar2d.euclidean_clusters, {"points": P, "tolerance": 0.15, "min_size": 1}, "min_size"),
    "knn_clusters.k": (lidar2d.knn_clusters, {"points": P, "k": 5, "tolerance": 0.15}, "k"),
    "knn.k": (lidar2d.knn, {"points": P, "queries": P, "k": 2}, "k"),
    "classify.range_noise": (lidar2d.classify, {"points": P, "labels": LABELS, "range_noise": 0.01}, "range_noise"),
    "classify.max_radius": (lidar2d.classify, {"points": P, "labels": LABELS, "max_radius": 0.5}, "max_radius"),
    "jump_segments.sigma": (lidar2d.jump_segments, {"ranges": RANGES, "angles": ANGLES, "sigma": 0.01}, "sigma"),
    "icp.max_iterations": (lidar2d.icp, {"source": P, "target": P, "max_iterations": 30}, "max_iterations"),
    "icp.kernel_width": (lidar2d.icp, {"source": P, "target": P, "kernel_width": 0.1}, "kernel_width"),
    "icp.max_correspondence_distance": (lidar2d.icp, {"source": P, "target": P, "max_correspondence_distance": 0.5}, "max_correspondence_distance"),
    "Scan.time": (lidar2d.Scan, {"ranges": RANGES, "angles": ANGLES, "time": 0.0}, "time"),
    "Scan.from_laserscan.range_min": (lidar2d.Scan.from_laserscan, {"ranges": RANGES, "angle_min": 0.0, "angle_increment": 0.01, "range_min": 0.1}, "range_min"),
    "Scan.from_laserscan.range_max": (lidar2d.Scan.from_laserscan, {"ranges": RANGES, "angle_min": 0.0, "angle_increment": 0.01, "range_max": 5.0}, "range_max"),
    "Lidar.beams": (lidar2d.Lidar, {"beams": 90}, "beams"),
    "Lidar.max_range": (lidar2d.Lidar, {"max_range": 10.0}, "max_range"),
    "OccupancyGrid.resolution": (lidar2d.OccupancyGrid, {"resolution": 10.0}, "resolution"),
    "Slam.map_resolution": (lidar2d.Slam, {"map_resolution": 20.0}, "map_resolution"),
    "Slam.max_lidar_range": (lidar2d.Slam, {"max_lidar_range": 18.0}, "max_lidar_range"),
    "Tracker.gate": (lidar2d.Tracker, {"gate": 0.8}, "gate"),
    "rpe.delta": (rpe, {"estimate": POSES, "ground_truth": POSES, "delta": 1}, "delta"),
}
BAD_SCALARS: dict[str, Any] = {
    "nan": math.nan, "+inf": math.inf, "-inf": -math.inf, "negative": -1.0, "zero": 0,
    "str": "0.1", "none": None, "list": [0.1, 0.2], "complex": 1j,
}
# Documented values: zero for a noise, a time or a lower limit; a negative time; an infinite
# upper range; None for a classifier setting (the config's value).
ZERO_OK = {"range_noise", "sigma", "time", "range_min"}
NEGATIVE_OK = {"time"}
INF_OK = {"range_max"}
NONE_OK = {"range_noise", "max_radius"}


SCALAR_CASES = [(n, b) for n in SCALARS for b in BAD_SCALARS]


@pytest.mark.parametrize(("name", "bad"), SCALAR_CASES, ids=[f"{n}-{b}" for n, b in SCALAR_CASES])
def test_scalar_argument(name: str, bad: str) -> None:
    fn, good, arg = SCALARS[name]
    if (
        (bad == "zero" and arg in ZERO_OK)
        or (bad == "negative" and arg in NEGATIVE_OK)
        or (bad == "+inf" and arg in INF_OK)
        or (bad == "none" and arg in NONE_OK)
    ):
        fn(**{**good, arg: BAD_SCALARS[bad]})  # valid: must simply work
        return
    with pytest.raises(InvalidInputError) as info:
        fn(**{**good, arg: BAD_SCALARS[bad]})
    assert arg in str(info.value), f"the error does not name {arg}: {info.value}"


# --- The findings of the bad-input run in issue 13, one regression test each ----------------


def test_tiny_tolerance_never_joins_distant_points() -> None:
    with pytest.raises(InvalidInputError, match="tolerance"):
        lidar2d.euclidean_clusters([[0.0, 0.0], [4.0, 0.0]], 1e-300)
    with pytest.raises(InvalidInputError, match="tolerance"):
        lidar2d.euclidean_clusters([[1e9, 0.0], [-1e9, 4.0]], 1e-8)  # cells beyond 2**52


def test_classify_checks_frame_and_free_ends() -> None:
    with pytest.raises(InvalidInputError, match="frame"):
        lidar2d.classify(P, LABELS, frame="map")
    for bad in ([np.nan, 1], [np.inf, 2], [[1, 2]], [1], [0, 3], [-1, 0]):
        with pytest.raises(InvalidInputError, match="free_ends"):
            lidar2d.classify(P, LABELS, free_ends=np.asarray(bad))
    assert len(lidar2d.classify(P, LABELS, free_ends=[2, 1])) == 2


def test_huge_coordinates_are_refused_not_turned_into_nan() -> None:
    for fn, args in (
        (lidar2d.classify, (P + 1e200, LABELS)),
        (lidar2d.icp, (P + 1e150, P + 1e150)),
        (IcpTarget, (P * 1e160,)),  # took minutes: squared distances overflowed in the grid search
        (lidar2d.knn, (P * 1e200, P[:3], 2)),
    ):
        with pytest.raises(InvalidInputError, match=r"within \+-1e\+09 m"):
            fn(*args)


@pytest.mark.xfail(strict=True, reason="ICP linearises the rotation about the source frame's origin: "
                   "clouds 1 km from it converge short of the truth (reported to slamcore, issue 14)")
def test_icp_far_from_the_origin() -> None:
    t = np.linspace(0, 4, 200)
    target = np.vstack([np.column_stack([t, 0 * t]), np.column_stack([0 * t, 0.75 * t])])
    a = lidar2d.icp(target - [0.05, -0.03] + 1000.0, target + 1000.0)
    np.testing.assert_allclose(a.pose[:2], [0.05, -0.03], atol=1e-3)


def test_set_dynamic_ids_must_fit_int64() -> None:
    w = lidar2d.World(walls=[[[0, 0], [4, 0]]])
    for bad in ([1e19], [2.0**63], [-1], np.array([2**63], dtype=np.uint64), [5, 5]):
        with pytest.raises(InvalidInputError, match="ids"):
            w.set_dynamic(bad, [[1.0, 1.0]] * len(bad), [0.2] * len(bad))
    w.set_dynamic([2**62], [[1.0, 1.0]], [0.2])  # a large id that fits is seen
    _, hits = w.raycast([[0.0, 1.0]], [0.0], 10.0)
    assert hits.tolist() == [2**62]


def test_scan_batch_checks_its_arguments() -> None:
    ok = (POSES, ANGLES, 10.0, np.zeros(0, np.int64), np.zeros((len(POSES), 0, 3)))
    for i, (bad, name) in enumerate(
        ((POSES[:, :2], "poses"), (ANGLES[:, None], "angles"), (-1.0, "max_range"), ([-3], "dyn_ids"), (np.zeros((2, 1, 3)), "dyn"))
    ):
        args = list(ok)
        args[i] = bad
        with pytest.raises(InvalidInputError, match=name):
            WORLD.scan_batch(*args)


def test_tracker_refuses_non_detections() -> None:
    with pytest.raises(InvalidInputError, match=r"detections\[0\] must be a Detection"):
        lidar2d.Tracker().update([1, 2], (0, 0, 0), 0.0)
    with pytest.raises(InvalidInputError, match="sequence of Detection"):
        lidar2d.Tracker().update(_detections()[0], (0, 0, 0), 0.0)
    bad = dataclasses.replace(_detections()[1], center=np.array([np.nan, 0.0]))
    with pytest.raises(InvalidInputError, match="finite"):
        lidar2d.Tracker().update([bad], (0, 0, 0), 0.0)


def test_from_laserscan_names_its_own_parameters() -> None:
    for kw, name in (({"range_min": -1.0}, "range_min"), ({"range_max": np.nan}, "range_max"), ({"range_min": 5.0, "range_max": 1.0}, "range_max")):
        with pytest.raises(InvalidInputError, match=name) as info:
            lidar2d.Scan.from_laserscan(RANGES, -np.pi, 0.07, **kw)
        assert "min_range" not in str(info.value) and "max_range" not in str(info.value).replace("range_max", "")


# --- Files: malformed and truncated logs, configs and archives ------------------------------


def _carmen_line(t: float) -> str:
    ranges = " ".join(["2.0"] * 180)
    return f"FLASER 180 {ranges} 0 0 0 0 0 0 {t} host {t}\n"


def _breezy_line(t: int) -> str:
    return " ".join([str(t), "0", str(t), str(t)] + ["0"] * 20 + ["1500"] * 682 + ["0"]) + "\n"


def _dpslam_lines(t: int) -> str:
    return f"Odometry {0.1 * t} 0 0\nLaser 3 1.0 1.5 2.0\n"


GOOD_LOGS = {
    "carmen": (read_carmen, "log.clf", "".join(_carmen_line(0.1 * i) for i in range(4))),
    "breezyslam": (read_breezyslam, "log.dat", "".join(_breezy_line(i * 100000) for i in range(4))),
    "dpslam": (read_dpslam, "log.log", "".join(_dpslam_lines(i) for i in range(4))),
}


def _corruptions(text: str) -> Iterator[tuple[str, bytes]]:
    lines = text.splitlines(keepends=True)
    yield "empty", b""
    yield "comment_only", b"# nothing here\n"
    yield "binary", bytes(range(256)) * 4
    yield "truncated_line", "".join(lines[:-1]).encode() + lines[-1][: len(lines[-1]) // 2].encode()
    # A bad token in a time, pose or odometry field of the last two lines (ranges may be
    # "no return" codes, documented per format).
    for label, token in (("nan_token", " nan "), ("word_token", " zero "), ("huge_token", " 1e400 ")):
        tail = [line.replace(" 0 ", token, 1) for line in lines[-2:]]
        yield label, "".join(lines[:-2] + tail).encode()


LOG_CASES = [(fmt, label) for fmt in GOOD_LOGS for label, _ in _corruptions(GOOD_LOGS[fmt][2])]


@pytest.mark.parametrize(("fmt", "label"), LOG_CASES, ids=[f"{f}-{c}" for f, c in LOG_CASES])
def test_malformed_log(tmp_path: Path, fmt: str, label: str) -> None:
    reader, name, text = GOOD_LOGS[fmt]
    data = dict(_corruptions(text))[label]
    path = tmp_path / name
    path.write_bytes(data)
    for read in (reader, read_log):
        try:
            log = read(path)
        except InvalidInputError as exc:
            assert name in str(exc), exc
            continue
        # Accepted: only a documented reading (bad beams are no returns, never NaN poses).
        assert len(log) > 0 and np.isfinite(log.times).all() and np.isfinite(log.odometry).all()
    if label in ("nan_token", "word_token", "huge_token", "truncated_line"):
        skipped = reader(path, on_error="skip")
        assert skipped.skipped_lines, f"{label}: on_error='skip' skipped nothing"
        assert np.isfinite(skipped.times).all()


def test_breezyslam_nan_tokens_name_the_line(tmp_path: Path) -> None:
    path = tmp_path / "exp.dat"
    path.write_text(_breezy_line(0) + _breezy_line(100000).replace(" 1500 ", " nan ", 1))
    with pytest.raises(InvalidInputError, match=r"exp\.dat: line 2"):
        read_breezyslam(path)
    assert read_breezyslam(path, on_error="skip").skipped_lines == [2]


@pytest.mark.parametrize("fmt", sorted(GOOD_LOGS))
def test_truncated_gzip_log(tmp_path: Path, fmt: str) -> None:
    reader, name, text = GOOD_LOGS[fmt]
    whole = gzip.compress((text * 50).encode())
    path = tmp_path / (name + ".gz")
    path.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(InvalidInputError, match="truncated or corrupt gzip"):
        reader(path)
    path.write_bytes(whole[:10] + b"\x00" * 40 + whole[50:])
    with pytest.raises(InvalidInputError, match=name):
        reader(path)


def test_missing_and_directory_paths(tmp_path: Path) -> None:
    for read in (read_carmen, read_breezyslam, read_dpslam, read_log, read_tum, read_relations, lidar2d.SimulationLog.load):
        for path in (tmp_path / "missing.log", tmp_path):
            with pytest.raises(InvalidInputError):
                read(path)


def _log_npz(tmp_path: Path) -> Path:
    path = tmp_path / "log.npz"
    lidar2d.Simulation(lidar2d.Scenario.paper(), seed=0).run(frames=3, progress=False).save(path)
    return path


def test_npz_archives(tmp_path: Path) -> None:
    good = _log_npz(tmp_path)
    assert len(lidar2d.SimulationLog.load(good)) == 3
    data = good.read_bytes()
    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files}
    cases: dict[str, Callable[[Path], None]] = {
        "truncated": lambda p: p.write_bytes(data[: len(data) // 2]),
        "empty": lambda p: p.write_bytes(b""),
        "not_zip": lambda p: p.write_bytes(b"PK\x03\x04 not really a zip"),
        "missing_key": lambda p: np.savez(p, **{k: v for k, v in arrays.items() if k != "times"}),
        "wrong_dtype": lambda p: np.savez(p, **{**arrays, "times": np.array(["a", "b", "c"])}),
        "wrong_shape": lambda p: np.savez(p, **{**arrays, "true_poses": arrays["true_poses"][:, :2]}),
        "nan_values": lambda p: np.savez(p, **{**arrays, "true_poses": arrays["true_poses"] * np.nan}),
        "wrong_version": lambda p: np.savez(p, **{**arrays, "format_version": np.array(99)}),
    }
    for label, write in cases.items():
        path = tmp_path / f"{label}.npz"
        write(path)
        with pytest.raises(InvalidInputError, match=label) as info:
            lidar2d.SimulationLog.load(path)
        assert type(info.value) is InvalidInputError, label


class _Bomb:
    """Unpickling it would leave a mark: the test checks that it never happens."""

    def __reduce__(self) -> tuple[Any, ...]:
        return (os.mkdir, (str(_Bomb.mark),))

    mark = Path()


def test_npz_with_a_pickled_object_is_refused_never_unpickled(tmp_path: Path) -> None:
    _Bomb.mark = tmp_path / "unpickled"
    good = _log_npz(tmp_path)
    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["name"] = np.array([_Bomb()], dtype=object)
    path = tmp_path / "pickled.npz"
    np.savez(path, **arrays, allow_pickle=True)
    with pytest.raises(InvalidInputError, match=r"pickled\.npz"):
        lidar2d.SimulationLog.load(path)
    with pytest.raises(InvalidInputError):
        read_log(path)
    assert not _Bomb.mark.exists()


TOML_CASES = {
    "syntax": b"dt = = 1\n",
    "not_utf8": b"name = \"\xff\xfe\"\n",
    "empty": b"",
    "wrong_type": b"dt = \"fast\"\n[robot]\nspeed = 0.1\n",
    "nan": b"dt = nan\n[robot]\nspeed = 0.1\n",
    "inf_speed": b"[robot]\nspeed = inf\n",
    "unknown_key": b"dtt = 0.1\n[robot]\nspeed = 0.1\n",
    "huge_frames": b"frames = 100000000000000000000\n[robot]\nspeed = 0.1\n",
    "truncated": Path(lidar2d.sim.scenario.__file__).with_name("scenarios").joinpath("paper.toml").read_bytes()[:700],
}


@pytest.mark.parametrize("label", sorted(TOML_CASES))
def test_malformed_scenario_toml(tmp_path: Path, label: str) -> None:
    path = tmp_path / f"{label}.toml"
    path.write_bytes(TOML_CASES[label])
    with pytest.raises(InvalidInputError):
        lidar2d.Scenario.from_toml(path)
    assert main(["simulate", "--scenario", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    assert not (tmp_path / "out").exists()


def test_text_formats(tmp_path: Path) -> None:
    bad_tum = tmp_path / "t.tum"
    for text in ("1 2 3\n", "0 1 2 3 0 0 0 1\nx 1 2 3 0 0 0 1\n", "0 nan 0 0 0 0 0 1\n", ""):
        bad_tum.write_text(text)
        with pytest.raises(InvalidInputError, match=r"t\.tum"):
            read_tum(bad_tum)
    rel = tmp_path / "r.relations"
    for text in ("0 1 2\n", "0 1 nan 0 0 0 0 0\n", "a b c d e f g h\n"):
        rel.write_text(text)
        with pytest.raises(InvalidInputError, match=r"r\.relations"):
            read_relations(rel)
    g2o = tmp_path / "g.g2o"
    for text in ("VERTEX_SE2 0 0 0\n", "VERTEX_SE2 0 0 0 nan\n", "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n"):
        g2o.write_text(text)
        with pytest.raises(InvalidInputError, match=r"g\.g2o"):
            lidar2d.PoseGraph.read_g2o(g2o)


@pytest.mark.parametrize("suffix", [".bag", ".mcap"])
def test_garbage_bags(tmp_path: Path, suffix: str) -> None:
    pytest.importorskip("rosbags")
    from lidar2d.io import read_rosbag

    for label, data in {"garbage": b"#ROSBAG V2.0\n" + bytes(range(256)) * 8, "empty": b""}.items():
        path = tmp_path / f"{label}{suffix}"
        path.write_bytes(data)
        with pytest.raises(InvalidInputError, match=label):
            read_rosbag(path)


def test_truncated_bag(tmp_path: Path, data_root: Path) -> None:
    pytest.importorskip("rosbags")
    from lidar2d.io import read_rosbag

    real = data_root / "ros-bags" / "oko-real-lidar-odom.bag"
    path = tmp_path / "truncated.bag"
    path.write_bytes(real.read_bytes()[: real.stat().st_size // 3])
    with pytest.raises(InvalidInputError, match="truncated"):
        read_rosbag(path)


def test_write_tum_refuses_nan_and_leaves_no_file(tmp_path: Path) -> None:
    path = tmp_path / "t.tum"
    with pytest.raises(InvalidInputError, match="poses"):
        write_tum(path, np.arange(3.0), np.full((3, 3), np.nan))
    assert not path.exists()


# --- The command line: bad input gives one error line, never a traceback --------------------


CLI_CASES: dict[str, list[str]] = {
    "simulate_frames_zero": ["simulate", "--frames", "0"],
    "simulate_seed_negative": ["simulate", "--frames", "2", "--seed", "-1"],
    "simulate_unknown_scenario": ["simulate", "--scenario", "nosuch"],
    "mission_k_zero": ["mission", "--k", "0"],
    "mission_unknown_scenario": ["mission", "--scenario", "nosuch.toml"],
    "slam_missing_log": ["slam", "{tmp}/missing.clf"],
    "slam_empty_log": ["slam", "{tmp}/empty.clf"],
    "slam_corrupt_gz": ["slam", "{tmp}/corrupt.clf.gz"],
    "slam_npz_log": ["slam", "{tmp}/garbage.npz"],
    "slam_map_resolution_nan": ["slam", "{tmp}/good.clf", "--map-resolution", "nan"],
    "slam_map_resolution_zero": ["slam", "{tmp}/good.clf", "--map-resolution", "0"],
    "slam_max_range_negative": ["slam", "{tmp}/good.clf", "--max-lidar-range", "-5"],
    "slam_threshold_inf": ["slam", "{tmp}/good.clf", "--loop-closure-threshold", "inf"],
    "evaluate_missing": ["evaluate", "--trajectory", "{tmp}/missing.tum", "--ground-truth", "{tmp}/missing.tum"],
    "evaluate_malformed": ["evaluate", "--trajectory", "{tmp}/empty.clf", "--ground-truth", "{tmp}/empty.clf"],
    "evaluate_delta_zero": ["evaluate", "--trajectory", "{tmp}/t.tum", "--ground-truth", "{tmp}/t.tum", "--delta", "0"],
}
WRITES = {"simulate", "mission", "slam"}


@pytest.mark.parametrize("label", sorted(CLI_CASES))
def test_cli_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str], label: str) -> None:
    (tmp_path / "empty.clf").write_text("")
    (tmp_path / "good.clf").write_text("".join(_carmen_line(0.1 * i) for i in range(5)))
    (tmp_path / "corrupt.clf.gz").write_bytes(gzip.compress(b"FLASER 3 1 2 3\n" * 500)[:100])
    (tmp_path / "garbage.npz").write_bytes(b"PK\x03\x04garbage")
    write_tum(tmp_path / "t.tum", np.arange(3.0), np.zeros((3, 3)))
    argv = [a.format(tmp=tmp_path) for a in CLI_CASES[label]] + ["--quiet"]
    out = tmp_path / "out"
    if argv[0] in WRITES:
        argv += ["--out", str(out)]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"lidar2d {argv[0]}: error: ") and "Traceback" not in err
    assert not out.exists()


def test_cli_usage_errors_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (["simulate"], ["simulate", "--out", "x", "--frames", "two"], ["slam"], ["nosuch"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
    assert "Traceback" not in capsys.readouterr().err


def test_read_only_and_impossible_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    targets = [tmp_path / "file" / "sub"]
    (tmp_path / "file").write_text("x")
    if Path("/sys").is_dir():
        targets.append(Path("/sys/lidar2d-out"))  # refused even to root
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o555)
        targets.append(ro / "out")
    for out in targets:
        assert main(["simulate", "--frames", "2", "--quiet", "--out", str(out)]) == 1
        assert "error" in capsys.readouterr().err
        assert not out.exists()


# --- Interrupted runs: the output is the old content or the complete new one ---------------


MISSION_FILES = {"report.md", "metrics.json", "mission.gif", "map.yaml", "tracks.jsonl"}


def _short_scenario(tmp_path: Path) -> Path:
    text = Path(lidar2d.sim.scenario.__file__).with_name("scenarios").joinpath("paper.toml").read_text()
    path = tmp_path / "short.toml"
    path.write_text(text.replace("frames = 1485", "frames = 80"))
    return path


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_mission_leaves_old_or_complete_output(tmp_path: Path, sig: int) -> None:
    out = tmp_path / "X"
    out.mkdir()
    (out / "old.txt").write_text("old")
    cmd = [sys.executable, "-m", "lidar2d.cli", "mission", "--scenario", str(_short_scenario(tmp_path)),
           "--out", str(out), "--force", "--no-table2", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    # Signal while the outputs are being written: the staging folder exists.
    while proc.poll() is None and not any(p.name.startswith(".lidar2d-partial-") for p in out.iterdir()):
        assert time.monotonic() < deadline, "the mission never started writing"
        time.sleep(0.01)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    names = {p.name for p in out.iterdir()}
    seen = f"exit status {proc.returncode}, output {sorted(names)}, stderr: {err[-3000:]}"  # for a rare failure
    assert not any(n.startswith(".") for n in names), seen  # no partial files
    assert "Traceback" not in err, seen
    if proc.returncode == -sig:
        # The signal landed after main() had returned (the test process was slow to send
        # it): the process died of it in teardown, as any finished program does.
        assert names >= MISSION_FILES, seen
    elif proc.returncode != 0:
        assert proc.returncode == 128 + sig, seen
    # A signal after the swap, or held during it (test_atomic), leaves the complete new output.
    if "old.txt" in names:
        assert proc.returncode != 0 and names == {"old.txt"} and (out / "old.txt").read_text() == "old", seen
    else:
        assert names >= MISSION_FILES, seen
    assert {p.name for p in tmp_path.iterdir()} == {"X", "short.toml"}


# --- Properties at extreme magnitudes, checked against independent oracles ------------------


def _single_linkage(points: np.ndarray, tol: float) -> list[frozenset[int]]:
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(points).query_pairs(tol, output_type="ndarray")
    n = len(points)
    from scipy.sparse import coo_matrix

    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) else coo_matrix((n, n))
    _, labels = connected_components(graph, directed=False)
    return sorted({frozenset(np.flatnonzero(labels == c).tolist()) for c in set(labels.tolist())}, key=min)


def _partition(labels: np.ndarray) -> list[frozenset[int]]:
    return sorted({frozenset(np.flatnonzero(labels == c).tolist()) for c in set(labels.tolist())}, key=min)


@given(
    st.integers(min_value=-100, max_value=9),
    st.integers(min_value=-12, max_value=2),
    st.integers(min_value=0, max_value=2**32 - 1),
)
def test_clustering_at_any_scale_matches_single_linkage(scale_exp: int, tol_exp: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    scale = 10.0**scale_exp
    pts = rng.uniform(-1, 1, (40, 2)) * scale + rng.uniform(-1, 1, 2) * scale
    tol = 0.2 * scale * 10.0**tol_exp
    pts_copy = pts.copy()
    try:
        labels = lidar2d.euclidean_clusters(pts, tol)
    except InvalidInputError as exc:
        assert "tolerance" in str(exc)
        return
    finally:
        assert np.array_equal(pts, pts_copy)
    # The oracle's inclusive test at the tolerance is exact only away from rounding: compare
    # partitions where no pair sits within 1e-9 relative of the tolerance.
    d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
    if np.any(np.abs(d - tol) <= 1e-9 * tol):
        return
    assert _partition(labels) == _single_linkage(pts, tol)


@given(st.integers(min_value=-140, max_value=9), st.integers(min_value=0, max_value=2**32 - 1))
def test_knn_at_any_scale_matches_ckdtree(scale_exp: int, seed: int) -> None:
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1, 1, (50, 2)) * 10.0**scale_exp
    d, _ = lidar2d.knn(pts, pts[:7], 4)
    assert np.isfinite(d).all()
    ref_d, _ = cKDTree(pts).query(pts[:7], 4)
    np.testing.assert_allclose(d, ref_d, rtol=1e-12, atol=0)


@given(st.floats(min_value=1e-300, max_value=1e9), st.floats(min_value=-1e9, max_value=1e9))
def test_scan_points_stay_finite_for_any_valid_range(r: float, offset: float) -> None:
    scan = lidar2d.Scan(np.array([r, np.inf, r]), np.array([-0.1, 0.0, 0.1]), max_range=math.inf)
    pts = scan.points("world", (offset, -offset, 0.3))
    assert pts.shape == (2, 2) and np.isfinite(pts).all()


def test_suite_size() -> None:
    """The number of generated cases, reported in BENCHMARKS.md ("Bad input")."""
    assert len(ARRAY_CASES) + len(SCALAR_CASES) + len(LOG_CASES) + len(TOML_CASES) + len(CLI_CASES) > 700


def test_every_public_callable_is_probed() -> None:
    probed = {k.split(".")[0].split("_")[0] for k in [*CALLS, *SCALARS]} | {"classify", "knn", "euclidean", "jump", "match"}
    probed |= {k.split(".")[0] for k in [*CALLS, *SCALARS]} | set(OBJECT_CASES)
    takes_input = {
        n for n in lidar2d.__all__
        if callable(getattr(lidar2d, n))
        and not (isinstance(getattr(lidar2d, n), type) and issubclass(getattr(lidar2d, n), BaseException))
        and not dataclasses.is_dataclass(getattr(lidar2d, n))
        and n != "Behavior"  # the abstract base of Wander, Waypoints and Pursuer
        and not (isinstance(getattr(lidar2d, n), type) and issubclass(getattr(lidar2d, n), enum.Enum))
    }
    missing = {n for n in takes_input if n not in probed}
    assert not missing, f"public callables without a bad-input case: {sorted(missing)}"


OBJECT_CASES: dict[str, tuple[Callable[[], Any], str]] = {
    # Objects of the wrong type where the API takes a log, a scenario, a world, a scan, ...
    "Simulation": (lambda: lidar2d.Simulation("paper"), "scenario"),  # type: ignore[arg-type]
    "run_perception": (lambda: lidar2d.run_perception(None), "log"),  # type: ignore[arg-type]
    "evaluate_perception": (lambda: lidar2d.evaluate_perception("log.npz"), "log"),  # type: ignore[arg-type]
    "Crowd": (lambda: lidar2d.Crowd([1], WORLD), "pedestrians"),  # type: ignore[list-item]
    "Pedestrian": (lambda: lidar2d.Pedestrian([np.nan, 0, 0]), "pose"),
    "Waypoints": (lambda: lidar2d.Waypoints([[0, 0], [np.inf, 1]]), "waypoints"),
    "Wander": (lambda: lidar2d.Wander(turn_rate=np.nan), "turn_rate"),
    "Pursuer": (lambda: lidar2d.Pursuer(standoff=-1.0), "standoff"),
    "Scenario": (lambda: lidar2d.Scenario.from_dict({**lidar2d.Scenario.paper().to_dict(), "dt": math.nan}), "dt"),
    "SimulationLog": (lambda: lidar2d.SimulationLog.load(42), "42"),  # type: ignore[arg-type]
    "Slam.add_scan": (lambda: lidar2d.Slam().add_scan(RANGES), "scan"),  # type: ignore[arg-type]
    "OccupancyGrid.insert_scan": (lambda: lidar2d.OccupancyGrid().insert_scan(None, (0, 0, 0)), "scan"),  # type: ignore[arg-type]
    "match_scan": (lambda: lidar2d.match_scan(None, P, (0, 0, 0)), "submap"),  # type: ignore[arg-type]
    "Lidar.scan": (lambda: lidar2d.Lidar().scan(None, (0, 0, 0)), "world"),  # type: ignore[arg-type]
    "Tracker.update": (lambda: lidar2d.Tracker().update(None, (0, 0, 0), 0.0), "detections"),  # type: ignore[arg-type]
    "PoseGraph.add_edge": (lambda: lidar2d.PoseGraph().add_edge(0, 1, (1, 0, 0), np.eye(3)), "0"),
    "DiffDriveRobot": (lambda: lidar2d.DiffDriveRobot(model="kinematic-ish"), "model"),  # type: ignore[arg-type]
    "Localizer": (lambda: lidar2d.Localizer("map.yaml"), "map"),  # type: ignore[arg-type]
    "Localizer.update": (lambda: lidar2d.Localizer(_map()).update(RANGES), "scan"),  # type: ignore[arg-type]
}


@pytest.mark.parametrize("name", sorted(OBJECT_CASES))
def test_wrong_objects(name: str) -> None:
    fn, named = OBJECT_CASES[name]
    with pytest.raises(InvalidInputError) as info:
        fn()
    assert named in str(info.value), info.value
