//! The simulated world: static shapes (wall segments, boxes, circles) and dynamic circles
//! (pedestrians), ray cast with parry2d.
//!
//! Two ray-casting paths share the same exact parry ray/shape tests:
//!
//! * [`World::raycast`] takes one origin per ray. Static shapes sit in a bounding-volume
//!   hierarchy over their AABBs, so a ray visits only the boxes it crosses; the few dynamic
//!   circles are tested directly. Moving them never touches the hierarchy.
//! * [`World::scan`] and [`World::scan_batch`] cast a LIDAR scan: every beam starts at the
//!   sensor and the beam angles are sorted. Each shape subtends an angular interval seen
//!   from the sensor, so only the beams inside that interval are tested against it (two
//!   binary searches per shape), nearest shapes first, and a beam skips a shape once it
//!   already hit something closer than the shape's nearest point.
//!
//! Frames: everything is in the world frame, m and rad. A ray that hits nothing within
//! `max_range` gets range `+inf` and id `-1`; two shapes hit at exactly the same distance
//! report the smaller id.

use crate::se2::wrap;
use crate::{invalid, Result};
use nalgebra::{Isometry2, Point2, Vector2};
use parry2d_f64::query::{Ray, RayCast};
use parry2d_f64::shape::{Ball, Cuboid, Segment};
use std::f64::consts::TAU;

/// Padding (rad) of each shape's angular interval: beams at its very edge are still tested
/// by the exact ray cast, so a few extra candidates cost nothing in accuracy.
const ANGLE_PAD: f64 = 1e-9;
/// Leaf size of the static hierarchy.
const LEAF_SIZE: usize = 2;

/// Geometry of a static shape as given by the caller (world frame, m, rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ShapeSpec {
    /// A wall segment from `a` to `b`.
    Segment {
        /// First end point.
        a: [f64; 2],
        /// Second end point.
        b: [f64; 2],
    },
    /// A rectangle ("box", "square", table) of full `size` (width along its own x axis,
    /// height along y) centred at `center` and turned by `angle`.
    Box {
        /// Centre.
        center: [f64; 2],
        /// Full width and height.
        size: [f64; 2],
        /// Rotation about the centre, counter-clockwise.
        angle: f64,
    },
    /// A disc.
    Circle {
        /// Centre.
        center: [f64; 2],
        /// Radius.
        radius: f64,
    },
}

/// A moving circle (a pedestrian) at one instant, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Id reported by the rays that hit it.
    pub id: i64,
    /// Centre (m).
    pub center: [f64; 2],
    /// Radius (m).
    pub radius: f64,
}

#[derive(Debug, Clone)]
enum Geom {
    Segment(Segment),
    Cuboid(Cuboid, Isometry2<f64>),
    Ball(Ball, Point2<f64>),
}

#[derive(Debug, Clone)]
struct Shape {
    id: i64,
    geom: Geom,
    /// `[min_x, min_y, max_x, max_y]`.
    aabb: [f64; 4],
}

/// An angular interval seen from a point: `start` (rad, any turn) and `width` >= 0, or the
/// full circle when the point is on or inside the shape.
#[derive(Debug, Clone, Copy)]
enum Span {
    Full,
    Arc { start: f64, width: f64 },
}

