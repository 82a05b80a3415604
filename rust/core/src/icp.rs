//! Iterative closest point in SE(2): point-to-line (default) or point-to-point.
//!
//! Each iteration associates every source point with its nearest target point (exact, ties
//! to the smaller index like `knn::KdTree`), drops pairs farther apart than the gate, weights
//! the rest with a robust kernel and takes one damped Gauss-Newton step on `(x, y, theta)`.
//! Point-to-line uses the target's normals, estimated once per target from its `k` nearest
//! neighbours (principal axis of their scatter); a point whose nearest target point has no
//! line-like neighbourhood is left out.
//!
//! The nearest-point search starts from the point's match of the previous iteration (or the
//! previous source point's) and walks along the target's k-NN lists; a query within half the
//! list radius of the point reached is certified exactly (no other point can be closer), and
//! only the rest fall back to a bucket grid searched ring by ring. Near convergence almost
//! every query is certified in one step. From a far start, the first iterations use every
//! `coarse_stride`-th source point only (see [`align`]).
//!
//! The covariance is the inverse Gauss-Newton Hessian scaled by the residual variance. The
//! Hessian's eigenvalues are floored before inversion, so a direction the geometry does not
//! constrain (a corridor, one wall) gets a large variance instead of a NaN, and the damped
//! step leaves that direction at the initial guess.

#[cfg(test)]
use crate::knn::KdTree;
use crate::se2::{floor_i64, wrap};
use crate::{invalid, Result};
use nalgebra::{Matrix3, Vector3};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Default [`Config::coarse_stride`].
pub const COARSE_STRIDE: usize = 6;
/// The coarse subset needs this many points (so a 6 stride needs 384 source points).
const COARSE_MIN_POINTS: usize = 64;
/// The coarse start is kept only when its first step is at least this long (m or rad):
/// from a close start the full-resolution path is cheap anyway.
const COARSE_FIRST_STEP: f64 = 0.01;
/// The coarse iterations stop once a step is below this (m and rad).
const COARSE_UNTIL: f64 = 0.005;

/// Residual model of the alignment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Distance from each source point to the tangent line of its matched target point.
    PointToLine,
    /// Euclidean distance between matched points.
    PointToPoint,
}

/// Robust kernel weighting the residuals (Hampel et al.; width in m).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// Plain least squares.
    None,
    /// Quadratic below the width, linear above.
    Huber,
    /// `log(1 + (r/c)^2)`: down-weights gross outliers more than Huber.
    Cauchy,
}

/// Parameters of [`align`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// Residual model.
    pub method: Method,
    /// Robust kernel.
    pub kernel: Kernel,
    /// Kernel width (m).
    pub kernel_width: f64,
    /// Pairs farther apart than this (m) are outliers and ignored.
    pub max_correspondence_distance: f64,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Converged when a step moves less than this (m) and less than this (rad).
    pub tolerance: f64,
    /// Coarse start: while the steps are large, iterate on every `coarse_stride`-th source
    /// point only (see [`align`]); 1 turns it off.
    pub coarse_stride: usize,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            method: Method::PointToLine,
            kernel: Kernel::Cauchy,
            kernel_width: 0.1,
            max_correspondence_distance: 0.5,
            max_iterations: 30,
            tolerance: 1e-6,
            coarse_stride: COARSE_STRIDE,
        }
    }
}

impl Config {
    fn validate(&self) -> Result<()> {
        if !(self.kernel_width > 0.0 && self.kernel_width.is_finite()) {
            return Err(invalid!(
                "kernel_width must be > 0, got {}",
                self.kernel_width
            ));
        }
        if self.max_correspondence_distance.is_nan() || self.max_correspondence_distance <= 0.0 {
            return Err(invalid!(
                "max_correspondence_distance must be > 0, got {}",
                self.max_correspondence_distance
            ));
        }
        if self.max_iterations == 0 {
            return Err(invalid!("max_iterations must be >= 1"));
        }
        if self.tolerance.is_nan() || self.tolerance < 0.0 {
            return Err(invalid!("tolerance must be >= 0, got {}", self.tolerance));
        }
        if self.coarse_stride == 0 {
            return Err(invalid!("coarse_stride must be >= 1"));
        }
        Ok(())
    }
}

/// The result of an alignment: the pose of the source frame in the target frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// `(x, y, theta)` (m, m, rad), theta wrapped to [-pi, pi).
    pub pose: [f64; 3],
    /// Row-major 3x3 covariance of `pose` (m^2, m rad, rad^2).
    pub covariance: [f64; 9],
    /// Root mean square of the unweighted inlier residuals (m).
    pub rmse: f64,
    /// Source points matched within the gate at the final pose.
    pub inliers: usize,
    /// Gauss-Newton iterations taken.
    pub iterations: usize,
    /// True when the last step was below the tolerance before the iteration limit.
    pub converged: bool,
}

/// Neighbours used to estimate a normal.
pub const NORMAL_NEIGHBORS: usize = 5;

