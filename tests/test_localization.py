"""Localization in a known map: global localization, tracking, kidnapping, people in the
scan, turned maps and bad input. The map is the paper room's, built from true poses; the
runs are other seeds of the simulator, which knows the truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lidar2d
from lidar2d import Localizer, OccupancyGrid, Scan, Scenario, Simulation
from lidar2d.localization.run import run_localizer


def _error(pose: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    return math.hypot(pose[0] - truth[0], pose[1] - truth[1]), abs((pose[2] - truth[2] + math.pi) % (2 * math.pi) - math.pi)


@pytest.fixture(scope="module")
def room_map() -> OccupancyGrid:
    log = Simulation(Scenario.paper(), seed=0).run(frames=1400, progress=False)
    grid = OccupancyGrid(resolution=20.0)
    for k in range(0, len(log), 10):
        grid.insert_scan(log.scans[k], log.true_poses[k])
    return grid


def test_global_localization_then_tracking(room_map) -> None:
    log = Simulation(Scenario.paper(), seed=7, random_start=True).run(frames=80, progress=False)
    run = run_localizer(Localizer(room_map), log.scans, log.odometry_poses)
    st = run.statuses
    first = st.index("tracking")
    # Confirmed over more than one scan, within half a second: no other place is a rival.
    assert 1 <= first <= 5 and set(st[:first]) == {"searching"}
    assert all(s == "tracking" for s in st[first:])
    errors = [_error(r.pose, t) for r, t in zip(run.results[first:], log.true_poses[first:])]
    assert max(d for d, _ in errors) < 0.05 and max(a for _, a in errors) < math.radians(1.0)
    assert np.sqrt(np.mean([d**2 for d, _ in errors])) < 0.02
    assert run.localized_at() == [first]
    r = run.results[-1]
    assert r.covariance.shape == (3, 3) and 0 < r.covariance[0, 0] < 1e-3 and r.agreement > 0.8


def test_tracking_from_a_rough_initial_pose_without_odometry(room_map) -> None:
    log = Simulation(Scenario.paper(), seed=3).run(frames=60, progress=False)
    start = log.true_poses[0] + [0.3, -0.2, math.radians(8.0)]
    loc = Localizer(room_map, initial_pose=start)
    run = run_localizer(loc, log.scans)  # constant velocity, no odometry
    assert run.statuses == ["tracking"] * len(log)
    assert max(_error(r.pose, t)[0] for r, t in zip(run.results, log.true_poses)) < 0.05


def test_a_kidnapping_is_detected_and_recovered(room_map) -> None:
    log = Simulation(Scenario.paper(), seed=5, random_start=True, kidnap_frame=40).run(frames=110, progress=False)
    assert log.kidnap_frame == 40
    jump = _error(log.true_poses[40], log.true_poses[39])[0]
    odo = _error(log.odometry_poses[40], log.odometry_poses[39])[0]
    assert jump > 2.0 and odo < 0.05  # the wheels do not feel the teleport
    run = run_localizer(Localizer(room_map), log.scans, log.odometry_poses)
    st = run.statuses
    assert st[39] == "tracking"
    lost = run.lost_at()
    assert len(lost) == 1 and 40 <= lost[0] <= 42
    back = next(i for i in range(lost[0], len(st)) if st[i] == "tracking")
    assert back - 40 <= 50  # within 5 s of data
    assert all(s == "tracking" for s in st[back:])
    # Never a trusted pose at the wrong place: every tracking scan is within 5 cm.
    for r, t in zip(run.results, log.true_poses):
        if r.status == "tracking":
            assert _error(r.pose, t)[0] < 0.05
    assert run.localized_at()[-1] == back


def test_people_in_the_scan_do_not_pull_the_pose(room_map) -> None:
    log = Simulation(Scenario.paper(), seed=2).run(frames=40, progress=False)
    rng = np.random.default_rng(0)
    loc = Localizer(room_map, initial_pose=log.true_poses[0])
    worst = 0.0
    for k in range(len(log)):
        scan = log.scans[k]
        # A crowd: a quarter of the beams blocked by people 0.5-2 m away, in a block.
        r = scan.ranges.copy()
        a0 = rng.integers(len(r))
        block = (np.arange(len(r) // 4) + a0) % len(r)
        r[block] = np.minimum(r[block], rng.uniform(0.5, 2.0, len(block)))
        out = loc.update(Scan(r, scan.angles, time=scan.time, max_range=scan.max_range), log.odometry_poses[k])
        assert out.status == "tracking" and out.contradiction < 0.05
        worst = max(worst, _error(out.pose, log.true_poses[k])[0])
    assert worst < 0.03


def test_a_turned_map_gives_world_poses(room_map) -> None:
    # The same map laid out along axes turned by 25 deg (a map_server origin with a yaw).
    yaw = math.radians(25.0)
    p = room_map.probabilities
    x0, y0 = room_map.origin
    turned = OccupancyGrid.from_probabilities(
        p, room_map.resolution, origin=(x0 + 3.0, y0 - 1.0, yaw)
    )
    c, s = math.cos(yaw), math.sin(yaw)

    def to_turned(pose: np.ndarray) -> np.ndarray:
        x, y = pose[0] - x0, pose[1] - y0
        return np.array([x0 + 3.0 + c * x - s * y, y0 - 1.0 + s * x + c * y, pose[2] + yaw])

    log = Simulation(Scenario.paper(), seed=4).run(frames=20, progress=False)
    loc = Localizer(turned, initial_pose=to_turned(log.true_poses[0]))
    for k in range(len(log)):
        out = loc.update(log.scans[k], log.odometry_poses[k])
        assert out.status == "tracking"
        assert _error(out.pose, to_turned(log.true_poses[k]))[0] < 0.05


def test_bad_input(room_map, tmp_path) -> None:
    with pytest.raises(lidar2d.InvalidInputError, match="OccupancyGrid"):
        Localizer(np.zeros((10, 10)))
    with pytest.raises(lidar2d.InvalidInputError, match="outside the map"):
        Localizer(room_map, initial_pose=(100.0, 0.0, 0.0))
    with pytest.raises(lidar2d.InvalidInputError, match="inside a wall"):
        Localizer(room_map, initial_pose=(5.0, 0.0, 0.0))
    with pytest.raises(lidar2d.InvalidInputError, match="initial_pose"):
        Localizer(room_map, initial_pose=(np.nan, 0.0, 0.0))
    with pytest.raises(lidar2d.InvalidInputError, match="unknown Localizer setting"):
        Localizer(room_map, confirm_scan=2)
    with pytest.raises(lidar2d.InvalidInputError, match="min_agreement"):
        Localizer(room_map, min_agreement=1.5)
    with pytest.raises(lidar2d.InvalidInputError, match="search_peaks"):
        Localizer(room_map, search_peaks=0)
    with pytest.raises(lidar2d.InvalidInputError, match="rival_margin"):
        Localizer(room_map, rival_margin=-0.1)
    with pytest.raises(lidar2d.InvalidInputError, match="no occupied cell"):
        Localizer(OccupancyGrid.from_probabilities(np.zeros((20, 20)), 10.0))
    # A file that is not a map.
    (tmp_path / "x.yaml").write_text("- a list\n")
    with pytest.raises(lidar2d.InvalidInputError):
        OccupancyGrid.load_map_server(tmp_path / "x.yaml")
    # A scan without any valid return while tracking: "lost" at the motion prediction, no
    # jump; the next good scan tracks again.
    log = Simulation(Scenario.paper(), seed=1).run(frames=10, progress=False)
    loc = Localizer(room_map, initial_pose=log.true_poses[0])
    for k in range(5):
        assert loc.update(log.scans[k], log.odometry_poses[k]).status == "tracking"
    blind = Scan(np.full(len(log.angles), np.inf), log.angles, time=log.times[5], max_range=log.max_range)
    out = loc.update(blind, log.odometry_poses[5])
    assert out.status == "lost" and _error(out.pose, log.true_poses[5])[0] < 0.05
    assert out.covariance[0, 0] >= 0.01
    assert loc.update(log.scans[6], log.odometry_poses[6]).status == "tracking"
    with pytest.raises(lidar2d.InvalidInputError, match="Scan"):
        loc.update(log.ranges[7])
    with pytest.raises(lidar2d.InvalidInputError, match="odometry"):
        loc.update(log.scans[7], (0.0, np.inf, 0.0))
    # Searching without a valid return: no pose at all.
    fresh = Localizer(room_map)
    out = fresh.update(blind)
    assert out.status == "searching" and out.pose is None and np.isinf(out.covariance).all()


def test_cli_localizes_a_simulation_log(room_map, tmp_path, capsys) -> None:
    import json

    from lidar2d.cli import main
    from lidar2d.io import read_tum

    room_map.save_map_server(tmp_path / "room")
    Simulation(Scenario.paper(), seed=9, random_start=True, kidnap_frame=30).run(frames=70, progress=False).save(tmp_path / "log.npz")
    out = tmp_path / "out"
    args = ["localize", str(tmp_path / "log.npz"), "--map", str(tmp_path / "room.yaml"), "--out", str(out), "--quiet"]
    assert main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scans"] == 70 and len(summary["localized_at_s"]) == 2 and len(summary["lost_at_s"]) == 1
    assert 3.0 <= summary["lost_at_s"][0] <= 3.3 and summary["latency_ms"]["p99"] > 0
    times, poses = read_tum(out / "trajectory.tum")
    assert len(times) == summary["statuses"]["tracking"] and poses.shape == (len(times), 3)
    assert (out / "localize.png").stat().st_size > 0
    csv = (out / "localization.csv").read_text().splitlines()
    assert len(csv) == 71 and csv[0].split(",")[7] == "hypotheses"
    assert "2 (re)localizations, 1 losses" in capsys.readouterr().out
    # A start inside a wall is refused before any work, and nothing is written.
    bad = ["localize", str(tmp_path / "log.npz"), "--map", str(tmp_path / "room.yaml"), "--out", str(tmp_path / "o2"), "--initial", "5", "0", "0"]
    assert main(bad) == 1
    assert "inside a wall" in capsys.readouterr().err and not (tmp_path / "o2").exists()


def test_random_start_and_kidnap_are_reproducible_and_free() -> None:
    sc = Scenario.paper()
    a = Simulation(sc, seed=11, random_start=True, kidnap_frame=5).run(frames=10, progress=False)
    b = Simulation(sc, seed=11, random_start=True, kidnap_frame=5).run(frames=10, progress=False)
    np.testing.assert_array_equal(a.true_poses, b.true_poses)
    assert not np.allclose(a.true_poses[0], sc.robot.pose)
    world = a.world
    dist, _ = world.surface_distances(a.true_poses[[0, 5], :2])
    assert dist.min() >= sc.robot.radius
    with pytest.raises(lidar2d.InvalidInputError, match="kidnap_frame"):
        Simulation(sc, kidnap_frame=0)


def test_a_jump_no_robot_makes_is_not_tracked(room_map) -> None:
    """A robot set down at the point-symmetric place of a pose near its own (the paper room
    is symmetric but for its boxes): the scans fit the map 0.6 m from the prediction, within
    the tracking window. A jump of 6 m/s is a place that looks alike, not motion: the
    localizer loses the pose and finds the robot again by the global search."""
    sim = Simulation(Scenario.paper(), seed=1)
    world, lidar = sim.world, lidar2d.Lidar(beams=720, seed=0)
    a = np.array([3.0, 1.2, 0.3])
    moved = a + [0.1, 0.6, -0.4]
    b = np.array([-moved[0], -moved[1], moved[2] + math.pi])  # whose twin lies 0.6 m from a
    poses = np.vstack([a + [0.01 * k, 0.0, 0.0] for k in range(5)] + [b] * 30)
    ranges, _ = lidar.measure(world, poses)
    scans = [Scan(r, lidar.angles, time=0.1 * k) for k, r in enumerate(ranges)]
    # The case is exercised: from a start near it, the scans from b fit the twin place.
    twin = Localizer(room_map, initial_pose=moved).update(scans[5])
    assert twin.status == "tracking" and _error(twin.pose, moved)[0] < 0.2
    loc = Localizer(room_map, initial_pose=a)
    results = [loc.update(s) for s in scans]
    statuses = [r.status for r in results]
    assert statuses[:5] == ["tracking"] * 5
    assert statuses[5] == "lost"
    # Never trusted at the twin; found again within 3 s.
    assert all(_error(r.pose, b)[0] < 0.05 for r in results[5:] if r.status == "tracking")
    assert statuses[-1] == "tracking"


def _twin_rooms() -> tuple[OccupancyGrid, np.ndarray, list[Scan]]:
    """Two identical rooms open onto one corridor, 8 m apart; the corridor runs on 8 m past
    one room and 16 m past the other. Returns the map (scans along the corridor and into
    both rooms), a drive (in room A, whose door is at x = 2: turning on the spot, then out
    through the door and along the corridor) and its scans."""
    from lidar2d.sim.world import World

    world = World(
        walls=[[(-6, -2.5), (18, -2.5)], [(-6, -2.5), (-6, 0)], [(18, -2.5), (18, 0)],
               [(-6, 0), (1.5, 0)], [(2.5, 0), (9.5, 0)], [(10.5, 0), (18, 0)]],
        polylines=[[(0, 0), (0, 4), (4, 4), (4, 0)], [(8, 0), (8, 4), (12, 4), (12, 0)]],
    )
    lidar = lidar2d.Lidar(beams=360, seed=0)

    def scans(poses: np.ndarray) -> list[Scan]:
        ranges, _ = lidar.measure(world, poses)
        return [Scan(r, lidar.angles, time=0.1 * k) for k, r in enumerate(ranges)]

    route = np.array([(x, -1.25, 0.0) for x in np.arange(-5.0, 17.01, 0.5)]
                     + [(x, y, math.pi / 2) for x in (2.0, 10.0) for y in np.arange(-0.5, 3.01, 0.5)])
    grid = OccupancyGrid(resolution=20.0)
    for scan, pose in zip(scans(route), route):
        grid.insert_scan(scan, pose)
    poses = np.array([(2.0, 1.8, -math.pi / 2 + 0.03 * k) for k in range(15)]
                     + [(2.0, 1.8 - 0.05 * k, -math.pi / 2) for k in range(1, 61)]
                     + [(2.0 + 0.05 * k, -1.2, -math.pi / 2 + min(k, 15) * math.pi / 30) for k in range(1, 21)])
    return grid, poses, scans(poses)


def _searches_then_tracks_room_a(grid: OccupancyGrid, poses: np.ndarray, scans: list[Scan]) -> None:
    """While the robot is inside room A the localizer searches with a hypothesis in each
    room, and at times the twin leads; out in the corridor it tracks room A, never B. The
    odometry is exact: only the scans decide."""
    twin = poses + [8.0, 0.0, 0.0]
    run = run_localizer(Localizer(grid), scans, poses)
    st = run.statuses
    inside = int(np.sum(poses[:, 1] > 0.5))  # the robot's centre is inside room A
    assert st[:inside] == ["searching"] * inside
    for r, p, q in zip(run.results[:inside], poses, twin):
        assert len(r.hypotheses) >= 2
        assert min(_error(h, p)[0] for h in r.hypotheses) < 0.05
        assert min(_error(h, q)[0] for h in r.hypotheses) < 0.05
    assert any(_error(r.pose, q)[0] < 0.05 for r, q in zip(run.results[:inside], twin))
    first = st.index("tracking")
    assert first < len(st) - 20 and all(s == "tracking" for s in st[first:])
    assert run.localized_at() == [first]
    for r, p in zip(run.results[first:], poses[first:]):
        assert _error(r.pose, p)[0] < 0.05 and r.hypotheses.shape == (0, 3)


def test_twin_rooms_keep_it_searching_until_the_motion_tells_them_apart() -> None:
    """From inside a room both rooms fit the map equally: the localizer keeps both
    hypotheses and trusts neither until the corridor tells them apart."""
    _searches_then_tracks_room_a(*_twin_rooms())


def test_a_map_flaw_at_the_true_room_does_not_let_the_twin_win() -> None:
    """The map is flawed in both rooms, as real maps are: a pane of glass drawn in room A
    (the scans pass through it: contradiction 0.03-0.06 at the true pose) and a piece of room
    B's back wall lost (agreement 0.96 there). By agreement less 5 x contradiction the twin
    leads by 0.1-0.25, but it is not better on both measures, so it cannot drop room A: the
    localizer keeps searching until the corridor decides."""
    grid, poses, scans = _twin_rooms()
    p = grid.probabilities
    x0, y0 = grid.origin

    def cells(xa: float, xb: float, y: float) -> tuple[np.ndarray, np.ndarray]:
        xs = np.arange(xa, xb, 0.02)
        return ((y - y0) * grid.resolution + 0 * xs).astype(int), ((xs - x0) * grid.resolution).astype(int)

    p[cells(1.75, 2.25, 3.3)] = 0.95  # glass
    for dy in (-0.05, 0.0, 0.05):
        p[cells(8.0, 9.0, 4.0 + dy)] = 0.05  # a lost wall
    flawed = OccupancyGrid.from_probabilities(p, grid.resolution, origin=(x0, y0, 0.0))
    _searches_then_tracks_room_a(flawed, poses, scans)