fn finite2(p: [f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

impl Shape {
    fn new(id: i64, spec: ShapeSpec, what: &str) -> Result<Shape> {
        let (geom, aabb) = match spec {
            ShapeSpec::Segment { a, b } => {
                if !(finite2(a) && finite2(b)) {
                    return Err(invalid!("{what}: segment end points must be finite"));
                }
                if a == b {
                    return Err(invalid!("{what}: segment has zero length"));
                }
                let aabb = [
                    a[0].min(b[0]),
                    a[1].min(b[1]),
                    a[0].max(b[0]),
                    a[1].max(b[1]),
                ];
                let seg = Segment::new(Point2::new(a[0], a[1]), Point2::new(b[0], b[1]));
                (Geom::Segment(seg), aabb)
            }
            ShapeSpec::Box {
                center,
                size,
                angle,
            } => {
                if !(finite2(center) && angle.is_finite()) {
                    return Err(invalid!("{what}: box center and angle must be finite"));
                }
                if !(size[0] > 0.0 && size[1] > 0.0 && finite2(size)) {
                    return Err(invalid!(
                        "{what}: box size must be finite and > 0, got {size:?}"
                    ));
                }
                let (hx, hy) = (size[0] / 2.0, size[1] / 2.0);
                let (c, s) = (angle.cos(), angle.sin());
                let ex = (c * hx).abs() + (s * hy).abs();
                let ey = (s * hx).abs() + (c * hy).abs();
                let aabb = [
                    center[0] - ex,
                    center[1] - ey,
                    center[0] + ex,
                    center[1] + ey,
                ];
                let iso = Isometry2::new(Vector2::new(center[0], center[1]), angle);
                (Geom::Cuboid(Cuboid::new(Vector2::new(hx, hy)), iso), aabb)
            }
            ShapeSpec::Circle { center, radius } => {
                if !finite2(center) {
                    return Err(invalid!("{what}: circle center must be finite"));
                }
                if !(radius > 0.0 && radius.is_finite()) {
                    return Err(invalid!(
                        "{what}: circle radius must be finite and > 0, got {radius}"
                    ));
                }
                let aabb = [
                    center[0] - radius,
                    center[1] - radius,
                    center[0] + radius,
                    center[1] + radius,
                ];
                (
                    Geom::Ball(Ball::new(radius), Point2::new(center[0], center[1])),
                    aabb,
                )
            }
        };
        Ok(Shape { id, geom, aabb })
    }

    fn dynamic(c: &Circle) -> Shape {
        let r = c.radius;
        Shape {
            id: c.id,
            geom: Geom::Ball(Ball::new(r), Point2::new(c.center[0], c.center[1])),
            aabb: [
                c.center[0] - r,
                c.center[1] - r,
                c.center[0] + r,
                c.center[1] + r,
            ],
        }
    }

    /// Time of impact of the ray `o + t d` (`d` a unit vector), `t <= max`: `None` when the
    /// shape's own first hit (the far side when `o` is inside a box or disc) lies beyond `max`.
    #[inline]
    fn cast(&self, o: Point2<f64>, d: Vector2<f64>, max: f64) -> Option<f64> {
        match &self.geom {
            Geom::Segment(s) => s.cast_local_ray(&Ray::new(o, d), max, false),
            // From inside, parry's non-solid box cast returns `min(exit, max)`, not `None`,
            // when the exit lies beyond `max`: a box whose exit is farther than the current
            // best would tie with it and take the beam. Cast unbounded, then apply `max`.
            Geom::Cuboid(c, iso) => c
                .cast_ray(iso, &Ray::new(o, d), f64::MAX, false)
                .filter(|&t| t <= max),
            Geom::Ball(b, center) => {
                b.cast_local_ray(&Ray::new(Point2::from(o - center), d), max, false)
            }
        }
    }

    /// Signed distance from `p` to the surface (negative inside a box or disc) and the unit
    /// normal pointing from the surface towards `p` (zero when undefined).
    fn surface_distance(&self, p: [f64; 2]) -> (f64, [f64; 2]) {
        let unit = |dx: f64, dy: f64| {
            let n = dx.hypot(dy);
            if n > 0.0 {
                (n, [dx / n, dy / n])
            } else {
                (0.0, [0.0, 0.0])
            }
        };
        match &self.geom {
            Geom::Segment(s) => {
                let (ax, ay, bx, by) = (s.a.x, s.a.y, s.b.x, s.b.y);
                let (ux, uy) = (bx - ax, by - ay);
                let t =
                    (((p[0] - ax) * ux + (p[1] - ay) * uy) / (ux * ux + uy * uy)).clamp(0.0, 1.0);
                unit(p[0] - ax - t * ux, p[1] - ay - t * uy)
            }
            Geom::Cuboid(c, iso) => {
                let l = iso.inverse_transform_point(&Point2::new(p[0], p[1]));
                let h = c.half_extents;
                let (qx, qy) = (l.x.abs() - h.x, l.y.abs() - h.y);
                let (d, n_local) = if qx > 0.0 || qy > 0.0 {
                    let (ox, oy) = (qx.max(0.0) * l.x.signum(), qy.max(0.0) * l.y.signum());
                    unit(ox, oy)
                } else if qx > qy {
                    (qx, [l.x.signum(), 0.0])
                } else {
                    (qy, [0.0, l.y.signum()])
                };
                let n = iso.rotation * Vector2::new(n_local[0], n_local[1]);
                (d, [n.x, n.y])
            }
            Geom::Ball(b, center) => {
                let (r, n) = unit(p[0] - center.x, p[1] - center.y);
                (r - b.radius, n)
            }
        }
    }

    /// Lower bound of the distance from `o` to the shape (distance to its AABB).
    fn min_distance(&self, o: [f64; 2]) -> f64 {
        let dx = (self.aabb[0] - o[0]).max(o[0] - self.aabb[2]).max(0.0);
        let dy = (self.aabb[1] - o[1]).max(o[1] - self.aabb[3]).max(0.0);
        dx.hypot(dy)
    }

    /// The directions from `o` in which a ray can hit the shape. Every shape is convex, so
    /// seen from outside it spans less than half a turn around the direction to its centre.
    fn span(&self, o: [f64; 2]) -> Span {
        let arc_of = |points: &[[f64; 2]], center: [f64; 2]| -> Span {
            let c = (center[1] - o[1]).atan2(center[0] - o[0]);
            let (mut lo, mut hi) = (0.0_f64, 0.0_f64);
            for p in points {
                let (dx, dy) = (p[0] - o[0], p[1] - o[1]);
                if dx == 0.0 && dy == 0.0 {
                    return Span::Full;
                }
                let d = wrap(dy.atan2(dx) - c);
                lo = lo.min(d);
                hi = hi.max(d);
            }
            Span::Arc {
                start: c + lo - ANGLE_PAD,
                width: hi - lo + 2.0 * ANGLE_PAD,
            }
        };
        match &self.geom {
            Geom::Segment(s) => {
                let (a, b) = ([s.a.x, s.a.y], [s.b.x, s.b.y]);
                let (ax, ay, bx, by) = (a[0] - o[0], a[1] - o[1], b[0] - o[0], b[1] - o[1]);
                let cross = ax * by - ay * bx;
                let scale = ax.hypot(ay) * bx.hypot(by);
                // On the segment's line between its ends: rays in every direction start on it.
                if cross.abs() <= 1e-12 * scale && ax * bx + ay * by <= 0.0 {
                    return Span::Full;
                }
                arc_of(&[a, b], [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0])
            }
            Geom::Cuboid(c, iso) => {
                let local = iso.inverse_transform_point(&Point2::new(o[0], o[1]));
                let h = c.half_extents;
                if local.x.abs() <= h.x * (1.0 + 1e-12) && local.y.abs() <= h.y * (1.0 + 1e-12) {
                    return Span::Full;
                }
                let corners =
                    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(sx, sy)| {
                        let p = iso.transform_point(&Point2::new(sx * h.x, sy * h.y));
                        [p.x, p.y]
                    });
                let t = iso.translation.vector;
                arc_of(&corners, [t.x, t.y])
            }
            Geom::Ball(b, center) => {
                let (dx, dy) = (center.x - o[0], center.y - o[1]);
                let d = dx.hypot(dy);
                if d <= b.radius * (1.0 + 1e-12) {
                    return Span::Full;
                }
                let half = (b.radius / d).asin() + ANGLE_PAD;
                Span::Arc {
                    start: dy.atan2(dx) - half,
                    width: 2.0 * half,
                }
            }
        }
    }
}

#[derive(Debug, Clone)]
struct BvhNode {
    aabb: [f64; 4],
    /// Leaf: shapes `start..start + count` of `order`. Inner nodes have `left`/`right` set.
    start: usize,
    count: usize,
    left: usize,
    right: usize,
}

fn union(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0].min(b[0]),
        a[1].min(b[1]),
        a[2].max(b[2]),
        a[3].max(b[3]),
    ]
}