/// Nearest-neighbour lookup for correspondences: the points bucketed in a uniform grid
/// (compressed rows) and stored in cell order, so that the cells of one grid row are one
/// contiguous run of points. Searched ring by ring outwards from the query's cell; within
/// the ICP gate this visits a handful of points with no allocation, several times faster
/// than a general k-NN query.
#[derive(Debug, Clone)]
struct Buckets {
    lower: [f64; 2],
    cell: f64,
    dims: [i64; 2],
    /// `start[c]..start[c + 1]` indexes `pts` and `ids` for cell `c`.
    start: Vec<u32>,
    /// The points in cell order.
    pts: Vec<[f64; 2]>,
    /// `ids[k]`: the index in the caller's array of `pts[k]`.
    ids: Vec<u32>,
}

/// Bucket size (m) of a compact target: a fine grid visits fewer points per query.
const FINE_BUCKET: f64 = 0.05;
/// Bucket size (m) of a sparse one (whose fine grid would be mostly empty cells, costly to
/// build); grown for very large targets so the grid stays below ~4M cells.
const BUCKET: f64 = 0.1;
/// A target gets the fine grid while it has at most this many cells per point.
const FINE_CELLS_PER_POINT: f64 = 32.0;

impl Buckets {
    fn new(points: &[[f64; 2]]) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if points.is_empty() {
            lo = [0.0; 2];
            hi = [0.0; 2];
        }
        let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let fine_cells =
            ((hi[0] - lo[0]) / FINE_BUCKET + 1.0) * ((hi[1] - lo[1]) / FINE_BUCKET + 1.0);
        let cell = if fine_cells <= FINE_CELLS_PER_POINT * points.len() as f64 {
            FINE_BUCKET
        } else {
            BUCKET.max(extent / 2048.0)
        };
        let dims = [
            ((hi[0] - lo[0]) / cell) as i64 + 1,
            ((hi[1] - lo[1]) / cell) as i64 + 1,
        ];
        let n_cells = (dims[0] * dims[1]) as usize;
        let key = |p: &[f64; 2]| {
            let i = (((p[0] - lo[0]) / cell) as i64).clamp(0, dims[0] - 1);
            let j = (((p[1] - lo[1]) / cell) as i64).clamp(0, dims[1] - 1);
            (j * dims[0] + i) as usize
        };
        let mut start = vec![0u32; n_cells + 1];
        for p in points {
            start[key(p) + 1] += 1;
        }
        for c in 0..n_cells {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut ids = vec![0u32; points.len()];
        let mut pts = vec![[0.0; 2]; points.len()];
        for (idx, p) in points.iter().enumerate() {
            let c = key(p);
            ids[fill[c] as usize] = idx as u32;
            pts[fill[c] as usize] = *p;
            fill[c] += 1;
        }
        Buckets {
            lower: lo,
            cell,
            dims,
            start,
            pts,
            ids,
        }
    }

    /// The points of cells `i0..=i1` of row `j` (clipped to the grid) as a range of `pts`.
    #[inline]
    fn row_span(&self, j: i64, i0: i64, i1: i64) -> std::ops::Range<usize> {
        let (a, b) = (i0.max(0), i1.min(self.dims[0] - 1));
        if j < 0 || j >= self.dims[1] || a > b {
            return 0..0;
        }
        let row = j * self.dims[0];
        self.start[(row + a) as usize] as usize..self.start[(row + b + 1) as usize] as usize
    }

    /// Nearest point within `gate` of `q` as (squared distance, position in `pts`); ties go
    /// to the smaller caller index.
    fn nearest(&self, q: [f64; 2], gate: f64) -> Option<(f64, usize)> {
        let (ui, uj) = (
            (q[0] - self.lower[0]) / self.cell,
            (q[1] - self.lower[1]) / self.cell,
        );
        // `floor` is a libm call without SSE4.1; a query outside the i64 range (where the
        // saturated value differs from the float one) is rejected below either way.
        let (fi, fj) = (floor_i64(ui) as f64, floor_i64(uj) as f64);
        let rings = -floor_i64(-(gate / self.cell)) + 1;
        // A query farther than the gate outside the grid has no neighbour (and this keeps
        // the cell arithmetic far from overflow).
        let r = rings as f64;
        if !(fi >= -r - 1.0
            && fj >= -r - 1.0
            && fi <= self.dims[0] as f64 + r
            && fj <= self.dims[1] as f64 + r)
        {
            return None;
        }
        let (ci, cj) = (fi as i64, fj as i64);
        let (ui, uj) = (ui - fi, uj - fj);
        let margin = ui.min(1.0 - ui).min(uj).min(1.0 - uj).max(0.0);
        let gate2 = gate * gate;
        // Best squared distance (the gate until a point is found), its caller index and position.
        let mut best = (gate2, u32::MAX, usize::MAX);
        let scan = |best: &mut (f64, u32, usize), span: std::ops::Range<usize>| {
            for k in span {
                let p = self.pts[k];
                let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
                let id = self.ids[k];
                if d2 < best.0 || (d2 == best.0 && id < best.1) {
                    *best = (d2, id, k);
                }
            }
        };
        for r in 0..=rings {
            // The ring's top and bottom rows are whole runs; the rows between contribute their
            // two end cells.
            scan(&mut best, self.row_span(cj - r, ci - r, ci + r));
            if r > 0 {
                scan(&mut best, self.row_span(cj + r, ci - r, ci + r));
                for j in (cj - r + 1)..(cj + r) {
                    scan(&mut best, self.row_span(j, ci - r, ci - r));
                    scan(&mut best, self.row_span(j, ci + r, ci + r));
                }
            }
            // Cells of ring r + 1 lie at least r cells plus the query's distance to the
            // nearest side of its own cell away.
            let reach = (r as f64 + margin) * self.cell;
            if best.2 != usize::MAX && best.0 <= reach * reach {
                break;
            }
        }
        let (bd, _, bk) = best;
        (bk != usize::MAX).then_some((bd, bk))
    }

