//! Localization in a known map: the map's walls as a lookup from any point to the nearest
//! wall cell, scan-to-map alignment on it, and the checks that tell a scan that fits the map
//! from one that does not.
//!
//! An exact Euclidean feature transform gives every cell of the occupancy grid the occupied
//! cell nearest to it, so finding the nearest wall of a point costs one table read instead of
//! a tree search (the likelihood field of Thrun et al., Probabilistic Robotics 6.4, and its
//! nearest neighbours). Each wall cell carries the line of the wall through it, fitted to the
//! wall cells around it, for point-to-line residuals: neighbouring cells of one wall share
//! nearly the same line, so a residual does not jump by a cell as a point moves from the
//! reach of one cell to the next, and the line lies between the cells' centres where the
//! wall does. A point farther than `max_distance`
//! from every wall (a person, a change in the scene) has no correspondence: it pulls on
//! nothing.

mod check;
mod edt;
mod fit;
mod track;

pub use check::{check, Agreement, CheckConfig};
pub use edt::{nearest_marked, NONE};
pub use fit::{fit, Fit, FitConfig};
pub use track::{track, TrackConfig, Tracked};

use crate::{invalid, Result};

/// The walls of a map, found from any point by one table read.
#[derive(Debug, Clone)]
pub struct DistanceField {
    resolution: f64,
    /// Field-frame coordinates (m) of the lower-left corner of cell (0, 0).
    origin: [f64; 2],
    width: usize,
    height: usize,
    max_distance: f64,
    /// Per cell, row-major: the index in `walls` of the nearest wall cell.
    nearest: Vec<u32>,
    /// Centres (m) of the occupied cells.
    walls: Vec<[f64; 2]>,
    /// The wall line through each occupied cell: a point on it and its unit normal; the
    /// cell's centre and a zero normal where the wall cells around it do not lie on a line
    /// (corners, posts).
    lines: Vec<([f64; 2], [f64; 2])>,
}

/// The wall cell nearest to a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    /// Its centre (m, field frame).
    pub center: [f64; 2],
    /// A point of the wall's line through it (m): the mean of the wall cells around it.
    pub anchor: [f64; 2],
    /// The line's unit normal, zero when the wall is not line-like there.
    pub normal: [f64; 2],
}

/// Wall cells within this many cells of a wall cell give its line.
const NORMAL_REACH: i64 = 3;

impl DistanceField {
    /// The field of `occupied` (row-major, `height` rows of `width`, row 0 at the lowest y)
    /// for a grid of `resolution` cells/m whose cell (0, 0) has its lower-left corner at
    /// `origin` (m).
    pub fn new(
        occupied: &[bool],
        width: usize,
        height: usize,
        resolution: f64,
        origin: [f64; 2],
        max_distance: f64,
    ) -> Result<Self> {
        if !(resolution > 0.0 && resolution.is_finite()) {
            return Err(invalid!("resolution must be > 0 cells/m, got {resolution}"));
        }
        if !(max_distance > 0.0 && max_distance.is_finite()) {
            return Err(invalid!("max_distance must be > 0 m, got {max_distance}"));
        }
        if !(origin[0].is_finite() && origin[1].is_finite()) {
            return Err(invalid!("origin must be finite, got {origin:?}"));
        }
        if occupied.len() != width * height || width == 0 || height == 0 {
            return Err(invalid!(
                "the occupancy mask must hold {width} x {height} > 0 cells, got {}",
                occupied.len()
            ));
        }
        if width * height >= NONE as usize {
            return Err(invalid!("the grid is too large ({width} x {height} cells)"));
        }
        let cell = 1.0 / resolution;
        let center = |k: usize| {
            [
                origin[0] + ((k % width) as f64 + 0.5) * cell,
                origin[1] + ((k / width) as f64 + 0.5) * cell,
            ]
        };
        // Wall cells get compact indices; the feature transform's flat indices map to them.
        let mut index = vec![NONE; width * height];
        let mut walls = Vec::new();
        for (k, _) in occupied.iter().enumerate().filter(|(_, &o)| o) {
            index[k] = walls.len() as u32;
            walls.push(center(k));
        }
        let nearest = nearest_marked(occupied, width, height)
            .into_iter()
            .map(|k| if k == NONE { NONE } else { index[k as usize] })
            .collect();
        let lines = walls
            .iter()
            .map(|&c| wall_line(occupied, width, height, resolution, origin, c))
            .collect();
        Ok(DistanceField {
            resolution,
            origin,
            width,
            height,
            max_distance,
            nearest,
            walls,
            lines,
        })
    }

