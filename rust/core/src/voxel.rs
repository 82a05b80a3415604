//! Voxel downsampling of 2D point clouds: one mean point per square cell.

use crate::se2::floor_i64;
use crate::{invalid, Result};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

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

#[cfg(test)]
mod tests {
    use super::*;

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
}