    /// The `k` nearest points of `q` as (squared distance, caller index), ordered by distance
    /// then index: the same list as [`KdTree::nearest`].
    fn nearest_k(&self, q: [f64; 2], k: usize, out: &mut Vec<(f64, usize)>) {
        out.clear();
        if k == 0 || self.pts.is_empty() {
            return;
        }
        let fi = ((q[0] - self.lower[0]) / self.cell).floor();
        let fj = ((q[1] - self.lower[1]) / self.cell).floor();
        let (ci, cj) = (fi as i64, fj as i64);
        let (ui, uj) = (
            (q[0] - self.lower[0]) / self.cell - fi,
            (q[1] - self.lower[1]) / self.cell - fj,
        );
        let margin = ui.min(1.0 - ui).min(uj).min(1.0 - uj).max(0.0);
        let last = self.dims[0].max(self.dims[1]) + ci.abs().max(cj.abs()) + 1;
        // `out` is kept as the k best candidates so far, ordered by (distance, index).
        let push = |out: &mut Vec<(f64, usize)>, span: std::ops::Range<usize>| {
            for i in span {
                let p = self.pts[i];
                let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
                // Farther than the k-th best: out (a tie needs the index comparison below).
                if out.len() == k && d2 > out[k - 1].0 {
                    continue;
                }
                let c = (d2, self.ids[i] as usize);
                // (distance, index) order; the distances are finite and >= 0.
                let before =
                    |a: &(f64, usize), b: &(f64, usize)| a.0 < b.0 || (a.0 == b.0 && a.1 < b.1);
                if out.len() == k {
                    if !before(&c, &out[k - 1]) {
                        continue;
                    }
                    out[k - 1] = c;
                } else {
                    out.push(c);
                }
                // Insertion into the short sorted list, from its end.
                let mut at = out.len() - 1;
                while at > 0 && before(&c, &out[at - 1]) {
                    out.swap(at, at - 1);
                    at -= 1;
                }
            }
        };
        for r in 0..=last {
            push(out, self.row_span(cj - r, ci - r, ci + r));
            if r > 0 {
                push(out, self.row_span(cj + r, ci - r, ci + r));
                for j in (cj - r + 1)..(cj + r) {
                    push(out, self.row_span(j, ci - r, ci - r));
                    push(out, self.row_span(j, ci + r, ci + r));
                }
            }
            // Strictly inside the next ring's reach: a tie on its border is still visited.
            let reach = (r as f64 + margin) * self.cell;
            if out.len() == k && out[k - 1].0 < reach * reach {
                return;
            }
        }
    }
}

/// A target cloud prepared for repeated alignments: its bucket grid, normals and the
/// neighbour lists of the warm-started nearest-point search.
#[derive(Debug, Clone)]
pub struct Target {
    buckets: Buckets,
    points: Vec<[f64; 2]>,
    /// Unit normal per point; `[0, 0]` where the neighbourhood is not line-like.
    normals: Vec<[f64; 2]>,
    /// `normals` in the buckets' point order.
    cell_normals: Vec<[f64; 2]>,
    /// Neighbours per point, in bucket order: `near[k * stride..][..stride]` are the positions
    /// in `buckets.pts` of the `stride` nearest other points of `buckets.pts[k]`.
    near: Vec<u32>,
    stride: usize,
    /// `safe[k]`: a query closer than `sqrt(safe[k])` to `buckets.pts[k]` has its nearest
    /// point among `k` and `near(k)` (a quarter of the squared distance to the farthest of
    /// them, shrunk by 1e-9 against rounding; infinite when they are all the points).
    safe: Vec<f64>,
}

/// Neighbours kept per target point for the warm-started search (more widen the region a
/// query is certified in, but cost a distance each per step).
const WARM_NEIGHBORS: usize = 5;
/// Steps of the walk towards a query along the neighbour lists before the ring search.
const WALK_STEPS: usize = 4;
/// A walk starting farther than `sqrt(WALK_REACH)` times the certified radius is not tried:
/// such a query (far from the target, or the first iterations) rarely ends certified, and
/// the failed walk would only add to the ring search.
const WALK_REACH: f64 = 9.0;
/// No match (in the per-source-point match list).
const NONE: u32 = u32::MAX;

#[inline(always)]
fn dist2(p: [f64; 2], q: [f64; 2]) -> f64 {
    (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)
}