    /// Cells per metre.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// The cap (m): no correspondence farther, and the distance reported beyond it.
    pub fn max_distance(&self) -> f64 {
        self.max_distance
    }

    /// `(width, height)` in cells.
    pub fn shape(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The wall cell nearest to the cell holding `p` (field frame, m); `None` outside the
    /// grid or in a grid without walls.
    #[inline]
    pub fn nearest(&self, p: [f64; 2]) -> Option<Nearest> {
        let u = (p[0] - self.origin[0]) * self.resolution;
        let v = (p[1] - self.origin[1]) * self.resolution;
        if !(u >= 0.0 && v >= 0.0 && u < self.width as f64 && v < self.height as f64) {
            return None;
        }
        let k = self.nearest[v as usize * self.width + u as usize];
        (k != NONE).then(|| {
            let (anchor, normal) = self.lines[k as usize];
            Nearest {
                center: self.walls[k as usize],
                anchor,
                normal,
            }
        })
    }

    /// Distance (m) from `p` to the centre of the wall cell nearest to its cell, capped at
    /// `max_distance` (also outside the grid).
    #[inline]
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        self.clearance(p).min(self.max_distance)
    }

    /// [`Self::distance`] without the cap; infinite outside the grid or without walls.
    #[inline]
    pub fn clearance(&self, p: [f64; 2]) -> f64 {
        match self.nearest(p) {
            Some(n) => (p[0] - n.center[0]).hypot(p[1] - n.center[1]),
            None => f64::INFINITY,
        }
    }

    /// The capped distances of the cells' centres (m), row-major.
    pub fn distances(&self) -> Vec<f32> {
        let cell = 1.0 / self.resolution;
        (0..self.width * self.height)
            .map(|k| {
                let p = [
                    self.origin[0] + ((k % self.width) as f64 + 0.5) * cell,
                    self.origin[1] + ((k / self.width) as f64 + 0.5) * cell,
                ];
                self.distance(p) as f32
            })
            .collect()
    }
}

/// The line of the wall through the wall cell centred at `c`: the mean of the wall cells
/// within [`NORMAL_REACH`] cells and the direction of their least spread; `c` and a zero
/// normal when they do not lie on a line (the spread across is more than a quarter of the
/// spread along: walls two or three cells thick still count).
fn wall_line(
    occupied: &[bool],
    width: usize,
    height: usize,
    resolution: f64,
    origin: [f64; 2],
    c: [f64; 2],
) -> ([f64; 2], [f64; 2]) {
    let none = (c, [0.0, 0.0]);
    let ci = ((c[0] - origin[0]) * resolution).floor() as i64;
    let cj = ((c[1] - origin[1]) * resolution).floor() as i64;
    let (mut n, mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for j in (cj - NORMAL_REACH).max(0)..=(cj + NORMAL_REACH).min(height as i64 - 1) {
        for i in (ci - NORMAL_REACH).max(0)..=(ci + NORMAL_REACH).min(width as i64 - 1) {
            if occupied[j as usize * width + i as usize] {
                let (x, y) = ((i - ci) as f64, (j - cj) as f64);
                n += 1.0;
                sx += x;
                sy += y;
                sxx += x * x;
                sxy += x * y;
                syy += y * y;
            }
        }
    }
    if n < 3.0 {
        return none;
    }
    let (mx, my) = (sx / n, sy / n);
    let (a, b, d) = (sxx / n - mx * mx, sxy / n - mx * my, syy / n - my * my);
    // Eigenvalues of [[a, b], [b, d]]; the normal is the eigenvector of the small one.
    let half = 0.5 * (a - d);
    let root = half.hypot(b);
    let (big, small) = (0.5 * (a + d) + root, 0.5 * (a + d) - root);
    if small.is_nan() || small > 0.25 * big || big <= 0.0 {
        return none;
    }
    let (x, y) = if b == 0.0 {
        if a <= d {
            (1.0, 0.0)
        } else {
            (0.0, 1.0)
        }
    } else {
        (small - d, b)
    };
    let norm = x.hypot(y);
    let cell = 1.0 / resolution;
    ([c[0] + mx * cell, c[1] + my * cell], [x / norm, y / norm])
}

/// `pose ∘ p`: point `p` of a frame at `pose` (x, y, theta) in the outer frame.
#[inline]
fn transform(pose: [f64; 3], (c, s): (f64, f64), p: [f64; 2]) -> [f64; 2] {
    [pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1]]
}

