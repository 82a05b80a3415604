//! Exact Euclidean feature transform of a binary grid (Felzenszwalb & Huttenlocher 2012):
//! for every cell, the nearest marked cell.
//!
//! The squared distance from every cell to the nearest marked cell is the lower envelope of
//! parabolas rooted at the marked cells; it separates into a 1-D pass along each column and
//! then along each row, each linear in the number of cells. The root of the lowest parabola
//! is the nearest cell: the column pass keeps its row, the row pass its column.

/// Marks no cell in [`nearest_marked`]'s output.
pub const NONE: u32 = u32::MAX;

/// For every cell of a `width x height` row-major grid, the flat index (`j * width + i`) of
/// the nearest cell where `marked` is true (ties: any of them), or [`NONE`] when none is.
pub fn nearest_marked(marked: &[bool], width: usize, height: usize) -> Vec<u32> {
    assert_eq!(marked.len(), width * height, "mask size");
    assert!(width * height < NONE as usize, "grid too large");
    let n = width.max(height);
    let mut scratch = Envelope::new(n);
    let mut line = vec![0.0f64; n];
    // Columns: the squared distance to the nearest marked cell of the column, and its row.
    let mut d2 = vec![f64::INFINITY; width * height];
    let mut row_of = vec![0u32; width * height];
    for i in 0..width {
        for j in 0..height {
            line[j] = if marked[j * width + i] {
                0.0
            } else {
                f64::INFINITY
            };
        }
        scratch.transform(&line[..height]);
        for j in 0..height {
            d2[j * width + i] = scratch.out[j];
            row_of[j * width + i] = scratch.arg[j] as u32;
        }
    }
    // Rows: the nearest column, whose column pass holds the row.
    let mut nearest = vec![NONE; width * height];
    for j in 0..height {
        let start = j * width;
        line[..width].copy_from_slice(&d2[start..start + width]);
        if line[..width].iter().all(|v| v.is_infinite()) {
            continue;
        }
        scratch.transform(&line[..width]);
        for i in 0..width {
            let col = scratch.arg[i];
            nearest[start + i] = row_of[start + col] * width as u32 + col as u32;
        }
    }
    nearest
}

/// Work space of the 1-D transform: the parabolas of the lower envelope and their bounds,
/// and the result: the transform and the root of the lowest parabola at each position.
struct Envelope {
    /// Roots of the envelope's parabolas.
    roots: Vec<usize>,
    /// `bounds[k]..bounds[k + 1]` is where parabola `k` is lowest.
    bounds: Vec<f64>,
    out: Vec<f64>,
    arg: Vec<usize>,
}

impl Envelope {
    fn new(n: usize) -> Self {
        Envelope {
            roots: vec![0; n],
            bounds: vec![0.0; n + 1],
            out: vec![0.0; n],
            arg: vec![0; n],
        }
    }

    /// `out[q] = min_p (q - p)^2 + f[p]` and `arg[q]` the minimising `p`, for `q < f.len()`;
    /// infinite everywhere (and `arg` 0) when `f` is.
    fn transform(&mut self, f: &[f64]) {
        let n = f.len();
        // Parabolas rooted at infinite values never take part.
        let Some(first) = f.iter().position(|v| v.is_finite()) else {
            self.out[..n].iter_mut().for_each(|v| *v = f64::INFINITY);
            self.arg[..n].iter_mut().for_each(|v| *v = 0);
            return;
        };
        let (v, z) = (&mut self.roots, &mut self.bounds);
        let mut k = 0usize;
        v[0] = first;
        z[0] = f64::NEG_INFINITY;
        z[1] = f64::INFINITY;
        for q in first + 1..n {
            if !f[q].is_finite() {
                continue;
            }
            // z[0] is -inf: the search stops at the first parabola at the latest.
            let mut s = crossing(f, q, v[k]);
            while s <= z[k] {
                k -= 1;
                s = crossing(f, q, v[k]);
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
        }
        let mut k = 0usize;
        for q in 0..n {
            while z[k + 1] < q as f64 {
                k += 1;
            }
            let d = q as f64 - v[k] as f64;
            self.out[q] = d * d + f[v[k]];
            self.arg[q] = v[k];
        }
    }
}

/// Where the parabola rooted at `q` crosses the one rooted at `p < q`.
fn crossing(f: &[f64], q: usize, p: usize) -> f64 {
    ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::Lcg;

    fn d2(a: usize, b: usize, w: usize) -> i64 {
        let (ax, ay, bx, by) = (
            (a % w) as i64,
            (a / w) as i64,
            (b % w) as i64,
            (b / w) as i64,
        );
        (ax - bx).pow(2) + (ay - by).pow(2)
    }

    #[test]
    fn the_nearest_is_as_near_as_by_brute_force() {
        let mut rng = Lcg(7);
        for (w, h, density) in [(17, 9, 0.05), (1, 12, 0.2), (23, 1, 0.1), (31, 29, 0.01)] {
            let marked: Vec<bool> = (0..w * h).map(|_| rng.unit() < density).collect();
            let near = nearest_marked(&marked, w, h);
            for (k, &n) in near.iter().enumerate() {
                let best = (0..w * h).filter(|&m| marked[m]).map(|m| d2(k, m, w)).min();
                match best {
                    None => assert_eq!(n, NONE),
                    Some(b) => {
                        assert!(marked[n as usize]);
                        assert_eq!(d2(k, n as usize, w), b);
                    }
                }
            }
        }
    }

    #[test]
    fn single_point_and_empty() {
        let mut m = vec![false; 5 * 4];
        assert!(nearest_marked(&m, 5, 4).iter().all(|&v| v == NONE));
        m[2 * 5 + 3] = true;
        assert!(nearest_marked(&m, 5, 4).iter().all(|&v| v == 13));
    }
}