impl Target {
    /// Buckets the points and estimates normals from `k` nearest neighbours (`k >= 2`).
    pub fn new(points: &[[f64; 2]], k: usize) -> Result<Self> {
        if k < 2 {
            return Err(invalid!("normal neighbours must be >= 2, got {k}"));
        }
        if let Some(i) = points
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(invalid!("points[{i}] is not finite"));
        }
        let buckets = Buckets::new(points);
        let n = points.len();
        let mut pos_of = vec![0u32; n];
        for (pos, &id) in buckets.ids.iter().enumerate() {
            pos_of[id as usize] = pos as u32;
        }
        // One k-NN query per point serves both: its first `k` (the same list as a k-NN query,
        // by the (distance, index) order) give the normal, all of them the warm-start list.
        let query = k.max(WARM_NEIGHBORS);
        // The lists leave the point itself out: the walk measures it anyway.
        let stride = query - 1;
        let mut nb = Vec::with_capacity(query);
        let mut normals = vec![[0.0; 2]; n];
        let mut cell_normals = vec![[0.0; 2]; n];
        let mut near = Vec::with_capacity(n * stride);
        let mut safe = Vec::with_capacity(n);
        for (pos, &p) in buckets.pts.iter().enumerate() {
            buckets.nearest_k(p, query, &mut nb);
            let me = buckets.ids[pos] as usize;
            let normal = normal_of(points, &nb[..k.min(nb.len())]);
            normals[me] = normal;
            cell_normals[pos] = normal;
            // The first `stride` others (all of them unless duplicates pushed the point out
            // of its own list); every point left out is at least as far as the last kept.
            let mut last = 0.0;
            let mut kept = 0;
            for &(d2, i) in nb.iter().filter(|c| c.1 != me).take(stride) {
                near.push(pos_of[i]);
                (last, kept) = (d2, kept + 1);
            }
            // A target with fewer points than the query: the list is all of them, padded
            // with the point itself.
            near.extend(std::iter::repeat_n(pos as u32, stride - kept));
            safe.push(if nb.len() < query {
                f64::INFINITY
            } else {
                0.25 * last * (1.0 - 1e-9)
            });
        }
        Ok(Target {
            buckets,
            points: points.to_vec(),
            normals,
            cell_normals,
            near,
            stride,
            safe,
        })
    }

    /// The nearest target point of `q` (squared distance, position in `buckets.pts`) found by
    /// walking from `start` to the closest of each point's neighbours, once the point reached
    /// certifies it (see `safe`); `None` when the walk stops uncertified.
    #[inline]
    fn walk(&self, q: [f64; 2], start: usize) -> Option<(f64, usize)> {
        let (pts, ids) = (&self.buckets.pts, &self.buckets.ids);
        let mut k = start;
        let mut d2 = dist2(pts[k], q);
        if d2 > WALK_REACH * self.safe[k] {
            return None;
        }
        for _ in 0..WALK_STEPS {
            let (mut bd, mut bid, mut bk) = (d2, ids[k], k);
            for &j in &self.near[k * self.stride..(k + 1) * self.stride] {
                let j = j as usize;
                let dj = dist2(pts[j], q);
                if dj < bd || (dj == bd && ids[j] < bid) {
                    (bd, bid, bk) = (dj, ids[j], j);
                }
            }
            // Every point outside k's list is at least 2 sqrt(safe[k]) from k, so farther
            // from q than k is: the best of the list is the nearest.
            if d2 < self.safe[k] {
                return Some((bd, bk));
            }
            if bk == k {
                return None;
            }
            (k, d2) = (bk, bd);
        }
        None
    }

    /// The nearest target point within `gate` of `q` as (squared distance, position in
    /// `buckets.pts`), the same as `Buckets::nearest`. `hint` is a position to walk from
    /// (`NONE` for none); it becomes the nearest point found (within the gate or not), a
    /// good start for a nearby query.
    #[inline]
    fn nearest(&self, q: [f64; 2], gate: f64, hint: &mut u32) -> Option<(f64, usize)> {
        if *hint != NONE {
            if let Some((d2, k)) = self.walk(q, *hint as usize) {
                *hint = k as u32;
                return (d2 <= gate * gate).then_some((d2, k));
            }
        }
        let found = self.buckets.nearest(q, gate);
        *hint = found.map_or(NONE, |(_, k)| k as u32);
        found
    }

    /// Number of target points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the target has no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The target points (the frame they were given in).
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// The unit normals, `[0, 0]` where none could be estimated.
    pub fn normals(&self) -> &[[f64; 2]] {
        &self.normals
    }
}

