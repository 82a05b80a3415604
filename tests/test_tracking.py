from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

import lidar2d
from lidar2d import Detection, Tracker
from lidar2d._core import linear_assignment


@pytest.mark.parametrize("shape", [(1, 1), (5, 5), (4, 9), (9, 4), (30, 30)])
def test_linear_assignment_matches_scipy(rng: np.random.Generator, shape: tuple[int, int]) -> None:
    for _ in range(10):
        cost = rng.uniform(0, 10, shape)
        rows, cols = linear_assignment(cost)
        r_ref, c_ref = linear_sum_assignment(cost)
        assert cost[rows, cols].sum() == pytest.approx(cost[r_ref, c_ref].sum(), rel=1e-12)
        np.testing.assert_array_equal(rows, np.sort(rows))
        assert len(set(cols.tolist())) == len(cols) == min(shape)


def test_linear_assignment_with_forbidden_pairs() -> None:
    cost = np.array([[np.inf, 1.0, 5.0], [2.0, np.inf, 1.0]])
    _rows, cols = linear_assignment(cost)
    _r_ref, c_ref = linear_sum_assignment(cost)
    np.testing.assert_array_equal(cols, c_ref)
    with pytest.raises(lidar2d.InvalidInputError, match="infeasible"):
        linear_assignment(np.array([[np.inf, np.inf], [1.0, 2.0]]))
    with pytest.raises(lidar2d.InvalidInputError):
        linear_assignment(np.array([[np.nan]]))


def circle(x: float, y: float, r: float = 0.2, frame: str = "world") -> Detection:
    return Detection("circle", np.array([x, y]), (r,), 10, 0.0, frame)


def test_constant_velocity_target_is_tracked_and_moving(rng: np.random.Generator) -> None:
    # The target moves exactly at constant velocity: a small acceleration noise fits it.
    tracker = Tracker(measurement_noise=0.02, acceleration_noise=0.05)
    v = np.array([0.3, -0.1])
    dt = 0.1
    for k in range(80):
        p = np.array([-2.0, 1.0]) + v * k * dt + rng.normal(0, 0.01, 2)
        tracks = tracker.update([circle(*p), circle(3.0, 3.0)], (0.0, 0.0, 0.0), k * dt)
    assert len(tracks) == 2
    mover, still = sorted(tracks, key=lambda t: -t.speed)
    np.testing.assert_allclose(mover.velocity, v, atol=0.03)
    np.testing.assert_allclose(mover.position, [-2.0, 1.0] + v * 79 * dt, atol=0.03)
    assert mover.moving and mover.confirmed and mover.hits == 80
    assert not still.moving and still.speed < 0.02
    assert mover.id != still.id and mover.kind == "circle" and mover.size == pytest.approx((0.2,))


def test_detections_are_lifted_with_the_robot_pose() -> None:
    tracker = Tracker()
    det = circle(1.0, 0.0, frame="robot")
    (track,) = tracker.update([det], (2.0, 3.0, np.pi / 2), 0.0)
    np.testing.assert_allclose(track.position, [2.0, 4.0], atol=1e-12)


def test_birth_confirmation_and_deletion() -> None:
    tracker = Tracker(confirm_hits=3, max_misses=2)
    pose = (0.0, 0.0, 0.0)
    t = [tracker.update([circle(1.0, 1.0)], pose, 0.1 * k) for k in range(3)]
    assert [tr[0].confirmed for tr in t] == [False, False, True]
    assert len({tr[0].id for tr in t}) == 1
    assert len(tracker.update([], pose, 0.3)) == 1  # one miss
    assert len(tracker.update([], pose, 0.4)) == 1  # two misses
    assert tracker.update([], pose, 0.5) == []  # deleted
    # A tentative track dies at its first miss.
    tracker.update([circle(5.0, 5.0)], pose, 0.6)
    assert tracker.update([], pose, 0.7) == []


def test_walls_are_not_tracked_and_gate_splits_far_detections() -> None:
    tracker = Tracker(gate=0.5, confirm_hits=1)
    wall = Detection("wall", np.array([0.0, 4.0]), (10.0,), 100, 0.01, "world")
    tracker.update([wall, circle(0.0, 0.0)], (0.0, 0.0, 0.0), 0.0)
    tracks = tracker.update([wall, circle(2.0, 0.0)], (0.0, 0.0, 0.0), 0.1)
    assert len(tracks) == 2 and all(t.kind == "circle" for t in tracks)
    assert sorted(t.detection for t in tracks) == [-1, 1]


