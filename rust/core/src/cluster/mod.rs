//! Segmenting scan points into clusters, one file per method: grid Euclidean clustering
//! (single linkage at a distance tolerance; [`euclidean`], on a dense grid in [`dense`]),
//! the paper's K-NN baseline ([`knn`]), and for ordered scans jump-distance segmentation
//! with the adaptive breakpoint threshold of Borges and Aldon (2004) and the free ends of
//! each cluster ([`ordered`]).
//!
//! Every function returns one label per input point: clusters are numbered `0..C` in the
//! order of their first point, and `-1` marks points that belong to no kept cluster
//! (non-finite points, or clusters outside `[min_size, max_size]`).

mod corners;
mod dense;
mod euclidean;
mod knn;
mod ordered;
#[cfg(test)]
mod tests;
mod union_find;

pub use corners::{split_corners, CornerSplit};
pub use euclidean::euclidean_clusters;
pub use knn::knn_clusters;
pub use ordered::{
    free_ends, jump_segments, link_along_scan, scan_points, split_occluders, JumpParams,
    OccluderSplit, ScanLinks,
};

use crate::{invalid, Result};

/// Size limits of kept clusters, in points.
#[derive(Debug, Clone, Copy)]
pub struct SizeLimits {
    /// Smallest kept cluster (>= 1).
    pub min_size: usize,
    /// Largest kept cluster.
    pub max_size: usize,
}

impl Default for SizeLimits {
    fn default() -> Self {
        SizeLimits {
            min_size: 1,
            max_size: usize::MAX,
        }
    }
}

impl SizeLimits {
    fn check(&self) -> Result<()> {
        if self.min_size < 1 {
            return Err(invalid!("min_size must be >= 1, got {}", self.min_size));
        }
        if self.max_size < self.min_size {
            return Err(invalid!(
                "max_size ({}) must be >= min_size ({})",
                self.max_size,
                self.min_size
            ));
        }
        Ok(())
    }
}

/// Labels from cluster roots: `roots[i]` is any per-cluster key (`u32::MAX` for "no
/// cluster"). Clusters are numbered in the order of their first point; clusters whose size
/// is outside `limits` get -1.
fn relabel(roots: &[u32], limits: SizeLimits) -> Vec<i64> {
    let n = roots.len();
    let mut first_label = vec![u32::MAX; n];
    let mut dense = Vec::with_capacity(n);
    let mut sizes: Vec<usize> = Vec::new();
    for &r in roots {
        if r == u32::MAX {
            dense.push(u32::MAX);
            continue;
        }
        let slot = &mut first_label[r as usize];
        if *slot == u32::MAX {
            *slot = sizes.len() as u32;
            sizes.push(0);
        }
        sizes[*slot as usize] += 1;
        dense.push(*slot);
    }
    let mut next = 0i64;
    let final_label: Vec<i64> = sizes
        .iter()
        .map(|&s| {
            if s >= limits.min_size && s <= limits.max_size {
                next += 1;
                next - 1
            } else {
                -1
            }
        })
        .collect();
    dense
        .into_iter()
        .map(|d| {
            if d == u32::MAX {
                -1
            } else {
                final_label[d as usize]
            }
        })
        .collect()
}

fn finite(p: &[f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

/// The checks shared by the point clusterings: tolerance, size limits, point count.
fn check_input(n_points: usize, tolerance: f64, limits: SizeLimits) -> Result<()> {
    if !(tolerance.is_finite() && tolerance > 0.0) {
        return Err(invalid!(
            "tolerance must be finite and > 0, got {tolerance}"
        ));
    }
    // The linking test compares squared distances with tolerance^2.
    if !(tolerance * tolerance).is_normal() {
        return Err(invalid!(
            "tolerance must be >= 1.5e-154 m (its square underflows), got {tolerance}"
        ));
    }
    limits.check()?;
    check_len(n_points)
}

/// Most tolerances a point may lie from the origin. Grid cells are numbered
/// `floor(point / cell)` with a rounding error of about `2e-16 * point / cell` cells, which
/// must stay inside the cells' 1e-9 margin; far beyond, the numbers saturate and points far
/// apart would share a cell.
const MAX_TOLERANCES_FROM_ORIGIN: f64 = (1u64 << 21) as f64;

/// Refuses points too far from the origin for cells of the tolerance (see
/// [`MAX_TOLERANCES_FROM_ORIGIN`]); centring the points first lifts the limit.
fn check_cell_range(points: &[[f64; 2]], tolerance: f64) -> Result<()> {
    let extent = points
        .iter()
        .filter(|p| finite(p))
        .fold(0.0f64, |m, p| m.max(p[0].abs()).max(p[1].abs()));
    if extent / tolerance >= MAX_TOLERANCES_FROM_ORIGIN {
        return Err(invalid!(
            "tolerance {tolerance} m is too small for points up to {extent} m from the origin: \
             the grid is exact within 2^21 tolerances of it"
        ));
    }
    Ok(())
}

fn check_len(n: usize) -> Result<()> {
    if n >= u32::MAX as usize {
        return Err(invalid!(
            "at most {} points are supported, got {n}",
            u32::MAX - 1
        ));
    }
    Ok(())
}