/// Normal of the line through the neighbours `nb`, or zero when they are not collinear
/// enough (the smaller scatter eigenvalue above a quarter of the larger one) or too few.
fn normal_of(points: &[[f64; 2]], nb: &[(f64, usize)]) -> [f64; 2] {
    if nb.len() < 3 {
        return [0.0, 0.0];
    }
    let m = nb.len() as f64;
    let (mut mx, mut my) = (0.0, 0.0);
    for &(_, i) in nb {
        mx += points[i][0];
        my += points[i][1];
    }
    mx /= m;
    my /= m;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for &(_, i) in nb {
        let (dx, dy) = (points[i][0] - mx, points[i][1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    // Closed-form eigen decomposition of the symmetric 2x2 scatter.
    let tr = sxx + syy;
    let disc = ((sxx - syy).powi(2) + 4.0 * sxy * sxy).sqrt();
    let (l_big, l_small) = (0.5 * (tr + disc), 0.5 * (tr - disc));
    if l_big <= 0.0 || l_small > 0.25 * l_big {
        return [0.0, 0.0];
    }
    // The normal is the eigenvector of the smaller eigenvalue.
    let (nx, ny) = if sxy.abs() > 1e-300 {
        (sxy, l_small - sxx)
    } else if sxx < syy {
        (1.0, 0.0)
    } else {
        (0.0, 1.0)
    };
    let n = (nx * nx + ny * ny).sqrt();
    [nx / n, ny / n]
}

fn weight(kernel: Kernel, c: f64, r: f64) -> f64 {
    match kernel {
        Kernel::None => 1.0,
        Kernel::Huber => {
            let a = r.abs();
            if a <= c {
                1.0
            } else {
                c / a
            }
        }
        Kernel::Cauchy => 1.0 / (1.0 + (r / c).powi(2)),
    }
}

/// Linear system of one linearisation: Hessian, gradient, statistics.
struct System {
    h: Matrix3<f64>,
    /// Upper triangle of `h` while accumulating: (0,0) (0,1) (0,2) (1,1) (1,2) (2,2).
    hu: [f64; 6],
    g: Vector3<f64>,
    sq: f64,
    weighted_sq: f64,
    rows: usize,
    inliers: usize,
}

/// `matches[i]`: where the nearest-point search for `source[i]` starts (its nearest target
/// point at the previous pose, `NONE` at first), updated to the nearest one at `pose`.
fn linearise(
    source: &[[f64; 2]],
    target: &Target,
    pose: [f64; 3],
    cfg: &Config,
    matches: &mut [u32],
) -> System {
    let (c, s) = (pose[2].cos(), pose[2].sin());
    let mut sys = System {
        h: Matrix3::zeros(),
        hu: [0.0; 6],
        g: Vector3::zeros(),
        sq: 0.0,
        weighted_sq: 0.0,
        rows: 0,
        inliers: 0,
    };
    let add_row = |sys: &mut System, j: Vector3<f64>, r: f64| {
        let w = weight(cfg.kernel, cfg.kernel_width, r);
        // The symmetric outer product j j^T w, one triangle.
        let hu = &mut sys.hu;
        hu[0] += j[0] * j[0] * w;
        hu[1] += j[0] * j[1] * w;
        hu[2] += j[0] * j[2] * w;
        hu[3] += j[1] * j[1] * w;
        hu[4] += j[1] * j[2] * w;
        hu[5] += j[2] * j[2] * w;
        sys.g += j * (w * r);
        sys.sq += r * r;
        sys.weighted_sq += w * r * r;
        sys.rows += 1;
    };
    // The nearest point of the previous source point: a close start for a point without
    // a match of its own yet (consecutive beams of a scan are close).
    let mut last = NONE;
    for (p, hint) in source.iter().zip(matches.iter_mut()) {
        // Rotated source point and the transformed point.
        let (rx, ry) = (c * p[0] - s * p[1], s * p[0] + c * p[1]);
        let q = [rx + pose[0], ry + pose[1]];
        if *hint == NONE {
            *hint = last;
        }
        let found = target.nearest(q, cfg.max_correspondence_distance, hint);
        if *hint != NONE {
            last = *hint;
        }
        let Some((_, k)) = found else {
            continue;
        };
        sys.inliers += 1;
        let t = target.buckets.pts[k];
        let (ex, ey) = (q[0] - t[0], q[1] - t[1]);
        let n = target.cell_normals[k];
        if cfg.method == Method::PointToLine {
            // Without a normal a point-to-point row would tie the point to one discrete
            // sample and bias the line fit; such points are left out.
            if n[0] != 0.0 || n[1] != 0.0 {
                let r = n[0] * ex + n[1] * ey;
                let j = Vector3::new(n[0], n[1], n[0] * -ry + n[1] * rx);
                add_row(&mut sys, j, r);
            }
        } else {
            add_row(&mut sys, Vector3::new(1.0, 0.0, -ry), ex);
            add_row(&mut sys, Vector3::new(0.0, 1.0, rx), ey);
        }
    }
    let u = sys.hu;
    sys.h = Matrix3::new(u[0], u[1], u[2], u[1], u[3], u[4], u[2], u[4], u[5]);
    sys
}

/// Smallest Hessian eigenvalue kept, relative to the largest: below it a direction is
/// treated as unconstrained.
const EIGEN_FLOOR: f64 = 1e-6;

/// Inverse of a symmetric positive semi-definite 3x3 matrix with floored eigenvalues.
fn floored_inverse(h: &Matrix3<f64>) -> Matrix3<f64> {
    let eig = h.symmetric_eigen();
    let top = eig.eigenvalues.max().max(1e-12);
    let mut inv = Matrix3::zeros();
    for k in 0..3 {
        let l = eig.eigenvalues[k].max(EIGEN_FLOOR * top);
        let v = eig.eigenvectors.column(k);
        inv += v * v.transpose() / l;
    }
    inv
}

/// The damped Gauss-Newton step of `sys`; `None` when it cannot be solved.
fn gauss_newton_step(sys: &System) -> Option<Vector3<f64>> {
    // Levenberg-style damping keeps unconstrained directions where they are.
    let damping = 1e-9 * sys.h.trace().max(1e-12);
    let a = sys.h + Matrix3::identity() * damping;
    let dx = a.cholesky()?.solve(&(-sys.g));
    dx.iter().all(|v| v.is_finite()).then_some(dx)
}

/// Aligns `source` (points in their own frame) to `target`, starting from `initial` (the
/// guessed pose of the source frame in the target frame).
///
/// Coarse start: with at least `64 * coarse_stride` source points, the first step is taken on
/// every `coarse_stride`-th point; if it moves 1 cm or 0.01 rad or more, such steps go on
/// until one is below 5 mm and 5 mrad, then the full set iterates to the tolerance (all of
/// them count as iterations). A closer start takes the full-resolution path from `initial`.
///
/// Errors on non-finite input. An empty source or target, or no pair within the gate, gives
/// an `Alignment` at `initial` with zero inliers, infinite rmse and `converged = false`.
pub fn align(
    source: &[[f64; 2]],
    target: &Target,
    initial: [f64; 3],
    cfg: &Config,
) -> Result<Alignment> {
    cfg.validate()?;
    if initial.iter().any(|v| !v.is_finite()) {
        return Err(invalid!("initial must be finite, got {initial:?}"));
    }
    if let Some(i) = source
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(invalid!("source[{i}] is not finite"));
    }
    let mut pose = [initial[0], initial[1], wrap(initial[2])];
    let mut iterations = 0;
    let mut converged = false;
    let mut matches = vec![NONE; source.len()];
    let stride = cfg.coarse_stride;
    if stride > 1 && source.len() >= COARSE_MIN_POINTS * stride {
        // Coarse start: far from the solution most points need a ring search and the steps
        // only have to bring the pose close, so a subset does; the full set then converges.
        let coarse: Vec<[f64; 2]> = source.iter().step_by(stride).copied().collect();
        let mut cm = vec![NONE; coarse.len()];
        let mut cs = linearise(&coarse, target, pose, cfg, &mut cm);
        while iterations < cfg.max_iterations && cs.rows >= 3 {
            let Some(dx) = gauss_newton_step(&cs) else {
                break;
            };
            let (dt, dr) = (dx[0].hypot(dx[1]), dx[2].abs());
            if iterations == 0 && dt < COARSE_FIRST_STEP && dr < COARSE_FIRST_STEP {
                // A close start: the plain full-resolution path from `initial`.
                break;
            }
            pose = [pose[0] + dx[0], pose[1] + dx[1], wrap(pose[2] + dx[2])];
            iterations += 1;
            if dt < COARSE_UNTIL && dr < COARSE_UNTIL {
                break;
            }
            cs = linearise(&coarse, target, pose, cfg, &mut cm);
        }
        if iterations > 0 {
            for (i, &m) in cm.iter().enumerate() {
                matches[i * stride] = m;
            }
        }
    }
    let mut sys = linearise(source, target, pose, cfg, &mut matches);
    while iterations < cfg.max_iterations && sys.rows >= 3 {
        let Some(dx) = gauss_newton_step(&sys) else {
            break;
        };
        // The residuals were linearised in (x, y, theta) directly: the update is additive.
        pose = [pose[0] + dx[0], pose[1] + dx[1], wrap(pose[2] + dx[2])];
        iterations += 1;
        sys = linearise(source, target, pose, cfg, &mut matches);
        if dx[0].hypot(dx[1]) < cfg.tolerance && dx[2].abs() < cfg.tolerance {
            converged = true;
            break;
        }
    }
    let (rmse, covariance) = if sys.inliers == 0 || sys.rows == 0 {
        (
            f64::INFINITY,
            [
                f64::INFINITY,
                0.0,
                0.0,
                0.0,
                f64::INFINITY,
                0.0,
                0.0,
                0.0,
                f64::INFINITY,
            ],
        )
    } else {
        let dof = sys.rows.saturating_sub(3).max(1) as f64;
        let var = (sys.weighted_sq / dof).max(1e-12);
        let cov = floored_inverse(&sys.h) * var;
        let mut out = [0.0; 9];
        for r in 0..3 {
            for c in 0..3 {
                out[3 * r + c] = cov[(r, c)];
            }
        }
        ((sys.sq / sys.rows as f64).sqrt(), out)
    };
    Ok(Alignment {
        pose,
        covariance,
        rmse,
        inliers: sys.inliers,
        iterations,
        converged,
    })
}

/// A multiplicative hash for cell keys (the default SipHash is several times slower).
#[derive(Default)]
struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(8) ^ b as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        }
    }
    fn write_i64(&mut self, v: i64) {
        self.0 = (v as u64)
            .wrapping_mul(0x9e37_79b9_7f4a_7c15)
            .rotate_left(29);
    }
}