def test_crossing_targets_keep_their_ids() -> None:
    tracker = Tracker(measurement_noise=0.02)
    dt = 0.1
    ids = []
    for k in range(60):
        a = np.array([-3.0 + 0.3 * k * dt, 0.0])
        b = np.array([0.0, -3.0 + 0.3 * k * dt])
        tracks = tracker.update([circle(*a), circle(*b)], (0.0, 0.0, 0.0), k * dt)
        by_pos = {t.id: t.position for t in tracks}
        ids.append(min(by_pos, key=lambda i: np.linalg.norm(by_pos[i] - a)))
    assert len(set(ids)) == 1


def test_moving_label_has_hysteresis() -> None:
    tracker = Tracker(moving_speed=0.2, static_speed=0.1, min_age_moving=0, measurement_noise=0.01)
    dt = 0.1
    x = 0.0
    labels = []
    for k in range(120):
        speed = 0.4 if k < 40 else 0.15  # above, then between the thresholds
        x += speed * dt
        (track,) = tracker.update([circle(x, 0.0)], (0.0, 0.0, 0.0), k * dt)
        labels.append(track.moving)
    assert labels[39] and labels[-1]  # stays moving at 0.15 m/s, between the thresholds
    tracker2 = Tracker(moving_speed=0.2, static_speed=0.1, min_age_moving=0, measurement_noise=0.01)
    x = 0.0
    for k in range(80):
        x += 0.15 * dt
        (track,) = tracker2.update([circle(x, 0.0)], (0.0, 0.0, 0.0), k * dt)
    assert not track.moving  # never above moving_speed: static


def test_occluded_detections_do_not_start_or_move_tracks() -> None:
    tracker = Tracker()
    occ = Detection("square", np.array([1.0, 1.0]), (1.0, 1.0, 0.0), 10, 0.0, "world", occluded=True)
    assert tracker.update([occ], (0.0, 0.0, 0.0), 0.0) == []
    full = Detection("square", np.array([1.0, 1.0]), (1.0, 1.0, 0.0), 10, 0.0, "world")
    tracker.update([full], (0.0, 0.0, 0.0), 0.1)
    shifted = Detection("square", np.array([1.3, 1.0]), (0.4, 0.4, 0.0), 10, 0.0, "world", occluded=True)
    (track,) = tracker.update([shifted], (0.0, 0.0, 0.0), 0.2)
    assert track.hits == 2 and track.position[0] < 1.05
    assert track.size == pytest.approx((1.0, 1.0, 0.0))


def test_a_partly_hidden_walker_off_the_map_is_tracked() -> None:
    # A walker half hidden behind a shelf: occluded circle fits whose centres are right.
    def walker(k: int) -> Detection:
        return Detection("circle", np.array([0.1 * k, 2.0]), (0.25,), 8, 0.0, "world", occluded=True)

    off_map, no_map, on_map = Tracker(), Tracker(), Tracker()
    for k in range(20):
        tracks = off_map.update([walker(k)], (0.0, 0.0, 0.0), 0.1 * k, mapped=[0.0])
        assert not no_map.update([walker(k)], (0.0, 0.0, 0.0), 0.1 * k)  # unknown: no seed
        assert not on_map.update([walker(k)], (0.0, 0.0, 0.0), 0.1 * k, mapped=[1.0])  # a post's edge
    (track,) = tracks
    assert track.confirmed and track.moving and track.hits == 20
    np.testing.assert_allclose(track.position, [1.9, 2.0], atol=0.05)


@pytest.mark.parametrize(
    "kwargs,match",
    [({"gate": 0.0}, "gate"), ({"confirm_hits": 0}, "confirm_hits"), ({"static_speed": 1.0}, "static_speed")],
)
def test_bad_config(kwargs: dict, match: str) -> None:
    with pytest.raises(lidar2d.InvalidInputError, match=match):
        Tracker(**kwargs)


def test_bad_update() -> None:
    tracker = Tracker()
    tracker.update([], (0.0, 0.0, 0.0), 1.0)
    with pytest.raises(lidar2d.InvalidInputError, match="time"):
        tracker.update([], (0.0, 0.0, 0.0), 0.5)
    with pytest.raises(lidar2d.InvalidInputError, match="robot_pose"):
        tracker.update([], (0.0, 0.0), 2.0)
    with pytest.raises(lidar2d.InvalidInputError, match="finite"):
        tracker.update([circle(np.nan, 0.0)], (0.0, 0.0, 0.0), 3.0)
    with pytest.raises(lidar2d.InvalidInputError, match=r"detections\[0\]"):
        tracker.update([1, 2], (0.0, 0.0, 0.0), 4.0)  # type: ignore[list-item]


