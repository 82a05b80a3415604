//! What the map knows about clusters: the decisions of `lidar2d.perception.static_map`'s
//! `label_with_map`, over all frames of a run at once.
//!
//! The Python side finds the static structures of SLAM's occupancy grid (connected occupied
//! cells, each with its oriented rectangle, and which of them are box-like objects). Here
//! every cluster's points are put on that grid: the structure most of them lie on, and for
//! a square or circle lying on the building, how it bends seen from the robot and the
//! straight run of mapped cells through it (across doorways for a straight piece).
//! It is the hot part of map labelling (every point of every frame, about a million on the
//! paper's mission), so it lives in the core; building the new detections stays in Python.

use crate::detection::Kind;
use crate::{invalid, Result};

/// The static structures of an occupancy grid, cell by cell (row-major, row = y).
pub struct StructureGrid<'a> {
    /// Structure id of each cell, -1 for none (grown by one cell around occupied ones).
    pub structure: &'a [i64],
    /// The occupied cells.
    pub occupied: &'a [bool],
    /// Rows and columns.
    pub shape: (usize, usize),
    /// World position (m) of the lower-left corner of cell (0, 0).
    pub origin: [f64; 2],
    /// Cells per metre.
    pub resolution: f64,
}

impl StructureGrid<'_> {
    /// Checks that the arrays match the shape and the resolution is positive.
    pub fn check(&self) -> Result<()> {
        let cells = self.shape.0 * self.shape.1;
        if self.structure.len() != cells || self.occupied.len() != cells {
            return Err(invalid!(
                "structure and occupied must have {} x {} cells",
                self.shape.0,
                self.shape.1
            ));
        }
        if !(self.resolution.is_finite() && self.resolution > 0.0) {
            return Err(invalid!(
                "resolution must be positive, got {}",
                self.resolution
            ));
        }
        Ok(())
    }

    /// The index of the cell under world point `p`, if inside the grid.
    fn cell(&self, p: [f64; 2]) -> Option<usize> {
        let c = ((p[0] - self.origin[0]) * self.resolution).floor();
        let r = ((p[1] - self.origin[1]) * self.resolution).floor();
        // NaN fails both comparisons, so it is outside too.
        if c >= 0.0 && r >= 0.0 && c < self.shape.1 as f64 && r < self.shape.0 as f64 {
            Some(r as usize * self.shape.1 + c as usize)
        } else {
            None
        }
    }

    /// The structure id under world point `p`, -1 for none.
    pub fn structure_of(&self, p: [f64; 2]) -> i64 {
        self.cell(p).map_or(-1, |i| self.structure[i])
    }

    fn occupied_at(&self, p: [f64; 2]) -> bool {
        self.cell(p).is_some_and(|i| self.occupied[i])
    }

    /// How far (m, up to `reach`) occupied cells continue from `end` along the unit
    /// `direction`, sampled every half cell, one cell either side of the line counting, and
    /// a gap of up to three missed samples (one missing cell) bridged.
    pub fn straight_run(&self, end: [f64; 2], direction: [f64; 2], reach: f64) -> f64 {
        let step = 0.5 / self.resolution;
        let samples = (reach / step) as usize;
        let mut last_seen = 0usize;
        for j in 1..=samples {
            if j - last_seen > 3 {
                break;
            }
            let t = j as f64 * step;
            if self.on_line(
                [end[0] + t * direction[0], end[1] + t * direction[1]],
                direction,
            ) {
                last_seen = j;
            }
        }
        last_seen as f64 * step
    }

    /// As [`Self::straight_run`], and across gaps up to `gap` (m) where mapped cells go on
    /// along the line for at least `rejoin` (m) after the gap: a wall goes on beyond a
    /// doorway, while a wall crossing the line (a partition) holds one cell or two of it.
    pub fn run_across_gaps(
        &self,
        end: [f64; 2],
        direction: [f64; 2],
        reach: f64,
        gap: f64,
        rejoin: f64,
    ) -> f64 {
        let step = 0.5 / self.resolution;
        let mut run = self.straight_run(end, direction, reach);
        loop {
            // The next occupied sample beyond the run, within the gap.
            let from = run + step;
            let samples = ((gap / step) as usize).min(((reach - from) / step).max(0.0) as usize);
            let Some(j) = (0..samples).find(|&j| {
                let t = from + j as f64 * step;
                self.on_line(
                    [end[0] + t * direction[0], end[1] + t * direction[1]],
                    direction,
                )
            }) else {
                return run;
            };
            let start = from + j as f64 * step;
            let p = [end[0] + start * direction[0], end[1] + start * direction[1]];
            let more = self.straight_run(p, direction, reach - start);
            if more < rejoin {
                return run;
            }
            run = start + more;
        }
    }

    /// Whether `p` or a cell either side of it across the line of `direction` is occupied.
    fn on_line(&self, p: [f64; 2], direction: [f64; 2]) -> bool {
        let off = 1.0 / self.resolution;
        let normal = [-direction[1] * off, direction[0] * off];
        [-1.0, 0.0, 1.0]
            .iter()
            .any(|&k| self.occupied_at([p[0] + k * normal[0], p[1] + k * normal[1]]))
    }
}