/// One point per `size` m square cell, the mean of the points in it, cells in increasing
/// order of the key `(floor(x / size) << 32) + floor(y / size)` (wrapping, as numpy's int64
/// arithmetic), each mean summed in input order.
///
/// Errors on a non-positive or non-finite `size` or non-finite points.
pub fn voxel_mean(points: &[[f64; 2]], size: f64) -> Result<Vec<[f64; 2]>> {
    if !(size > 0.0 && size.is_finite()) {
        return Err(invalid!("voxel size must be > 0, got {size}"));
    }
    if let Some(i) = points
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(invalid!("points[{i}] is not finite"));
    }
    let key = |p: &[f64; 2]| {
        let (cx, cy) = (floor_i64(p[0] / size), floor_i64(p[1] / size));
        cx.wrapping_shl(32).wrapping_add(cy)
    };
    // Cells in first-seen order with their sums accumulated in input order, then sorted by key.
    let mut slot: HashMap<i64, usize, BuildHasherDefault<KeyHasher>> =
        HashMap::with_capacity_and_hasher(points.len() / 2, Default::default());
    let mut cells: Vec<(i64, f64, f64, usize)> = Vec::new();
    for p in points {
        let k = key(p);
        let at = *slot.entry(k).or_insert_with(|| {
            cells.push((k, 0.0, 0.0, 0));
            cells.len() - 1
        });
        let c = &mut cells[at];
        c.1 += p[0];
        c.2 += p[1];
        c.3 += 1;
    }
    cells.sort_unstable_by_key(|c| c.0);
    let out = cells
        .iter()
        .map(|c| [c.1 / c.3 as f64, c.2 / c.3 as f64])
        .collect();
    Ok(out)
}