/// Whether the ray `o + t d` (`inv` = 1 / d) meets `aabb` for some `t` in `[0, tmax]`.
#[inline]
fn ray_aabb(aabb: &[f64; 4], o: [f64; 2], inv: [f64; 2], tmax: f64) -> bool {
    let mut t0 = 0.0_f64;
    let mut t1 = tmax;
    for k in 0..2 {
        let a = (aabb[k] - o[k]) * inv[k];
        let b = (aabb[k + 2] - o[k]) * inv[k];
        // NaN (0 * inf: the ray runs along a slab plane) is ignored by min/max.
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    t0 <= t1
}

/// Beam directions of one scan: angles relative to the first beam, sorted, spanning at
/// most a full turn, with their cosines and sines.
#[derive(Debug, Clone)]
struct Beams {
    first: f64,
    rel: Vec<f64>,
    cos: Vec<f64>,
    sin: Vec<f64>,
}

impl Beams {
    /// `None` when the angles are not sorted or span more than a turn (use the per-ray path).
    fn new(angles: &[f64]) -> Option<Beams> {
        let first = *angles.first()?;
        let sorted = angles.windows(2).all(|w| w[0] <= w[1]);
        let span = angles[angles.len() - 1] - first;
        if !sorted || span >= TAU {
            return None;
        }
        Some(Beams {
            first,
            rel: angles.iter().map(|a| a - first).collect(),
            cos: angles.iter().map(|a| a.cos()).collect(),
            sin: angles.iter().map(|a| a.sin()).collect(),
        })
    }

    /// Index ranges of the beams whose direction (sensor heading `heading`) lies in `span`.
    fn ranges(&self, heading: f64, span: Span) -> [(usize, usize); 2] {
        let n = self.rel.len();
        match span {
            Span::Full => [(0, n), (0, 0)],
            Span::Arc { start, width } => {
                let s = (start - heading - self.first).rem_euclid(TAU);
                let lo = self.rel.partition_point(|&r| r < s);
                let hi = self.rel.partition_point(|&r| r <= s + width);
                let wrap = if s + width >= TAU {
                    (
                        0,
                        self.rel.partition_point(|&r| r <= s + width - TAU).min(lo),
                    )
                } else {
                    (0, 0)
                };
                [(lo, hi), wrap]
            }
        }
    }
}

/// The static world plus the ray-casting queries. Immutable once built; dynamic circles are
/// passed to each query.
#[derive(Debug, Clone)]
pub struct World {
    shapes: Vec<Shape>,
    /// Shape indices in leaf order of the hierarchy.
    order: Vec<usize>,
    nodes: Vec<BvhNode>,
}

fn check_max_range(max_range: f64) -> Result<()> {
    if max_range > 0.0 {
        Ok(())
    } else {
        Err(invalid!("max_range must be > 0, got {max_range}"))
    }
}

fn check_circles(circles: &[Circle]) -> Result<()> {
    for (i, c) in circles.iter().enumerate() {
        if !finite2(c.center) {
            return Err(invalid!("dynamic circle {i}: center must be finite"));
        }
        if !(c.radius > 0.0 && c.radius.is_finite()) {
            return Err(invalid!(
                "dynamic circle {i}: radius must be finite and > 0"
            ));
        }
    }
    Ok(())
}

impl World {
    /// Builds the world from `(id, shape)` pairs and its static hierarchy.
    pub fn new(shapes: &[(i64, ShapeSpec)]) -> Result<World> {
        let shapes = shapes
            .iter()
            .enumerate()
            .map(|(i, &(id, spec))| Shape::new(id, spec, &format!("shape {i} (id {id})")))
            .collect::<Result<Vec<_>>>()?;
        let mut world = World {
            order: (0..shapes.len()).collect(),
            shapes,
            nodes: Vec::new(),
        };
        if !world.shapes.is_empty() {
            world.build(0, world.shapes.len());
        }
        Ok(world)
    }

    /// Number of static shapes.
    pub fn len(&self) -> usize {
        self.shapes.len()
    }

    /// True when the world has no static shape.
    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }

    fn build(&mut self, start: usize, end: usize) -> usize {
        let aabb = self.order[start..end]
            .iter()
            .map(|&i| self.shapes[i].aabb)
            .reduce(union)
            .unwrap_or([0.0; 4]);
        let id = self.nodes.len();
        self.nodes.push(BvhNode {
            aabb,
            start,
            count: end - start,
            left: usize::MAX,
            right: usize::MAX,
        });
        if end - start <= LEAF_SIZE {
            return id;
        }
        let axis = usize::from(aabb[3] - aabb[1] > aabb[2] - aabb[0]);
        let shapes = &self.shapes;
        let centre = |i: usize| shapes[i].aabb[axis] + shapes[i].aabb[axis + 2];
        let mid = start + (end - start) / 2;
        self.order[start..end]
            .select_nth_unstable_by(mid - start, |&i, &j| centre(i).total_cmp(&centre(j)));
        let left = self.build(start, mid);
        let right = self.build(mid, end);
        let node = &mut self.nodes[id];
        node.left = left;
        node.right = right;
        id
    }

    /// Casts one ray against the static hierarchy and `dynamic`; `(t, id)` of the first hit.
    fn cast_one(&self, o: [f64; 2], d: [f64; 2], max_range: f64, dynamic: &[Shape]) -> (f64, i64) {
        let (po, vd) = (Point2::new(o[0], o[1]), Vector2::new(d[0], d[1]));
        let mut best = (max_range, -1_i64);
        let mut hit = false;
        let mut try_shape = |s: &Shape, best: &mut (f64, i64)| {
            if let Some(t) = s.cast(po, vd, best.0) {
                if !hit || t < best.0 || (t == best.0 && s.id < best.1) {
                    *best = (t, s.id);
                    hit = true;
                }
            }
        };
        if !self.nodes.is_empty() {
            let inv = [1.0 / d[0], 1.0 / d[1]];
            // Median splits keep the depth at log2(N / LEAF_SIZE) + 1, far below 64.
            let mut stack = [0_usize; 64];
            let mut top = 1;
            while top > 0 {
                top -= 1;
                let node = &self.nodes[stack[top]];
                if !ray_aabb(&node.aabb, o, inv, best.0) {
                    continue;
                }
                if node.left == usize::MAX {
                    for &i in &self.order[node.start..node.start + node.count] {
                        try_shape(&self.shapes[i], &mut best);
                    }
                } else {
                    stack[top] = node.right;
                    stack[top + 1] = node.left;
                    top += 2;
                }
            }
        }
        for s in dynamic {
            try_shape(s, &mut best);
        }
        if best.1 < 0 {
            (f64::INFINITY, -1)
        } else {
            best
        }
    }

    /// Signed surface distances from every point to every static shape, then every dynamic
    /// circle: row-major `(P, K + D)` distances (m, negative inside) and unit normals pointing
    /// away from each surface (world frame). Used by the pedestrians to avoid obstacles.
    pub fn surface_distances(
        &self,
        points: &[[f64; 2]],
        dynamic: &[Circle],
    ) -> Result<(Vec<f64>, Vec<[f64; 2]>)> {
        check_circles(dynamic)?;
        if let Some(i) = points.iter().position(|&p| !finite2(p)) {
            return Err(invalid!("points[{i}] is not finite"));
        }
        let dynamic: Vec<Shape> = dynamic.iter().map(Shape::dynamic).collect();
        let k = self.shapes.len() + dynamic.len();
        let (mut dist, mut normal) = (
            Vec::with_capacity(points.len() * k),
            Vec::with_capacity(points.len() * k),
        );
        for &p in points {
            for s in self.shapes.iter().chain(&dynamic) {
                let (d, n) = s.surface_distance(p);
                dist.push(d);
                normal.push(n);
            }
        }
        Ok((dist, normal))
    }

    /// One ray per `(origin, angle)` (world frame): `(ranges, hit ids)`, `+inf` and `-1` where
    /// nothing is hit within `max_range`.
    pub fn raycast(
        &self,
        origins: &[[f64; 2]],
        angles: &[f64],
        max_range: f64,
        dynamic: &[Circle],
    ) -> Result<(Vec<f64>, Vec<i64>)> {
        if origins.len() != angles.len() {
            return Err(invalid!(
                "origins and angles must have the same length, got {} and {}",
                origins.len(),
                angles.len()
            ));
        }
        check_max_range(max_range)?;
        check_circles(dynamic)?;
        if let Some(i) = origins.iter().position(|&o| !finite2(o)) {
            return Err(invalid!("origins[{i}] is not finite"));
        }
        if let Some(i) = angles.iter().position(|a| !a.is_finite()) {
            return Err(invalid!("angles[{i}] is not finite"));
        }
        let dynamic: Vec<Shape> = dynamic.iter().map(Shape::dynamic).collect();
        let (mut ranges, mut ids) = (
            Vec::with_capacity(angles.len()),
            Vec::with_capacity(angles.len()),
        );
        for (&o, &a) in origins.iter().zip(angles) {
            let (t, id) = self.cast_one(o, [a.cos(), a.sin()], max_range, &dynamic);
            ranges.push(t);
            ids.push(id);
        }
        Ok((ranges, ids))
    }

    /// One scan from the sensor pose `(x, y, theta)` (world frame) with beam `angles` (rad,
    /// sensor frame). Sorted angles spanning less than a turn take the angular fast path.
    pub fn scan(
        &self,
        pose: [f64; 3],
        angles: &[f64],
        max_range: f64,
        dynamic: &[Circle],
    ) -> Result<(Vec<f64>, Vec<i64>)> {
        self.scan_batch(&[pose], angles, max_range, dynamic)
    }

    /// Scans from `F` sensor poses at once, the dynamic circles moving between frames.
    ///
    /// `dynamic` holds `F * D` circles, frame after frame (`D = dynamic.len() / F`). Returns
    /// row-major `(F, B)` ranges and ids.
    pub fn scan_batch(
        &self,
        poses: &[[f64; 3]],
        angles: &[f64],
        max_range: f64,
        dynamic: &[Circle],
    ) -> Result<(Vec<f64>, Vec<i64>)> {
        check_max_range(max_range)?;
        check_circles(dynamic)?;
        let f = poses.len();
        if f > 0 && dynamic.len() % f != 0 {
            return Err(invalid!(
                "dynamic circles ({}) must be a multiple of the number of poses ({f})",
                dynamic.len()
            ));
        }
        if let Some(i) = poses.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(invalid!("poses[{i}] is not finite"));
        }
        if let Some(i) = angles.iter().position(|a| !a.is_finite()) {
            return Err(invalid!("angles[{i}] is not finite"));
        }
        let d = dynamic.len().checked_div(f).unwrap_or(0);
        let b = angles.len();
        let mut ranges = vec![f64::INFINITY; f * b];
        let mut ids = vec![-1_i64; f * b];
        let beams = Beams::new(angles);
        let mut scratch = Vec::new();
        for (k, pose) in poses.iter().enumerate() {
            let dyn_k: Vec<Shape> = dynamic[k * d..(k + 1) * d]
                .iter()
                .map(Shape::dynamic)
                .collect();
            let (r, i) = (
                &mut ranges[k * b..(k + 1) * b],
                &mut ids[k * b..(k + 1) * b],
            );
            match &beams {
                Some(beams) => {
                    self.scan_sorted(*pose, beams, max_range, &dyn_k, r, i, &mut scratch)
                }
                None => {
                    for (j, a) in angles.iter().enumerate() {
                        let th = pose[2] + a;
                        (r[j], i[j]) = self.cast_one(
                            [pose[0], pose[1]],
                            [th.cos(), th.sin()],
                            max_range,
                            &dyn_k,
                        );
                    }
                }
            }
        }
        Ok((ranges, ids))
    }

    /// Scans of a sweeping sensor, whose beams are not simultaneous: beam `j` of scan `k` is
    /// cast at the fraction `fractions[j]` in `[0, 1]` of the way from instant `k` to instant
    /// `k + 1`, from the sensor pose and with the dynamic circles interpolated linearly
    /// between those instants (the heading along the shorter turn).
    ///
    /// `poses` holds `F + 1` sensor poses (world frame) and `dynamic` `(F + 1) * D` circles,
    /// instant after instant. Returns row-major `(F, B)` ranges and ids. Every beam has its
    /// own origin, so this takes the per-ray path (the hierarchy), not the angular one.
    pub fn scan_sweep(
        &self,
        poses: &[[f64; 3]],
        fractions: &[f64],
        angles: &[f64],
        max_range: f64,
        dynamic: &[Circle],
    ) -> Result<(Vec<f64>, Vec<i64>)> {
        check_max_range(max_range)?;
        check_circles(dynamic)?;
        if poses.is_empty() {
            return Err(invalid!("a sweep needs at least one pose (F + 1 instants)"));
        }
        let n = poses.len();
        if dynamic.len() % n != 0 {
            return Err(invalid!(
                "dynamic circles ({}) must be a multiple of the number of poses ({n})",
                dynamic.len()
            ));
        }
        if fractions.len() != angles.len() {
            return Err(invalid!(
                "fractions and angles must have the same length, got {} and {}",
                fractions.len(),
                angles.len()
            ));
        }
        if let Some(i) = poses.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(invalid!("poses[{i}] is not finite"));
        }
        if let Some(i) = angles.iter().position(|a| !a.is_finite()) {
            return Err(invalid!("angles[{i}] is not finite"));
        }
        if let Some(i) = fractions.iter().position(|s| !(0.0..=1.0).contains(s)) {
            return Err(invalid!(
                "fractions[{i}] = {} is not in [0, 1]",
                fractions[i]
            ));
        }
        let (f, d, b) = (n - 1, dynamic.len() / n, angles.len());
        let mut ranges = Vec::with_capacity(f * b);
        let mut ids = Vec::with_capacity(f * b);
        let mut moving: Vec<Shape> = Vec::with_capacity(d);
        for k in 0..f {
            let (p0, p1) = (poses[k], poses[k + 1]);
            let turn = wrap(p1[2] - p0[2]);
            let (c0, c1) = (
                &dynamic[k * d..(k + 1) * d],
                &dynamic[(k + 1) * d..(k + 2) * d],
            );
            for (&s, &a) in fractions.iter().zip(angles) {
                let lerp = |u: f64, v: f64| u + s * (v - u);
                moving.clear();
                moving.extend(c0.iter().zip(c1).map(|(u, v)| {
                    Shape::dynamic(&Circle {
                        id: u.id,
                        center: [
                            lerp(u.center[0], v.center[0]),
                            lerp(u.center[1], v.center[1]),
                        ],
                        radius: lerp(u.radius, v.radius),
                    })
                }));
                let th = p0[2] + s * turn + a;
                let o = [lerp(p0[0], p1[0]), lerp(p0[1], p1[1])];
                let (t, id) = self.cast_one(o, [th.cos(), th.sin()], max_range, &moving);
                ranges.push(t);
                ids.push(id);
            }
        }
        Ok((ranges, ids))
    }

    /// The angular fast path of one scan; writes into `ranges` and `ids` (pre-filled with
    /// `+inf` and `-1`).
    #[allow(clippy::too_many_arguments)]
    fn scan_sorted(
        &self,
        pose: [f64; 3],
        beams: &Beams,
        max_range: f64,
        dynamic: &[Shape],
        ranges: &mut [f64],
        ids: &mut [i64],
        order: &mut Vec<(f64, usize)>,
    ) {
        let o = [pose[0], pose[1]];
        let po = Point2::new(o[0], o[1]);
        let (ch, sh) = (pose[2].cos(), pose[2].sin());
        let shape = |i: usize| {
            if i < self.shapes.len() {
                &self.shapes[i]
            } else {
                &dynamic[i - self.shapes.len()]
            }
        };
        // Nearest shapes first, so that later (farther) shapes are mostly culled per beam.
        order.clear();
        for i in 0..self.shapes.len() + dynamic.len() {
            let dmin = shape(i).min_distance(o);
            if dmin <= max_range {
                order.push((dmin, i));
            }
        }
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        for &(dmin, i) in order.iter() {
            let s = shape(i);
            for (lo, hi) in beams.ranges(pose[2], s.span(o)) {
                for j in lo..hi {
                    let best = ranges[j];
                    // `ranges` holds +inf until a hit, so the first hit always passes.
                    if best < dmin {
                        continue;
                    }
                    let dir = Vector2::new(
                        ch * beams.cos[j] - sh * beams.sin[j],
                        sh * beams.cos[j] + ch * beams.sin[j],
                    );
                    if let Some(t) = s.cast(po, dir, best.min(max_range)) {
                        if t < best || (t == best && s.id < ids[j]) {
                            ranges[j] = t;
                            ids[j] = s.id;
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn room() -> World {
        let seg = |a: [f64; 2], b: [f64; 2]| ShapeSpec::Segment { a, b };
        World::new(&[
            (0, seg([-5.0, -4.0], [5.0, -4.0])),
            (1, seg([5.0, -4.0], [5.0, 4.0])),
            (2, seg([5.0, 4.0], [-5.0, 4.0])),
            (3, seg([-5.0, 4.0], [-5.0, -4.0])),
            (
                4,
                ShapeSpec::Box {
                    center: [2.0, 1.0],
                    size: [0.8, 0.8],
                    angle: 0.3,
                },
            ),
            (
                5,
                ShapeSpec::Box {
                    center: [-2.0, -1.5],
                    size: [1.1, 1.1],
                    angle: 0.0,
                },
            ),
            (
                6,
                ShapeSpec::Circle {
                    center: [0.0, 2.5],
                    radius: 0.2,
                },
            ),
        ])
        .unwrap()
    }

    fn lcg(seed: u64) -> impl FnMut() -> f64 {
        let mut g = crate::testing::Lcg(seed);
        move || g.unit()
    }

    /// Brute force over every shape, the oracle of both fast paths.
    fn brute(w: &World, o: [f64; 2], a: f64, max: f64, dynamic: &[Circle]) -> (f64, i64) {
        let mut best = (f64::INFINITY, -1);
        let d = Vector2::new(a.cos(), a.sin());
        let all = w
            .shapes
            .iter()
            .cloned()
            .chain(dynamic.iter().map(Shape::dynamic));
        for s in all {
            if let Some(t) = s.cast(Point2::new(o[0], o[1]), d, max) {
                if t < best.0 {
                    best = (t, s.id);
                }
            }
        }
        best
    }

    #[test]
    fn axis_aligned_rays_hit_the_walls_at_known_ranges() {
        let w = room();
        let (r, i) = w
            .raycast(&[[0.0, 0.0]; 3], &[0.0, -PI / 2.0, PI], 18.0, &[])
            .unwrap();
        assert_eq!(i, vec![1, 0, 3]);
        for (got, want) in r.iter().zip([5.0, 4.0, 5.0]) {
            assert!((got - want).abs() < 1e-12);
        }
    }

    #[test]
    fn misses_are_inf_and_minus_one() {
        let w = room();
        let (r, i) = w.raycast(&[[0.0, 0.0]], &[0.0], 3.0, &[]).unwrap();
        assert_eq!((r[0], i[0]), (f64::INFINITY, -1));
        let empty = World::new(&[]).unwrap();
        let (r, i) = empty.scan([0.0, 0.0, 0.0], &[0.0, 1.0], 10.0, &[]).unwrap();
        assert!(r.iter().all(|v| v.is_infinite()) && i == vec![-1, -1]);
    }

    #[test]
    fn both_paths_match_brute_force() {
        let w = room();
        let mut rnd = lcg(11);
        let angles: Vec<f64> = (0..720).map(|k| -PI + k as f64 * TAU / 720.0).collect();
        for _ in 0..30 {
            let pose = [rnd() * 8.0 - 4.0, rnd() * 6.0 - 3.0, rnd() * TAU - PI];
            let dynamic = [
                Circle {
                    id: 10,
                    center: [rnd() * 8.0 - 4.0, rnd() * 6.0 - 3.0],
                    radius: 0.18,
                },
                Circle {
                    id: 11,
                    center: [rnd() * 8.0 - 4.0, rnd() * 6.0 - 3.0],
                    radius: 0.2,
                },
            ];
            let (r, ids) = w.scan(pose, &angles, 18.0, &dynamic).unwrap();
            let origins = vec![[pose[0], pose[1]]; angles.len()];
            let world_angles: Vec<f64> = angles.iter().map(|a| a + pose[2]).collect();
            let (r2, ids2) = w.raycast(&origins, &world_angles, 18.0, &dynamic).unwrap();
            for j in 0..angles.len() {
                let (t, id) = brute(&w, [pose[0], pose[1]], pose[2] + angles[j], 18.0, &dynamic);
                assert!((r[j] - t).abs() < 1e-9, "scan beam {j}: {} vs {t}", r[j]);
                assert!((r2[j] - t).abs() < 1e-9, "ray {j}: {} vs {t}", r2[j]);
                assert_eq!(ids[j], id);
                assert_eq!(ids2[j], id);
            }
        }
    }

    /// Sensor inside two overlapping boxes: each beam must report the box it leaves first,
    /// at that box's own exit distance (closed form: the nearest slab exit).
    #[test]
    fn sensor_inside_overlapping_boxes_reports_the_first_exit() {
        let seg = |a: [f64; 2], b: [f64; 2]| ShapeSpec::Segment { a, b };
        let boxes = [([0.0, 0.0], 4_i64), ([0.0, -0.25], 5)];
        let mut specs = vec![
            (0, seg([-5.0, -4.0], [5.0, -4.0])),
            (1, seg([5.0, -4.0], [5.0, 4.0])),
            (2, seg([5.0, 4.0], [-5.0, 4.0])),
            (3, seg([-5.0, 4.0], [-5.0, -4.0])),
        ];
        for &(center, id) in &boxes {
            let spec = ShapeSpec::Box {
                center,
                size: [1.0, 1.0],
                angle: 0.0,
            };
            specs.push((id, spec));
        }
        let w = World::new(&specs).unwrap();
        // Exit distance of the ray from the origin along `a` out of the unit box at `c`.
        let exit = |c: [f64; 2], a: f64| {
            let d = [a.cos(), a.sin()];
            (0..2)
                .filter(|&k| d[k] != 0.0)
                .map(|k| (c[k] + 0.5 * d[k].signum()) / d[k])
                .fold(f64::INFINITY, f64::min)
        };
        let angles: Vec<f64> = (0..360).map(|k| -PI + k as f64 * TAU / 360.0).collect();
        let (r, ids) = w.scan([0.0, 0.0, 0.0], &angles, 18.0, &[]).unwrap();
        let (r2, ids2) = w
            .raycast(&vec![[0.0, 0.0]; angles.len()], &angles, 18.0, &[])
            .unwrap();
        for (j, &a) in angles.iter().enumerate() {
            let (t4, t5) = (exit(boxes[0].0, a), exit(boxes[1].0, a));
            let want = t4.min(t5);
            for (path, t, id) in [("scan", r[j], ids[j]), ("ray", r2[j], ids2[j])] {
                assert!((t - want).abs() < 1e-12, "{path} beam {j}: {t} vs {want}");
                let own = if id == 4 { t4 } else { t5 };
                assert!(
                    [4, 5].contains(&id) && (own - t).abs() < 1e-12,
                    "{path} beam {j}: id {id} exits at {own}, reported {t}"
                );
            }
        }
    }

    /// Inside a box whose far side is beyond `max_range`, nothing is hit within range.
    #[test]
    fn sensor_inside_a_box_larger_than_the_range_sees_nothing() {
        let w = World::new(&[(
            0,
            ShapeSpec::Box {
                center: [0.0, 0.0],
                size: [10.0, 10.0],
                angle: 0.2,
            },
        )])
        .unwrap();
        let angles = [-2.0, 0.3, 1.5];
        let (r, ids) = w.scan([0.0, 0.0, 0.0], &angles, 2.0, &[]).unwrap();
        let (r2, ids2) = w.raycast(&[[0.0, 0.0]; 3], &angles, 2.0, &[]).unwrap();
        for j in 0..3 {
            assert_eq!((r[j], ids[j]), (f64::INFINITY, -1));
            assert_eq!((r2[j], ids2[j]), (f64::INFINITY, -1));
        }
        // Within range, the far side is seen (5 m along the box's own x axis).
        let (r, ids) = w.scan([0.0, 0.0, 0.2], &[0.0], 18.0, &[]).unwrap();
        assert!((r[0] - 5.0).abs() < 1e-12 && ids[0] == 0);
    }

    #[test]
    fn unsorted_angles_fall_back_to_the_per_ray_path() {
        let w = room();
        let angles = [1.0, -2.0, 0.5, 3.0];
        let (r, ids) = w.scan([0.5, 0.5, 0.2], &angles, 18.0, &[]).unwrap();
        for (j, a) in angles.iter().enumerate() {
            let (t, id) = brute(&w, [0.5, 0.5], 0.2 + a, 18.0, &[]);
            assert!((r[j] - t).abs() < 1e-12);
            assert_eq!(ids[j], id);
        }
    }

    #[test]
    fn sensor_inside_a_circle_sees_its_boundary() {
        let w = room();
        let c = [Circle {
            id: 9,
            center: [0.0, 0.0],
            radius: 0.5,
        }];
        let (r, ids) = w.scan([0.1, 0.0, 0.0], &[0.0, PI / 2.0], 18.0, &c).unwrap();
        assert!((r[0] - 0.4).abs() < 1e-12 && ids[0] == 9);
        assert!((r[1] - (0.25_f64 - 0.01).sqrt()).abs() < 1e-12 && ids[1] == 9);
    }

    #[test]
    fn batch_moves_the_dynamic_circles_per_frame() {
        let w = room();
        let dynamic = [
            Circle {
                id: 7,
                center: [1.0, 0.0],
                radius: 0.25,
            },
            Circle {
                id: 7,
                center: [2.0, 0.0],
                radius: 0.25,
            },
        ];
        let (r, ids) = w
            .scan_batch(&[[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], &[0.0], 18.0, &dynamic)
            .unwrap();
        assert!((r[0] - 0.75).abs() < 1e-12 && (r[1] - 1.75).abs() < 1e-12);
        assert_eq!(ids, vec![7, 7]);
    }

    #[test]
    fn sweep_casts_each_beam_from_its_own_pose_and_moves_the_circles() {
        let w = room();
        let angles: Vec<f64> = (0..16).map(|j| -PI + TAU * j as f64 / 16.0).collect();
        let fractions: Vec<f64> = (0..16).map(|j| j as f64 / 16.0).collect();
        let poses = [[0.3, -0.2, 0.1], [0.9, 0.4, 0.5], [1.2, 0.1, -0.3]];
        let circles: Vec<Circle> = [[1.0, 1.0], [1.4, 0.6], [0.2, 1.8]]
            .iter()
            .map(|&c| Circle {
                id: 99,
                center: c,
                radius: 0.3,
            })
            .collect();
        let (r, ids) = w
            .scan_sweep(&poses, &fractions, &angles, 30.0, &circles)
            .unwrap();
        assert_eq!(r.len(), 2 * 16);
        for k in 0..2 {
            for j in 0..16 {
                let s = fractions[j];
                let (p0, p1) = (poses[k], poses[k + 1]);
                let o = [p0[0] + s * (p1[0] - p0[0]), p0[1] + s * (p1[1] - p0[1])];
                let th = p0[2] + s * wrap(p1[2] - p0[2]) + angles[j];
                let (c0, c1) = (circles[k].center, circles[k + 1].center);
                let c = Circle {
                    id: 99,
                    center: [c0[0] + s * (c1[0] - c0[0]), c0[1] + s * (c1[1] - c0[1])],
                    radius: 0.3,
                };
                let want = brute(&w, o, th, 30.0, &[c]);
                assert!((r[k * 16 + j] - want.0).abs() < 1e-9, "scan {k} beam {j}");
                assert_eq!(ids[k * 16 + j], want.1);
            }
        }
        // Fractions all zero: the batch scan from the first pose of each pair.
        let zeros = vec![0.0; 16];
        let (rz, _) = w
            .scan_sweep(&poses, &zeros, &angles, 30.0, &circles)
            .unwrap();
        let (rb, _) = w
            .scan_batch(&poses[..2], &angles, 30.0, &circles[..2])
            .unwrap();
        for (a, b) in rz.iter().zip(&rb) {
            assert!((a - b).abs() < 1e-9);
        }
        assert!(w
            .scan_sweep(&poses, &[1.5; 16], &angles, 30.0, &circles)
            .is_err());
        assert!(w.scan_sweep(&[], &fractions, &angles, 30.0, &[]).is_err());
    }

    #[test]
    fn surface_distances_are_signed_with_outward_normals() {
        let w = World::new(&[
            (
                0,
                ShapeSpec::Segment {
                    a: [0.0, 0.0],
                    b: [2.0, 0.0],
                },
            ),
            (
                1,
                ShapeSpec::Box {
                    center: [5.0, 0.0],
                    size: [2.0, 1.0],
                    angle: PI / 2.0,
                },
            ),
        ])
        .unwrap();
        let c = [Circle {
            id: 2,
            center: [0.0, 5.0],
            radius: 1.0,
        }];
        let (d, n) = w
            .surface_distances(&[[1.0, 1.0], [3.0, 0.0], [5.0, 0.8], [0.0, 5.5]], &c)
            .unwrap();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        // Point above the middle of the segment.
        assert!(close(d[0], 1.0) && close(n[0][1], 1.0));
        // Beyond the segment's end; left of the (turned) box: its local y faces -x.
        assert!(close(d[3], 1.0) && close(n[3][0], 1.0));
        assert!(close(d[4], 1.5) && close(n[4][0], -1.0));
        // Inside the box, 0.2 from its top face (local x after the turn).
        assert!(close(d[7], -0.2) && close(n[7][1], 1.0));
        // Inside the circle.
        assert!(close(d[11], -0.5) && close(n[11][1], 1.0));
    }

    #[test]
    fn rejects_bad_input() {
        let seg = ShapeSpec::Segment {
            a: [0.0, 0.0],
            b: [0.0, 0.0],
        };
        assert!(World::new(&[(0, seg)]).is_err());
        let bad_box = ShapeSpec::Box {
            center: [0.0, 0.0],
            size: [-1.0, 1.0],
            angle: 0.0,
        };
        assert!(World::new(&[(0, bad_box)]).is_err());
        let nan_circle = ShapeSpec::Circle {
            center: [f64::NAN, 0.0],
            radius: 1.0,
        };
        assert!(World::new(&[(0, nan_circle)]).is_err());
        let w = room();
        assert!(w.raycast(&[[0.0, 0.0]], &[0.0, 1.0], 1.0, &[]).is_err());
        assert!(w.raycast(&[[0.0, 0.0]], &[0.0], 0.0, &[]).is_err());
        assert!(w.raycast(&[[0.0, 0.0]], &[f64::NAN], 1.0, &[]).is_err());
        assert!(w.scan([0.0, f64::INFINITY, 0.0], &[0.0], 1.0, &[]).is_err());
        let c = [Circle {
            id: 1,
            center: [0.0, 0.0],
            radius: 0.0,
        }];
        assert!(w.scan([0.0, 0.0, 0.0], &[0.0], 1.0, &c).is_err());
    }
}