fn check_points(points: &[[f64; 2]], pose: [f64; 3]) -> Result<()> {
    if pose.iter().any(|v| !v.is_finite()) {
        return Err(invalid!("pose must be finite, got {pose:?}"));
    }
    if let Some(i) = points
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(invalid!("points[{i}] is not finite"));
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A 10 m x 8 m room at 20 cells/m (walls one cell thick, on cell centres) with a 1 m
    /// box inside, and points sampled on its surfaces.
    pub(crate) fn room() -> (DistanceField, Vec<[f64; 2]>) {
        let res = 20.0;
        let (w, h) = (220, 180);
        let origin = [-5.525, -4.525];
        let mut occ = vec![false; w * h];
        let mut surface = Vec::new();
        let mut mark = |x: f64, y: f64| {
            let i = ((x - origin[0]) * res).floor() as usize;
            let j = ((y - origin[1]) * res).floor() as usize;
            occ[j * w + i] = true;
        };
        for k in 0..400 {
            let t = k as f64 / 400.0;
            for p in [
                [-5.0 + 10.0 * t, -4.0],
                [-5.0 + 10.0 * t, 4.0],
                [-5.0, -4.0 + 8.0 * t],
                [5.0, -4.0 + 8.0 * t],
            ] {
                mark(p[0], p[1]);
                surface.push(p);
            }
        }
        for k in 0..40 {
            let t = k as f64 / 40.0;
            for p in [
                [1.0 + t, 1.0],
                [1.0 + t, 2.0],
                [1.0, 1.0 + t],
                [2.0, 1.0 + t],
            ] {
                mark(p[0], p[1]);
                surface.push(p);
            }
        }
        let field = DistanceField::new(&occ, w, h, res, origin, 1.0).unwrap();
        (field, surface)
    }

    #[test]
    fn nearest_walls_distances_and_normals() {
        let (f, _) = room();
        // Midway between the box (x = 1) and the left wall (x = -5), level with the box.
        assert_eq!(f.distance([-1.0, 1.5]), 1.0, "capped");
        // 0.3 m right of the left wall (cell centres at x = -5): its normal is along x.
        let p = [-4.7, 0.0];
        assert!((f.distance(p) - 0.3).abs() < 1e-9, "{}", f.distance(p));
        let n = f.nearest(p).unwrap();
        assert!(
            (n.normal[0].abs() - 1.0).abs() < 1e-9 && n.normal[1].abs() < 1e-9,
            "{n:?}"
        );
        // Near the box's corner the wall cells make an L: no normal.
        assert_eq!(f.nearest([0.95, 0.95]).unwrap().normal, [0.0, 0.0]);
        // Outside the grid: the cap, and no wall.
        assert_eq!(f.distance([100.0, 0.0]), 1.0);
        assert_eq!(f.distance([f64::NAN, 0.0]), 1.0);
        assert!(f.nearest([-100.0, 0.0]).is_none());
        assert!(DistanceField::new(&[true], 1, 1, 0.0, [0.0, 0.0], 1.0).is_err());
        assert!(DistanceField::new(&[true], 2, 1, 10.0, [0.0, 0.0], 1.0).is_err());
        let empty = DistanceField::new(&[false; 4], 2, 2, 10.0, [0.0, 0.0], 1.0).unwrap();
        assert!(empty.nearest([0.1, 0.1]).is_none() && empty.distance([0.1, 0.1]) == 1.0);
    }
}