/// A cluster whose points stand out of the chord between its ends by less than this (m,
/// or 15 % of the chord) is straight: range noise of a few centimetres.
const BENT: f64 = 0.05;

/// How a checked cluster bends, seen from the robot.
#[derive(Clone, Copy, PartialEq)]
enum Shape {
    Straight,
    /// Its middle farther than its ends: a corner of the building seen from inside it.
    Inside,
    /// Its middle nearer: a box's corner or a round object seen from outside.
    Outside,
}

/// Widest doorway (m) a wall's straight run bridges when telling a straight piece of wall
/// (between doorways in a corridor: 0.6-1 m with two free ends, a box's face to the
/// classifier) from a box's face against the building.
pub const DOORWAY: f64 = 2.0;
/// Mapped cells must go on this far (m) beyond a doorway for the wall to continue there.
pub const REJOIN: f64 = 0.3;

/// The clusters of a run's frames, their points in the robot frame.
pub struct FrameClusters<'a> {
    /// Every frame's clustered points (robot frame, m), frames one after the other.
    pub points: &'a [[f64; 2]],
    /// Per point: its cluster within its frame, -1 for none.
    pub labels: &'a [i64],
    /// `(F + 1)` offsets of each frame's points.
    pub point_offsets: &'a [usize],
    /// `(F + 1)` offsets of each frame's clusters.
    pub cluster_offsets: &'a [usize],
    /// Per frame the robot pose (world frame, the map's).
    pub poses: &'a [[f64; 3]],
    /// Per cluster (over all frames) the classifier's kind code.
    pub kinds: &'a [i64],
    /// Per cluster: a square whose outline is partial (occluded, or one face).
    pub partial: &'a [bool],
}

/// The rules of map labelling (see `ClassifierConfig` for their meaning).
pub struct MapRules<'a> {
    /// Per structure: a box-like object (else the building or a wall piece).
    pub objects: &'a [bool],
    /// Per structure: its rectangle's length (m).
    pub lengths: &'a [f64],
    /// Per structure: narrower than any box, a line of cells (a wall piece mapped apart
    /// from the rest of its wall, or a face seen from one side only).
    pub thin: &'a [bool],
    /// Share of a cluster's points that must lie on a structure for it to count.
    pub map_share: f64,
    /// Longer than this (m) is longer than any box.
    pub longest: f64,
    /// A circle on an object longer than this (m) is a box.
    pub largest_circle: f64,
}

/// Per cluster: what the map says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapLabel {
    /// The structure most of its points lie on, -1 for none.
    pub structure: i64,
    /// It is a box of that structure's rectangle.
    pub to_box: bool,
    /// It is a wall (its line: `mean + [lo, hi] * (cos axis, sin axis)`).
    pub to_wall: bool,
    /// Centre of its points (world frame, m); set for checked clusters.
    pub mean: [f64; 2],
    /// Principal direction (rad, world frame).
    pub axis: f64,
    /// Extent (m) of its points along `axis`, from `mean`.
    pub lo: f64,
    /// See `lo`.
    pub hi: f64,
    /// Share of its points on any mapped structure if it is tracked as labelled (a square or
    /// circle), else 0: the tracker's moving/static evidence.
    pub share: f64,
}

/// Running sums of a cluster's sampled world points.
#[derive(Clone, Copy, Default)]
struct Sums {
    n: f64,
    x: f64,
    y: f64,
    xx: f64,
    yy: f64,
    xy: f64,
}