/// One-shot [`align`] that builds the target first.
pub fn icp(
    source: &[[f64; 2]],
    target: &[[f64; 2]],
    initial: [f64; 3],
    cfg: &Config,
) -> Result<Alignment> {
    let t = Target::new(target, NORMAL_NEIGHBORS)?;
    align(source, &t, initial, cfg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::se2::{inverse, transform};

    /// A closed room with a few boxes, sampled densely: well conditioned in x, y and theta.
    fn room() -> Vec<[f64; 2]> {
        let mut pts = Vec::new();
        let n = 200;
        for i in 0..n {
            let t = i as f64 / n as f64;
            pts.push([-4.0 + 8.0 * t, -3.0]);
            pts.push([-4.0 + 8.0 * t, 3.0]);
            pts.push([-4.0, -3.0 + 6.0 * t]);
            pts.push([4.0, -3.0 + 6.0 * t]);
            pts.push([1.0 + 0.5 * t, 1.0]);
            pts.push([1.0, 1.0 + 0.5 * t]);
        }
        pts
    }

    #[test]
    fn recovers_known_transform_both_methods() {
        let target = room();
        // Point-to-point has local minima one sample spacing (4 cm) apart, so it starts closer.
        for (method, truth) in [
            (Method::PointToLine, [0.12, -0.08, 0.05]),
            (Method::PointToPoint, [0.01, -0.008, 0.004]),
        ] {
            // Source points in the source frame: target points seen from `truth`.
            let source = transform(inverse(truth), &target);
            let cfg = Config {
                method,
                max_iterations: 100,
                ..Config::default()
            };
            let a = icp(&source, &target, [0.0, 0.0, 0.0], &cfg).unwrap();
            for (got, want) in a.pose.iter().zip(truth) {
                assert!((got - want).abs() < 1e-6, "{method:?} {a:?}");
            }
            assert!(a.converged);
            assert_eq!(a.inliers, source.len());
        }
    }

    #[test]
    fn coarse_start_reaches_the_same_solution() {
        let target = room();
        let truth = [0.12, -0.08, 0.05];
        let source = transform(inverse(truth), &target);
        for stride in [1, 3, 6] {
            let cfg = Config {
                coarse_stride: stride,
                max_iterations: 100,
                ..Config::default()
            };
            let a = icp(&source, &target, [0.0; 3], &cfg).unwrap();
            for (got, want) in a.pose.iter().zip(truth) {
                assert!((got - want).abs() < 1e-9, "stride {stride}: {a:?}");
            }
            assert!(a.converged && a.inliers == source.len());
        }
        let bad = Config {
            coarse_stride: 0,
            ..Config::default()
        };
        assert!(icp(&source, &target, [0.0; 3], &bad).is_err());
    }

    #[test]
    fn one_wall_gives_large_variance_along_it() {
        let wall: Vec<[f64; 2]> = (0..300).map(|i| [i as f64 * 0.02, 1.0]).collect();
        let source = transform([-0.1, -0.02, 0.0], &wall);
        let a = icp(&source, &wall, [0.0, 0.0, 0.0], &Config::default()).unwrap();
        assert!(a.pose.iter().all(|v| v.is_finite()));
        assert!((a.pose[1] - 0.02).abs() < 1e-6);
        // Along the wall (x) the variance dwarfs the one across it (y).
        assert!(a.covariance[0] > 1e3 * a.covariance[4]);
    }

    #[test]
    fn buckets_find_the_same_nearest_point_as_the_tree() {
        let pts = room();
        let tree = KdTree::new(&pts).unwrap();
        let b = Buckets::new(&pts);
        let mut g = crate::testing::Lcg(1);
        for _ in 0..2000 {
            let x = g.unit() * 12.0 - 6.0;
            let y = g.unit() * 10.0 - 5.0;
            let want = tree.nearest_one([x, y]).filter(|c| c.0 <= 0.25);
            let got = b
                .nearest([x, y], 0.5)
                .map(|(d2, k)| (d2, b.ids[k] as usize));
            assert_eq!(got, want, "{x} {y}");
        }
    }

    #[test]
    fn warm_search_finds_the_ring_search_answer_from_any_start() {
        // Noisy room points plus duplicates and an isolated point: certified walks must give
        // exactly the ring search's answer, whatever the start.
        let mut g = crate::testing::Lcg(7);
        let mut rnd = || g.unit();
        let mut pts: Vec<[f64; 2]> = room()
            .iter()
            .map(|p| [p[0] + 0.01 * (rnd() - 0.5), p[1] + 0.01 * (rnd() - 0.5)])
            .collect();
        pts.extend([[0.0, 0.0]; 8]);
        pts.push([30.0, -20.0]);
        let t = Target::new(&pts, NORMAL_NEIGHBORS).unwrap();
        let n = t.len();
        let mut walked = 0;
        for it in 0..20000 {
            // Queries near the points (as in ICP) or anywhere.
            let q = if it % 2 == 0 {
                let p = pts[(rnd() * n as f64) as usize];
                [p[0] + 0.06 * (rnd() - 0.5), p[1] + 0.06 * (rnd() - 0.5)]
            } else {
                [rnd() * 12.0 - 6.0, rnd() * 10.0 - 5.0]
            };
            // Starts: anywhere, or near the answer (as in late ICP iterations).
            let want = t.buckets.nearest(q, 0.5);
            let start = match want {
                Some((_, k)) if rnd() < 0.5 => {
                    t.near[k * t.stride + (rnd() * t.stride as f64) as usize]
                }
                _ => (rnd() * n as f64) as u32,
            };
            let mut hint = start;
            let got = t.nearest(q, 0.5, &mut hint);
            assert_eq!(got, want, "{q:?} from {start}");
            walked += t.walk(q, start as usize).is_some() as usize;
            if let Some((_, k)) = got {
                assert_eq!(hint as usize, k);
            }
        }
        // The test exercised the walk, not only the fallback.
        assert!(walked > 2000, "{walked}");
        // Every point with the duplicates (whose lists do not all hold themselves).
        for (k, &p) in t.buckets.pts.iter().enumerate() {
            let mut hint = ((k * 7919) % n) as u32;
            assert_eq!(t.nearest(p, 0.5, &mut hint), t.buckets.nearest(p, 0.5));
        }
        // A tiny target: the lists hold every point.
        let tiny = Target::new(&[[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]], NORMAL_NEIGHBORS).unwrap();
        for q in [[0.4, 0.1], [5.0, 5.0], [0.0, 1.0]] {
            let mut hint = 2;
            assert_eq!(
                tiny.nearest(q, 10.0, &mut hint),
                tiny.buckets.nearest(q, 10.0)
            );
        }
    }

    #[test]
    fn bucket_knn_equals_the_tree() {
        let mut pts = room();
        pts.extend([[0.0, 0.0], [0.0, 0.0], [30.0, -20.0]]);
        let tree = KdTree::new(&pts).unwrap();
        let b = Buckets::new(&pts);
        let mut out = Vec::new();
        for (n, &q) in pts.iter().enumerate().step_by(7) {
            for k in [1, 5, 12] {
                b.nearest_k(q, k, &mut out);
                assert_eq!(out, tree.nearest(q, k), "point {n}, k {k}");
            }
        }
        b.nearest_k([500.0, 500.0], 3, &mut out);
        assert_eq!(out, tree.nearest([500.0, 500.0], 3));
    }

    #[test]
    fn voxel_mean_averages_each_cell() {
        let pts = [
            [0.01, 0.01],
            [-0.01, 0.02],
            [0.03, 0.04],
            [0.12, -0.07],
            [0.14, -0.09],
            [-0.01, 0.03],
        ];
        let got = voxel_mean(&pts, 0.1).unwrap();
        // Cells (x, y): (-1, 0) holds two points, (0, 0) two, (1, -1) two; key order.
        let want = [[-0.01, 0.025], [0.02, 0.025], [0.13, -0.08]];
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g[0] - w[0]).abs() < 1e-15 && (g[1] - w[1]).abs() < 1e-15,
                "{got:?}"
            );
        }
        assert!(voxel_mean(&[], 0.1).unwrap().is_empty());
        assert!(voxel_mean(&pts, 0.0).is_err());
        assert!(voxel_mean(&[[f64::NAN, 0.0]], 0.1).is_err());
    }

    #[test]
    fn empty_and_bad_input() {
        let t = Target::new(&[], NORMAL_NEIGHBORS).unwrap();
        let a = align(&[[1.0, 1.0]], &t, [0.0, 0.0, 0.0], &Config::default()).unwrap();
        assert_eq!(a.inliers, 0);
        assert!(!a.converged);
        assert!(icp(&[[f64::NAN, 0.0]], &room(), [0.0; 3], &Config::default()).is_err());
        assert!(icp(
            &room(),
            &room(),
            [f64::INFINITY, 0.0, 0.0],
            &Config::default()
        )
        .is_err());
    }
}
