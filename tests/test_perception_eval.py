from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import lidar2d
from lidar2d import Detection, Scenario, Simulation, Track
from lidar2d.perception.config import ClassifierConfig
from lidar2d.perception.detections import Detections
from lidar2d.perception.pipeline import PerceptionFrame, run_perception
from lidar2d.perception.scores import evaluate_perception
from lidar2d.perception.tracking import with_track_classes

CLASS = {"wall": "wall", "box": "square", "circle": "circle", "pedestrian": "circle"}


@pytest.fixture(scope="module")
def log() -> lidar2d.SimulationLog:
    return Simulation(Scenario.paper(), seed=0).run(frames=300, progress=False)


def oracle_frames(log: lidar2d.SimulationLog) -> list[PerceptionFrame]:
    """Perception that is exactly the ground truth: one cluster per object."""
    col = {int(o): j for j, o in enumerate(log.object_ids)}
    frames = []
    for i, scan in enumerate(log.scans):
        labels = np.array([col.get(int(h), -1) for h in scan.hit_ids])
        labels[~scan.valid] = -1
        pose = log.true_poses[i]
        c, s = np.cos(pose[2]), np.sin(pose[2])
        dets, tracks = [], []
        for j, kind in enumerate(log.object_kinds):
            xy = log.object_poses[i, j, :2] - pose[:2]
            centre = np.array([c * xy[0] + s * xy[1], -s * xy[0] + c * xy[1]])
            size = tuple(log.object_sizes[j][: 2 if kind == "box" else 1])
            n = int(np.sum(labels == j))
            dets.append(Detection(CLASS[kind] if n else "empty", centre, size, n, 0.0, "robot", j))
            if kind != "wall":
                tracks.append(
                    Track(j, CLASS[kind], log.object_poses[i, j, :2].copy(), log.object_velocities[i, j].copy(),
                          np.eye(4), size, i + 1, 0, i + 1, True, kind == "pedestrian", j)
                )
        frames.append(PerceptionFrame(labels, dets, tracks))
    return frames


def test_ground_truth_scores_perfectly(log: lidar2d.SimulationLog) -> None:
    m = evaluate_perception(log, oracle_frames(log))
    for key in ("purity", "precision", "recall", "class_accuracy", "moving_accuracy", "mota"):
        assert m[key] == 1.0, key
    for key in ("over_segmentation", "under_segmentation", "circle_radius_error", "box_side_error",
                "wall_length_error", "motp"):
        assert m[key] == 0.0, key
    assert m["id_switches"] == 0 and m["ground_truth"] > 0


def test_errors_are_counted(log: lidar2d.SimulationLog) -> None:
    frames = oracle_frames(log)
    # Swap two track ids halfway: one switch for each of the two objects.
    for pf in frames[150:]:
        a, b = pf.tracks[-2], pf.tracks[-1]
        pf.tracks[-2], pf.tracks[-1] = replace(a, id=b.id), replace(b, id=a.id)
    # Mislabel every circle as a square in one frame.
    pf = frames[10]
    pf.detections[:] = [Detection("square", d.center, (1.0, 1.0), d.n_points, 0.0, "robot", d.label)
                        if d.kind == "circle" else d for d in pf.detections]
    m = evaluate_perception(log, frames)
    assert m["id_switches"] == 2
    assert m["class_accuracy"] < 1.0
    assert m["confusion"][2][1] > 0  # true circles predicted as squares


def test_pipeline_meets_the_issue_targets_on_the_paper_scenario(log: lidar2d.SimulationLog) -> None:
    m = evaluate_perception(log, method="fit")
    assert m["class_accuracy"] >= 0.98
    assert m["circle_radius_error"] <= 0.01
    assert m["box_side_error"] <= 0.03
    assert m["moving_accuracy"] >= 0.99
    assert m["mota"] >= 0.95


def test_paper_method_runs_and_is_scored(log: lidar2d.SimulationLog) -> None:
    frames = run_perception(log, method="paper", clustering="knn", k=100)
    m = evaluate_perception(log, frames)
    assert 0.0 <= m["class_accuracy"] <= 1.0
    assert sum(map(sum, m["confusion"])) > 0