/// The map's label of every cluster of `frames`. Only every fourth point of a wall counts
/// (only its structure matters, and walls hold most points).
pub fn label_with_map(
    frames: &FrameClusters<'_>,
    grid: &StructureGrid<'_>,
    rules: &MapRules<'_>,
) -> Result<Vec<MapLabel>> {
    grid.check()?;
    let f = frames.poses.len();
    let n = frames.kinds.len();
    let ok = frames.point_offsets.len() == f + 1
        && frames.cluster_offsets.len() == f + 1
        && frames.point_offsets.windows(2).all(|w| w[0] <= w[1])
        && frames.cluster_offsets.windows(2).all(|w| w[0] <= w[1])
        && frames.point_offsets[f] == frames.points.len()
        && frames.cluster_offsets[f] == n
        && frames.labels.len() == frames.points.len()
        && frames.partial.len() == n;
    if !ok {
        return Err(invalid!(
            "frame offsets do not match the points and clusters"
        ));
    }
    if rules.objects.len() != rules.lengths.len() || rules.thin.len() != rules.lengths.len() {
        return Err(invalid!(
            "objects, lengths and thin must have one entry per structure"
        ));
    }
    let n_s = rules.objects.len();
    // Pass 1: each cluster's sampled points, their structures and their moments.
    let mut world: Vec<(usize, [f64; 2])> = Vec::new();
    let mut counts = vec![0usize; n];
    let mut sums = vec![Sums::default(); n];
    // Per cluster its first and last sampled point (its ends, in scan order) and the robot.
    let mut ends = vec![[[0.0f64; 2]; 2]; n];
    let mut robot = vec![[0.0f64; 2]; n];
    for fr in 0..f {
        let base = frames.cluster_offsets[fr];
        let width = frames.cluster_offsets[fr + 1] - base;
        let [x, y, th] = frames.poses[fr];
        let (c, sn) = (th.cos(), th.sin());
        for i in frames.point_offsets[fr]..frames.point_offsets[fr + 1] {
            let lab = frames.labels[i];
            if lab < 0 {
                continue;
            }
            if lab as usize >= width {
                return Err(invalid!(
                    "label {lab} in frame {fr}, which has {width} clusters"
                ));
            }
            let g = base + lab as usize;
            if frames.kinds[g] == Kind::Wall as i64 && i % 4 != 0 {
                continue;
            }
            let [px, py] = frames.points[i];
            let p = [x + c * px - sn * py, y + sn * px + c * py];
            world.push((g, p));
            if counts[g] == 0 {
                ends[g][0] = p;
                robot[g] = [x, y];
            }
            ends[g][1] = p;
            counts[g] += 1;
            let s = &mut sums[g];
            s.n += 1.0;
            s.x += p[0];
            s.y += p[1];
            s.xx += p[0] * p[0];
            s.yy += p[1] * p[1];
            s.xy += p[0] * p[1];
        }
    }
    // Majority structure per cluster: votes kept sparse (a cluster touches few structures).
    let mut votes: Vec<Vec<(i64, usize)>> = vec![Vec::new(); n];
    for &(g, p) in &world {
        let s = grid.structure_of(p);
        if s < 0 {
            continue;
        }
        if s as usize >= n_s {
            return Err(invalid!("structure id {s} but {n_s} structures"));
        }
        match votes[g].iter_mut().find(|(id, _)| *id == s) {
            Some(v) => v.1 += 1,
            None => votes[g].push((s, 1)),
        }
    }
    let mut labels = Vec::with_capacity(n);
    let mut checked = vec![false; n];
    for g in 0..n {
        // The most votes; a tie goes to the larger id.
        let (best, best_votes) = votes[g]
            .iter()
            .copied()
            .max_by_key(|&(id, v)| (v, id))
            .unwrap_or((-1, 0));
        let mapped = best >= 0 && best_votes as f64 >= rules.map_share * counts[g].max(1) as f64;
        let (object, length) = if best >= 0 {
            (rules.objects[best as usize], rules.lengths[best as usize])
        } else {
            (false, 0.0)
        };
        let kind = frames.kinds[g];
        let (wall, square, circle) = (
            kind == Kind::Wall as i64,
            kind == Kind::Square as i64,
            kind == Kind::Circle as i64,
        );
        let to_box = mapped
            && object
            && (wall || frames.partial[g] || (circle && length > rules.largest_circle));
        checked[g] = mapped && !object && (square || circle) && counts[g] >= 2;
        let mut label = MapLabel {
            structure: best,
            to_box,
            to_wall: false,
            mean: [0.0; 2],
            axis: 0.0,
            lo: 0.0,
            hi: 0.0,
            share: 0.0,
        };
        if checked[g] {
            let s = sums[g];
            let m = [s.x / s.n, s.y / s.n];
            let (vx, vy) = (s.xx / s.n - m[0] * m[0], s.yy / s.n - m[1] * m[1]);
            let cov = s.xy / s.n - m[0] * m[1];
            label.mean = m;
            label.axis = 0.5 * (2.0 * cov).atan2(vx - vy);
            label.lo = f64::INFINITY;
            label.hi = f64::NEG_INFINITY;
        }
        labels.push(label);
    }
    // Pass 2: the checked clusters' extent along their axis, and how far their points stand
    // out of the chord between their ends, towards the robot and away from it.
    let mut bulge = vec![[0.0f64; 2]; n];
    for &(g, p) in &world {
        if checked[g] {
            let l = &mut labels[g];
            let along = (p[0] - l.mean[0]) * l.axis.cos() + (p[1] - l.mean[1]) * l.axis.sin();
            l.lo = l.lo.min(along);
            l.hi = l.hi.max(along);
            let [a, b] = ends[g];
            let chord = [b[0] - a[0], b[1] - a[1]];
            let cross = |q: [f64; 2]| chord[0] * (q[1] - a[1]) - chord[1] * (q[0] - a[0]);
            let side = cross(robot[g]).signum();
            let d = side * cross(p) / chord[0].hypot(chord[1]).max(1e-9);
            bulge[g] = [bulge[g][0].max(d), bulge[g][1].max(-d)];
        }
    }
    // A piece on the building: a corner seen from inside (its middle farther than its ends)
    // is the building's when the structure is longer than a box; any piece is a wall when
    // its mapped straight run is longer than a box, a straight piece on a long structure
    // also across doorways.
    // A corner or arc seen from outside (a box against the wall, a bin) and a straight face
    // that does not go on (a desk's front) keep the classifier's label.
    for g in (0..n).filter(|&g| checked[g]) {
        let l = &mut labels[g];
        let [a, b] = ends[g];
        let chord = (b[0] - a[0]).hypot(b[1] - a[1]);
        let bent = (0.15 * chord).max(BENT);
        let (towards, away) = (bulge[g][0], bulge[g][1]);
        let shape = if towards.max(away) < bent {
            Shape::Straight
        } else if away > towards {
            Shape::Inside
        } else {
            Shape::Outside
        };
        let length = rules.lengths[l.structure as usize];
        let u = [l.axis.cos(), l.axis.sin()];
        let ahead = [l.mean[0] + l.hi * u[0], l.mean[1] + l.hi * u[1]];
        let behind = [l.mean[0] + l.lo * u[0], l.mean[1] + l.lo * u[1]];
        let back = [-u[0], -u[1]];
        // Across doorways on a structure longer than a box (the building), where a short
        // straight piece is a wall between doorways; a small structure's face (a box apart
        // from the walls) would find some wall at a shallow angle within the gap. On a
        // small thin structure (a corridor wall between two doorways that the map holds
        // apart) only where the line goes on beyond the doorway for more than a box's
        // length: a box's face in line with another box's is not followed.
        let rejoin = if length > rules.longest {
            Some(REJOIN)
        } else if rules.thin[l.structure as usize] {
            Some(rules.longest)
        } else {
            None
        };
        let runs = if let (Shape::Straight, Some(rejoin)) = (shape, rejoin) {
            // Far enough for the line to go on by `rejoin` beyond the widest doorway.
            let reach = rules.longest + DOORWAY + rejoin - REJOIN;
            grid.run_across_gaps(ahead, u, reach, DOORWAY, rejoin)
                + grid.run_across_gaps(behind, back, reach, DOORWAY, rejoin)
        } else {
            grid.straight_run(ahead, u, rules.longest)
                + grid.straight_run(behind, back, rules.longest)
        };
        l.to_wall = (shape == Shape::Inside && length > rules.longest)
            || l.hi - l.lo + runs > rules.longest;
    }
    // Shares: the votes count the sampled points on structures; a wall that became a box
    // was sampled, so its points are put on the grid again, every one.
    let is_wall = |g: usize| frames.kinds[g] == Kind::Wall as i64;
    let recount: Vec<bool> = (0..n).map(|g| labels[g].to_box && is_wall(g)).collect();
    let mut recounted = vec![(0usize, 0usize); n];
    if recount.iter().any(|&r| r) {
        for fr in 0..f {
            let [x, y, th] = frames.poses[fr];
            let (c, sn) = (th.cos(), th.sin());
            for i in frames.point_offsets[fr]..frames.point_offsets[fr + 1] {
                let lab = frames.labels[i];
                let g = frames.cluster_offsets[fr] + lab.max(0) as usize;
                if lab >= 0 && recount[g] {
                    let [px, py] = frames.points[i];
                    let on = grid.structure_of([x + c * px - sn * py, y + sn * px + c * py]) >= 0;
                    recounted[g].0 += usize::from(on);
                    recounted[g].1 += 1;
                }
            }
        }
    }
    for (g, l) in labels.iter_mut().enumerate() {
        let kind = frames.kinds[g];
        let tracked = l.to_box
            || (!l.to_wall && (kind == Kind::Square as i64 || kind == Kind::Circle as i64));
        let (on, total) = if recount[g] {
            recounted[g]
        } else {
            (votes[g].iter().map(|v| v.1).sum(), counts[g])
        };
        l.share = if tracked {
            on as f64 / total.max(1) as f64
        } else {
            0.0
        };
    }
    Ok(labels)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One frame at the origin holding one cluster of `points`, a square to the classifier
    /// (`offsets` = `[0, points.len()]`, borrowed from the caller).
    fn one_square<'a>(
        points: &'a [[f64; 2]],
        labels: &'a [i64],
        offsets: &'a [usize],
    ) -> FrameClusters<'a> {
        FrameClusters {
            points,
            labels,
            point_offsets: offsets,
            cluster_offsets: &[0, 1],
            poses: &[[0.0, 0.0, 0.0]],
            kinds: &[Kind::Square as i64],
            partial: &[false],
        }
    }

    /// A 10 x 40 grid at 10 cells/m with one occupied row (y = 0.45 m) from x = 0.5 to 3.5 m.
    fn wall_grid() -> (Vec<i64>, Vec<bool>) {
        let (rows, cols) = (10, 40);
        let mut occupied = vec![false; rows * cols];
        let mut structure = vec![-1i64; rows * cols];
        for c in 5..35 {
            occupied[4 * cols + c] = true;
            for r in 3..6 {
                structure[r * cols + c] = 0;
            }
        }
        (structure, occupied)
    }

    /// A grid of 10 rows at 10 cells/m from the origin (as many columns as the cells give).
    fn grid<'a>(structure: &'a [i64], occupied: &'a [bool]) -> StructureGrid<'a> {
        StructureGrid {
            structure,
            occupied,
            shape: (10, occupied.len() / 10),
            origin: [0.0, 0.0],
            resolution: 10.0,
        }
    }

    #[test]
    fn straight_run_follows_the_wall_and_stops_at_its_end() {
        let (s, o) = wall_grid();
        let g = grid(&s, &o);
        // From x = 1.0 along +x the row continues to 3.5 m (2.45 m of samples), capped by reach.
        let run = g.straight_run([1.0, 0.45], [1.0, 0.0], 5.0);
        assert!((run - 2.45).abs() < 1e-9, "{run}");
        assert!((g.straight_run([1.0, 0.45], [1.0, 0.0], 1.0) - 1.0).abs() < 1e-9);
        // Across the wall nothing continues.
        assert_eq!(g.straight_run([1.0, 0.45], [0.0, 1.0], 2.0), 0.0);
    }

    #[test]
    fn a_run_across_gaps_goes_on_beyond_a_doorway_not_across_a_partition() {
        // Row 4 from x = 0.5 to 1.2 m, a 0.8 m doorway, the row again from 2.0 to 3.5 m;
        // a partition crossing the row's line at x = 4.5 m (one column of cells).
        let (rows, cols) = (10, 60);
        let mut occupied = vec![false; rows * cols];
        for c in (5..12).chain(20..35) {
            occupied[4 * cols + c] = true;
        }
        for r in 0..rows {
            occupied[r * cols + 45] = true;
        }
        let structure = vec![-1i64; rows * cols];
        let g = grid(&structure, &occupied);
        let from = [0.6, 0.45];
        // The plain run stops at the doorway.
        assert!((g.straight_run(from, [1.0, 0.0], 6.0) - 0.55).abs() < 1e-9);
        // Across it the wall goes on to 3.5 m; the partition beyond is not a wall's run.
        let run = g.run_across_gaps(from, [1.0, 0.0], 6.0, 2.0, 0.3);
        assert!((run - 2.85).abs() < 1e-9, "{run}");
        // A doorway wider than the gap, or a piece beyond it shorter than rejoin, stops it.
        assert!((g.run_across_gaps(from, [1.0, 0.0], 6.0, 0.5, 0.3) - 0.55).abs() < 1e-9);
        assert!((g.run_across_gaps(from, [1.0, 0.0], 6.0, 2.0, 2.0) - 0.55).abs() < 1e-9);
    }

    #[test]
    fn a_square_on_a_long_mapped_wall_becomes_a_wall() {
        let (s, o) = wall_grid();
        let g = grid(&s, &o);
        // One frame at the origin, one 0.3 m cluster lying on the wall, kind square.
        let points: Vec<[f64; 2]> = (0..7).map(|i| [1.5 + 0.05 * i as f64, 0.45]).collect();
        let labels = vec![0i64; points.len()];
        let offsets = [0, points.len()];
        let frames = one_square(&points, &labels, &offsets);
        let mut rules = MapRules {
            objects: &[false],
            lengths: &[3.0],
            thin: &[false],
            map_share: 0.5,
            longest: 5.0,
            largest_circle: 1.0,
        };
        let out = label_with_map(&frames, &g, &rules).unwrap();
        assert_eq!(out[0].structure, 0);
        // 0.3 m of points + 1.45 + 1.2 m of mapped run = 2.95 m: not longer than 5 m.
        assert!(!out[0].to_wall && !out[0].to_box);
        assert!((out[0].hi - out[0].lo - 0.3).abs() < 1e-9);
        rules.longest = 2.5;
        let out = label_with_map(&frames, &g, &rules).unwrap();
        assert!(out[0].to_wall);
        // On an object it is a box instead, when partial.
        rules.objects = &[true];
        let frames = FrameClusters {
            partial: &[true],
            ..frames
        };
        let out = label_with_map(&frames, &g, &rules).unwrap();
        assert!(out[0].to_box && !out[0].to_wall);
    }

    #[test]
    fn a_thin_piece_between_doorways_is_a_wall_where_its_line_goes_on_beyond_one() {
        // Row 4 (y = 0.45 m): a wall piece of 1.0 m (x 1.0-2.0, structure 1, mapped apart),
        // a 1 m doorway, then x 3.0-5.5 (structure 0); a 1 m cluster of points on the
        // piece, a square to the classifier. Longer than a box: 1.5 m.
        let (rows, cols) = (10, 60);
        let mut occupied = vec![false; rows * cols];
        let mut structure = vec![-1i64; rows * cols];
        for c in (10..20).chain(30..55) {
            occupied[4 * cols + c] = true;
            for r in 3..6 {
                structure[r * cols + c] = i64::from(c < 20);
            }
        }
        let g = grid(&structure, &occupied);
        let points: Vec<[f64; 2]> = (0..11).map(|i| [1.0 + 0.1 * i as f64, 0.45]).collect();
        let labels = vec![0i64; points.len()];
        let offsets = [0, points.len()];
        let frames = one_square(&points, &labels, &offsets);
        let mut rules = MapRules {
            objects: &[false, false],
            lengths: &[2.5, 1.0],
            thin: &[true, false],
            map_share: 0.5,
            longest: 1.5,
            largest_circle: 1.0,
        };
        // A small structure that is not thin (a box's outline) is not followed.
        let out = label_with_map(&frames, &g, &rules).unwrap();
        assert_eq!(out[0].structure, 1);
        assert!(!out[0].to_wall);
        // Thin, its line goes on for 2.5 m beyond the doorway: a wall.
        rules.thin = &[true, true];
        assert!(label_with_map(&frames, &g, &rules).unwrap()[0].to_wall);
        // Not when what lies beyond is no longer than a box (another box's face).
        rules.longest = 2.6;
        assert!(!label_with_map(&frames, &g, &rules).unwrap()[0].to_wall);
    }

    #[test]
    fn mismatched_offsets_are_refused() {
        let (s, o) = wall_grid();
        let g = grid(&s, &o);
        let frames = FrameClusters {
            points: &[[0.0, 0.0]],
            labels: &[0],
            point_offsets: &[0, 2],
            cluster_offsets: &[0, 1],
            poses: &[[0.0, 0.0, 0.0]],
            kinds: &[1],
            partial: &[false],
        };
        let rules = MapRules {
            objects: &[false],
            lengths: &[3.0],
            thin: &[false],
            map_share: 0.5,
            longest: 5.0,
            largest_circle: 1.0,
        };
        assert!(label_with_map(&frames, &g, &rules).is_err());
    }
}
