//! An ICP target: the points, their normals and the warm-started nearest-point search
//! (walks along each point's neighbour list, certified exactly, with the bucket grid as
//! the fallback).

use super::buckets::Buckets;
use crate::{invalid, Result};

/// Neighbours used to estimate a normal.
pub const NORMAL_NEIGHBORS: usize = 5;

/// A target cloud prepared for repeated alignments: its bucket grid, normals and the
/// neighbour lists of the warm-started nearest-point search.
#[derive(Debug, Clone)]
pub struct Target {
    pub(super) buckets: Buckets,
    points: Vec<[f64; 2]>,
    /// Unit normal per point; `[0, 0]` where the neighbourhood is not line-like.
    normals: Vec<[f64; 2]>,
    /// `normals` in the buckets' point order.
    pub(super) cell_normals: Vec<[f64; 2]>,
    /// Neighbours per point, in bucket order: `near[k * stride..][..stride]` are the positions
    /// in `buckets.pts` of the `stride` nearest other points of `buckets.pts[k]`.
    pub(super) near: Vec<u32>,
    pub(super) stride: usize,
    /// `safe[k]`: a query closer than `sqrt(safe[k])` to `buckets.pts[k]` has its nearest
    /// point among `k` and `near(k)` (a quarter of the squared distance to the farthest of
    /// them, shrunk by 1e-9 against rounding; infinite when they are all the points).
    safe: Vec<f64>,
    /// `solo[k]`: a query closer than `sqrt(solo[k])` to `buckets.pts[k]` has `k` as its
    /// nearest point (a quarter of the squared distance to its nearest other point, shrunk
    /// like `safe`): no list to scan.
    solo: Vec<f64>,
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
pub(super) const NONE: u32 = u32::MAX;
/// A source point with no target point within the gate plus this (m) stays without one
/// until it has moved this far (see [`Seed`]).
pub(super) const CLEAR_MARGIN: f64 = 0.05;

/// A source point's search state between the iterations of one alignment.
#[derive(Debug, Clone, Copy)]
pub(super) struct Seed {
    /// Position in `buckets.pts` to walk from: the point's nearest target point at the last
    /// pose (within the gate or not), `NONE` for none.
    pub(super) hint: u32,
    /// Where the point last was with no target point within the gate plus [`CLEAR_MARGIN`]
    /// (NaN: nowhere). Closer to it than the margin there is none within the gate either
    /// (triangle inequality), and the ring search, which visits every cell of the gate for
    /// nothing, is skipped: most of the search time of outliers (a walker, a far wall the
    /// local map has not seen) near convergence.
    pub(super) clear: [f64; 2],
}

impl Seed {
    /// No hint, nowhere clear.
    pub(super) const NEW: Seed = Seed {
        hint: NONE,
        clear: [f64::NAN; 2],
    };
}

#[inline(always)]
pub(super) fn dist2(p: [f64; 2], q: [f64; 2]) -> f64 {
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
        let mut solo = Vec::with_capacity(n);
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
            // The nearest other point is the first of the list (none: alone, any query).
            let first = nb.iter().find(|c| c.1 != me).map_or(f64::INFINITY, |c| c.0);
            solo.push(0.25 * first * (1.0 - 1e-9));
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
            solo,
        })
    }

    /// The nearest target point of `q` (squared distance, position in `buckets.pts`) found by
    /// walking from `start` to the closest of each point's neighbours, once the point reached
    /// certifies it (see `safe`); `None` when the walk stops uncertified.
    #[inline]
    pub(super) fn walk(&self, q: [f64; 2], start: usize) -> Option<(f64, usize)> {
        let (pts, ids) = (&self.buckets.pts, &self.buckets.ids);
        let mut k = start;
        let mut d2 = dist2(pts[k], q);
        // Within half the distance to k's nearest other point, every other point is
        // farther from q than k is (triangle inequality): the common case near convergence.
        if d2 < self.solo[k] {
            return Some((d2, k));
        }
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
    /// `buckets.pts`), the same as `Buckets::nearest`. The search walks from `seed.hint`
    /// (`NONE`: none), which becomes the nearest point found (within the gate or not, a good
    /// start for a nearby query). It answers `None` at once while `q` is within
    /// [`CLEAR_MARGIN`] of `seed.clear`; when the ring search finds nothing within the gate
    /// plus that margin, `seed.clear` becomes `q`.
    #[inline]
    pub(super) fn nearest(&self, q: [f64; 2], gate: f64, seed: &mut Seed) -> Option<(f64, usize)> {
        // NaN (nowhere clear) compares false.
        if dist2(seed.clear, q) < CLEAR_MARGIN * CLEAR_MARGIN * (1.0 - 1e-9) {
            seed.hint = NONE;
            return None;
        }
        if seed.hint != NONE {
            if let Some((d2, k)) = self.walk(q, seed.hint as usize) {
                seed.hint = k as u32;
                return (d2 <= gate * gate).then_some((d2, k));
            }
        }
        // The nearest within the wider ball is the nearest within the gate when it lies
        // there: the same (distance, index) order over fewer points.
        let found = self.buckets.nearest(q, gate + CLEAR_MARGIN);
        seed.hint = found.map_or(NONE, |(_, k)| k as u32);
        seed.clear = if found.is_none() { q } else { [f64::NAN; 2] };
        found.filter(|&(d2, _)| d2 <= gate * gate)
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