def test_tracks_are_arrays_and_records() -> None:
    # The arrays of Tracks (the tracker's output for other components, e.g. a moving mask)
    # agree with its Track records, and a frame's Detections feed the tracker as a list does.
    from lidar2d.perception.detections import Detections

    by_list, by_arrays = Tracker(), Tracker()
    for k in range(12):
        dets = [circle(0.3 * k * 0.1, 1.0, frame="robot"), circle(-2.0, 0.5, r=0.4, frame="robot")]
        a = by_list.update(dets, (0.5, 0.0, 0.3), 0.1 * k)
        b = by_arrays.update(Detections.from_list(dets), (0.5, 0.0, 0.3), 0.1 * k)
    assert [(t.id, t.size, t.moving) for t in a] == [(t.id, t.size, t.moving) for t in b]
    np.testing.assert_array_equal(a.positions, np.array([t.position for t in a]))
    np.testing.assert_array_equal(a.moving, [t.moving for t in a])
    np.testing.assert_array_equal(a.confirmed, [True, True])
    assert a.ids.tolist() == [t.id for t in a] and a.detections.tolist() == [0, 1]
    assert a[0].moving and not a[1].moving
    assert "2 live" in repr(a)


def test_a_whole_log_in_one_call_is_update_frame_by_frame() -> None:
    # 200 frames of a generated warehouse (boxes, shelves, walkers) with map shares and
    # map-sized flags given: update_frames gives the tracks of update called frame by frame,
    # and the detections that with_track_classes (numpy, written apart) gives them.
    from lidar2d.perception.pipeline import perceive_scans
    from lidar2d.perception.tracking import with_track_classes
    from lidar2d.sim.generate import generate_scenario

    sc = generate_scenario("warehouse", 1, frames=200)
    log = lidar2d.Simulation(sc, seed=sc.seed).run(progress=False)
    dets = [d for _, d in perceive_scans(log.scans, classifier=lidar2d.ClassifierConfig(range_noise=0.02))]
    rng = np.random.default_rng(3)
    mapped = [np.where(rng.random(len(d)) < 0.2, np.nan, rng.random(len(d))) for d in dets]
    sized = [rng.random(len(d)) < 0.3 for d in dets]
    batch = Tracker().update_frames(dets, log.true_poses, log.times, mapped=mapped, map_sized=sized, class_hits=10)
    one_by_one = Tracker()
    changed = 0
    for i, d in enumerate(dets):
        tracks = one_by_one.update(d, log.true_poses[i], log.times[i], mapped=mapped[i], map_sized=sized[i])
        want = with_track_classes(d, tracks, 10)
        got, got_tracks = batch[i]
        changed += want is not d
        for name in ("ids", "positions", "velocities", "covariances", "sizes", "hits", "misses", "ages", "kind_codes",
                     "confirmed", "moving", "partial", "detections"):
            np.testing.assert_array_equal(getattr(got_tracks, name), getattr(tracks, name), err_msg=name)
        for name in ("kind_codes", "centers", "sizes", "size_len", "extra_mask"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    assert changed > 10 and sum(len(t) for _, t in batch) > 500


def test_bad_update_frames() -> None:
    tracker = Tracker()
    frame = [circle(1.0, 0.0)]
    with pytest.raises(lidar2d.InvalidInputError, match="robot_poses"):
        tracker.update_frames([frame, frame], [(0.0, 0.0, 0.0)], [0.0, 0.1])
    with pytest.raises(lidar2d.InvalidInputError, match="time must not decrease"):
        tracker.update_frames([frame, frame], [(0.0, 0.0, 0.0)] * 2, [0.1, 0.0])
    with pytest.raises(lidar2d.InvalidInputError, match="mapped"):
        tracker.update_frames([frame], [(0.0, 0.0, 0.0)], [0.0], mapped=[np.array([1.5])])
    with pytest.raises(lidar2d.InvalidInputError, match="map_sized"):
        tracker.update_frames([frame], [(0.0, 0.0, 0.0)], [0.0], map_sized=[np.array([1])])
    with pytest.raises(lidar2d.InvalidInputError, match="class_hits"):
        tracker.update_frames([frame], [(0.0, 0.0, 0.0)], [0.0], class_hits=-1)
    assert len(tracker) == 0  # nothing was tracked from the refused calls
    ((_, tracks),) = tracker.update_frames([frame], [(0.0, 0.0, 0.0)], [0.0], mapped=[None])
    assert len(tracks) == 1
    with pytest.raises(lidar2d.InvalidInputError, match="time must not decrease"):
        tracker.update_frames([frame], [(0.0, 0.0, 0.0)], [-1.0])
    assert tracker.update_frames([], np.zeros((0, 3)), []) == []