def test_bad_input(log: lidar2d.SimulationLog) -> None:
    with pytest.raises(lidar2d.InvalidInputError, match="one entry per frame"):
        evaluate_perception(log, [])
    with pytest.raises(lidar2d.InvalidInputError, match="poses"):
        run_perception(log, poses=np.zeros((3, 3)))
    with pytest.raises(lidar2d.InvalidInputError, match="clustering"):
        run_perception(log, clustering="dbscan")  # type: ignore[arg-type]
    with pytest.raises(lidar2d.InvalidInputError, match="need frames=None"):
        evaluate_perception(log, oracle_frames(log), method="fit")


def test_timings_are_accumulated_per_stage(log: lidar2d.SimulationLog) -> None:
    timings = {"clustering": 1.0, "other": 2.0}
    frames = run_perception(log, timings=timings)
    assert set(timings) == {"clustering", "classification", "tracking", "other"}
    assert timings["clustering"] > 1.0
    assert timings["classification"] > 0.0 and timings["tracking"] > 0.0
    assert timings["other"] == 2.0
    plain = run_perception(log)
    for a, b in zip(frames, plain, strict=True):
        assert np.array_equal(a.labels, b.labels)
        assert [(d.kind, d.size) for d in a.detections] == [(d.kind, d.size) for d in b.detections]


def test_pipeline_equals_the_documented_steps(log: lidar2d.SimulationLog) -> None:
    # run_perception (the per-frame chain in the core, frames over threads) against the
    # documented public steps done by hand.
    frames = run_perception(log, workers=2)
    tracker = lidar2d.Tracker()
    for i, (scan, pf) in enumerate(zip(log.scans, frames, strict=True)):
        pts = scan.points("robot")
        labels = np.full(len(scan), -1, dtype=np.int64)
        labels[scan.valid] = lidar2d.euclidean_clusters(pts, 0.15)
        labels = lidar2d.perception.clustering.link_along_scan(
            scan, labels, sigma=0.01, min_size=3, sparse_length=1.15 * ClassifierConfig().max_box_side
        )
        labels_v = labels[scan.valid]
        ends = lidar2d.perception.clustering.free_ends(np.where(scan.valid, scan.ranges, np.inf), labels)
        step = float(abs(scan.angles[1] - scan.angles[0]))
        det = lidar2d.classify(pts, labels_v, "fit", frame="robot", sensor_origin=scan.mount[:2],
                               beam_step=step, free_ends=ends)
        tracks = tracker.update(det, log.true_poses[i], float(log.times[i]))
        det = list(with_track_classes(Detections.from_list(det), tracks, ClassifierConfig().track_class_hits))
        assert np.array_equal(pf.labels, labels)
        assert len(pf.detections) == len(det)
        for a, b in zip(pf.detections, det, strict=True):
            assert (a.kind, a.size, a.n_points, a.residual, a.label, a.occluded, a.extra) == (
                b.kind, b.size, b.n_points, b.residual, b.label, b.occluded, b.extra)
            assert np.array_equal(a.center, b.center) and np.array_equal([a.angle], [b.angle], equal_nan=True)
        assert [(t.id, t.kind, t.size, t.hits, t.confirmed, t.moving, t.detection) for t in pf.tracks] == [
            (t.id, t.kind, t.size, t.hits, t.confirmed, t.moving, t.detection) for t in tracks]
        for a, b in zip(pf.tracks, tracks, strict=True):
            assert np.array_equal(a.position, b.position) and np.array_equal(a.covariance, b.covariance)


@pytest.mark.parametrize("clustering", ["knn", "jump"])
def test_other_clusterings_equal_their_public_functions(log: lidar2d.SimulationLog, clustering: str) -> None:
    frames = run_perception(log, clustering=clustering, method="paper", k=50, workers=1)
    for scan, pf in list(zip(log.scans, frames))[::10]:
        pts = scan.points("robot")
        if clustering == "knn":
            labels_v = lidar2d.knn_clusters(pts, 50, 0.15, 3)
        else:
            labels_v = lidar2d.jump_segments(scan, sigma=0.01, min_size=3)[scan.valid]
        assert np.array_equal(pf.labels[scan.valid], labels_v)
        det = lidar2d.classify(pts, labels_v, "paper", frame="robot")
        assert [(d.kind, d.size, d.extra) for d in pf.detections] == [(d.kind, d.size, d.extra) for d in det]
