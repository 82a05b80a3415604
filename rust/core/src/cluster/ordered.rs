//! Ordered scans: valid returns as points, jump-distance segmentation with the adaptive
//! breakpoint threshold of Borges and Aldon (2004), and the free ends of each cluster.

use super::union_find::UnionFind;
use super::{check_len, relabel, SizeLimits};
use crate::{invalid, Result};

/// Valid returns of an ordered scan as points in the robot frame, with the precomputed
/// cosines and sines of the beam angles and of the sensor mount angle: returns the points
/// (`x + c (r cos a) - s (r sin a)`, `y + s (r cos a) + c (r sin a)`, evaluated left to
/// right) and the beam index of each. A return is valid when finite and within
/// `[min_range, max_range]`.
pub fn scan_points(
    ranges: &[f64],
    cos_a: &[f64],
    sin_a: &[f64],
    min_range: f64,
    max_range: f64,
    mount: [f64; 4],
) -> Result<(Vec<[f64; 2]>, Vec<usize>)> {
    if cos_a.len() != ranges.len() || sin_a.len() != ranges.len() {
        return Err(invalid!(
            "ranges, cosines and sines must have the same length, got {}, {} and {}",
            ranges.len(),
            cos_a.len(),
            sin_a.len()
        ));
    }
    let [x, y, c, s] = mount;
    let mut pts = Vec::with_capacity(ranges.len());
    let mut beams = Vec::with_capacity(ranges.len());
    for (i, &r) in ranges.iter().enumerate() {
        if r.is_finite() && r >= min_range && r <= max_range {
            let (px, py) = (r * cos_a[i], r * sin_a[i]);
            pts.push([x + c * px - s * py, y + s * px + c * py]);
            beams.push(i);
        }
    }
    Ok((pts, beams))
}

/// Parameters of the adaptive breakpoint detector (Borges and Aldon 2004).
#[derive(Debug, Clone, Copy)]
pub struct JumpParams {
    /// Worst incidence angle (rad) of a surface still seen as continuous, `0 < lambda < pi`.
    pub lambda: f64,
    /// Range noise standard deviation (m); the threshold adds `3 * sigma`.
    pub sigma: f64,
    /// Whether the scan covers a full turn, so that the last and first beams are neighbours.
    pub wrap: bool,
}

/// Jump-distance segmentation of an ordered scan. Consecutive valid returns `p_{n-1}`, `p_n`
/// (ranges `r`, beam angles `phi`) stay in one segment when
/// `|p_n - p_{n-1}| <= r_{n-1} * sin(dphi) / sin(lambda - dphi) + 3 sigma` with
/// `dphi = |phi_n - phi_{n-1}|` (the Borges-Aldon adaptive threshold, where the smaller range
/// is used as `r_{n-1}` so the test is symmetric); a gap `dphi >= lambda` always breaks.
/// Invalid beams (non-finite or non-positive range) get -1 and are skipped, so a dropout
/// does not split a surface. With `wrap`, the last and first valid returns are tested too.
pub fn jump_segments(
    ranges: &[f64],
    angles: &[f64],
    params: JumpParams,
    limits: SizeLimits,
) -> Result<Vec<i64>> {
    if ranges.len() != angles.len() {
        return Err(invalid!(
            "ranges and angles must have the same length, got {} and {}",
            ranges.len(),
            angles.len()
        ));
    }
    check_len(ranges.len())?;
    if !(params.lambda > 0.0 && params.lambda < std::f64::consts::PI) {
        return Err(invalid!("lambda must be in (0, pi), got {}", params.lambda));
    }
    if !(params.sigma.is_finite() && params.sigma >= 0.0) {
        return Err(invalid!(
            "sigma must be finite and >= 0, got {}",
            params.sigma
        ));
    }
    if let Some(i) = angles.iter().position(|a| !a.is_finite()) {
        return Err(invalid!("angles[{i}] is not finite"));
    }
    limits.check()?;
    let valid: Vec<usize> = (0..ranges.len())
        .filter(|&i| ranges[i].is_finite() && ranges[i] > 0.0)
        .collect();
    let continuous = |i: usize, j: usize| {
        let (ri, rj) = (ranges[i], ranges[j]);
        let (ai, aj) = (angles[i], angles[j]);
        // Angular gap on the circle, so that wrap-around pairs are measured correctly.
        let mut dphi = (aj - ai).abs() % (2.0 * std::f64::consts::PI);
        if dphi > std::f64::consts::PI {
            dphi = 2.0 * std::f64::consts::PI - dphi;
        }
        if dphi >= params.lambda {
            return false;
        }
        let dmax = ri.min(rj) * dphi.sin() / (params.lambda - dphi).sin() + 3.0 * params.sigma;
        let (dx, dy) = (rj * aj.cos() - ri * ai.cos(), rj * aj.sin() - ri * ai.sin());
        (dx * dx + dy * dy).sqrt() <= dmax
    };
    let mut roots = vec![u32::MAX; ranges.len()];
    let mut root = u32::MAX;
    for (w, &i) in valid.iter().enumerate() {
        if w == 0 || !continuous(valid[w - 1], i) {
            root = i as u32;
        }
        roots[i] = root;
    }
    if params.wrap && valid.len() > 1 {
        let (first, last) = (valid[0], valid[valid.len() - 1]);
        let last_root = roots[last];
        if last_root != roots[first] && continuous(last, first) {
            // The last segment is the start of the first one.
            for &i in valid.iter().rev() {
                if roots[i] != last_root {
                    break;
                }
                roots[i] = roots[first];
            }
        }
    }
    Ok(relabel(&roots, limits))
}

/// How many ends (0, 1 or 2) of each cluster `0..=max(labels)` of an ordered scan are free.
///
/// A cluster's ends are its first and last beams around the circle, the largest cyclic gap
/// between its beams being its outside. An end is free when the beam beyond it has no
/// return (non-finite range) or returns more than `margin` (m) farther: the outline really
/// ends there, rather than being hidden by something closer or continuing into another
/// surface. `labels[i] < 0` marks beams in no cluster.
pub fn free_ends(ranges: &[f64], labels: &[i64], margin: f64) -> Result<Vec<i64>> {
    if ranges.len() != labels.len() {
        return Err(invalid!(
            "ranges and labels must have the same length, got {} and {}",
            ranges.len(),
            labels.len()
        ));
    }
    if !(margin.is_finite() && margin > 0.0) {
        return Err(invalid!("margin must be finite and > 0, got {margin}"));
    }
    let b = ranges.len();
    let n_c = cluster_count(labels, b, "beams")?;
    // Beams of each cluster in increasing order, by a counting sort.
    let mut start = vec![0usize; n_c + 1];
    for &l in labels.iter().filter(|&&l| l >= 0) {
        start[l as usize + 1] += 1;
    }
    for c in 0..n_c {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut beams = vec![0usize; start[n_c]];
    for (i, &l) in labels.iter().enumerate().filter(|(_, &l)| l >= 0) {
        beams[fill[l as usize]] = i;
        fill[l as usize] += 1;
    }
    let free = |end: usize, beyond: usize| {
        let r = ranges[beyond];
        !r.is_finite() || r > ranges[end] + margin
    };
    Ok((0..n_c)
        .map(|c| {
            let bs = &beams[start[c]..start[c + 1]];
            let Some(&last) = bs.last() else {
                return 0;
            };
            // Largest cyclic gap: after `hi` comes `lo`, the cluster's outside between them.
            let (mut hi, mut lo, mut gap) = (last, bs[0], bs[0] + b - last);
            for w in bs.windows(2) {
                if w[1] - w[0] > gap {
                    (hi, lo, gap) = (w[0], w[1], w[1] - w[0]);
                }
            }
            i64::from(free(lo, (lo + b - 1) % b)) + i64::from(free(hi, (hi + 1) % b))
        })
        .collect())
}

/// Links along the scan that follow its own point spacing, for [`link_along_scan`].
#[derive(Debug, Clone, Copy)]
pub struct ScanLinks {
    /// Longest run of missing beams (dropouts) bridged between two returns.
    pub max_gap: usize,
    /// Two returns `k` missing beams apart are linked when their distance is at most
    /// `(k + 1) * spacing_ratio` times the point spacing beside them, plus `3 * sigma`.
    pub spacing_ratio: f64,
    /// Range noise standard deviation (m).
    pub sigma: f64,
    /// Whether the last and first beams are neighbours (a full turn).
    pub wrap: bool,
    /// A joined cluster whose parts are all below `min_size` is kept too when it spans more
    /// than this (m, the diagonal of its points' bounding box): a surface longer than any
    /// object, seen so far away or at such grazing incidence that every return is its own
    /// cluster. `f64::INFINITY`: links never make a cluster.
    pub sparse_length: f64,
}

/// Cosine of the largest turn (25 degrees) between consecutive steps of a surface linked by
/// [`link_along_scan`]: range noise turns the steps of a sparse straight wall by a few
/// degrees, while the step from an object's side to the wall behind it turns by far more.
const MIN_TURN_COS: f64 = 0.906;

/// Cosine of the angle between the steps `a -> b` and `b -> c` (1 for a straight line).
fn turn_cos(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]);
    let norm = u[0].hypot(u[1]) * v[0].hypot(v[1]);
    if norm > 0.0 {
        (u[0] * v[0] + u[1] * v[1]) / norm
    } else {
        -1.0
    }
}

/// Joins the clusters `labels` (one per point, -1 none) of the valid returns `points` of an
/// ordered scan (`beams[i]`: the beam of point `i`, increasing, out of `n_beams`) where
/// consecutive returns continue one surface at the scan's own spacing, then keeps the
/// clusters within `limits` that hold a part of at least `limits.min_size` points.
///
/// A fixed clustering distance cuts a surface whose returns lie farther apart than it: far
/// away, at grazing incidence (beams spread as `r * dphi / cos(incidence)`), and across a
/// dropout. Two consecutive returns `k` missing beams apart are linked when their distance
/// is at most `(k + 1) * spacing_ratio * s + 3 sigma`, where `s` is the smaller of the
/// spacings between adjacent beams just before and just after them (one side at a surface's
/// end): the gap is what the surface's own spacing predicts for the beams in between, and
/// the steps through them run straight (turns under 25 degrees). A walker in front of a wall is
/// not linked to it: the jump is far larger than the spacing on either side. A joined cluster
/// of parts all below `min_size` is kept only when it is longer than `links.sparse_length`.
pub fn link_along_scan(
    points: &[[f64; 2]],
    beams: &[usize],
    n_beams: usize,
    labels: &[i64],
    links: ScanLinks,
    limits: SizeLimits,
) -> Result<Vec<i64>> {
    let n = points.len();
    check_scan_order(n, beams, n_beams, labels)?;
    if !(links.spacing_ratio.is_finite() && links.spacing_ratio >= 0.0) {
        return Err(invalid!(
            "spacing_ratio must be finite and >= 0, got {}",
            links.spacing_ratio
        ));
    }
    if !(links.sigma.is_finite() && links.sigma >= 0.0) {
        return Err(invalid!(
            "sigma must be finite and >= 0, got {}",
            links.sigma
        ));
    }
    if links.sparse_length.is_nan() || links.sparse_length < 0.0 {
        return Err(invalid!(
            "sparse_length must be >= 0, got {}",
            links.sparse_length
        ));
    }
    limits.check()?;
    let n_c = cluster_count(labels, n, "points")?;
    let mut sets = UnionFind::new(n_c);
    let pairs = if links.wrap && n > 2 {
        n
    } else {
        n.saturating_sub(1)
    };
    // Beams missing between point i and the next one around the scan.
    let missing = |i: usize| {
        let j = (i + 1) % n;
        (beams[j] + n_beams - beams[i] - 1) % n_beams
    };
    let dist = |i: usize, j: usize| {
        let (a, b) = (points[i], points[j]);
        (a[0] - b[0]).hypot(a[1] - b[1])
    };
    for i in 0..pairs {
        let j = (i + 1) % n;
        let (li, lj) = (labels[i], labels[j]);
        let k = missing(i);
        if li < 0 || lj < 0 || li == lj || k > links.max_gap {
            continue;
        }
        // Spacing between adjacent beams just before i and just after j.
        let before = (i > 0 || links.wrap) && n > 2 && missing((i + n - 1) % n) == 0;
        let after = (j + 1 < n || links.wrap) && n > 2 && missing(j) == 0;
        let (h, m) = ((i + n - 1) % n, (j + 1) % n);
        // The spacing and the direction beside the pair, on each side that has a return on
        // the adjacent beam (a surface's last return has one side only).
        let s = match (before, after) {
            (true, true) => dist(h, i).min(dist(j, m)),
            (true, false) => dist(h, i),
            (false, true) => dist(j, m),
            (false, false) => continue,
        };
        let straight = (!before || turn_cos(points[h], points[i], points[j]) >= MIN_TURN_COS)
            && (!after || turn_cos(points[i], points[j], points[m]) >= MIN_TURN_COS);
        if straight && dist(i, j) <= (k + 1) as f64 * links.spacing_ratio * s + 3.0 * links.sigma {
            sets.union(li as u32, lj as u32);
        }
    }
    // Links extend clusters: a joined cluster is kept when one of its parts reaches
    // min_size alone (the far face of a box, a few sparse returns around a corner, stays
    // out, as without links), or when it is longer than `sparse_length` (a far wall at
    // grazing incidence, every return its own part, which no object is).
    let mut size = vec![0usize; n_c];
    for &l in labels.iter().filter(|&&l| l >= 0) {
        size[l as usize] += 1;
    }
    let mut anchored = vec![false; n_c];
    let mut joined = vec![0usize; n_c];
    for (c, &part) in size.iter().enumerate() {
        let r = sets.find(c as u32) as usize;
        anchored[r] |= part >= limits.min_size;
        joined[r] += part;
    }
    if links.sparse_length.is_finite() {
        // Bounding boxes (lower and upper corners) of the joined clusters no part anchors.
        let mut lo = vec![[f64::INFINITY; 2]; n_c];
        let mut hi = vec![[f64::NEG_INFINITY; 2]; n_c];
        for (p, &l) in points.iter().zip(labels).filter(|(_, &l)| l >= 0) {
            let r = sets.find(l as u32) as usize;
            if !anchored[r] && joined[r] >= limits.min_size {
                lo[r] = [lo[r][0].min(p[0]), lo[r][1].min(p[1])];
                hi[r] = [hi[r][0].max(p[0]), hi[r][1].max(p[1])];
            }
        }
        for (r, (a, b)) in lo.iter().zip(&hi).enumerate() {
            // Untouched boxes (anchored, too few points, not a root) stay inverted.
            anchored[r] |= a[0] <= b[0] && (b[0] - a[0]).hypot(b[1] - a[1]) > links.sparse_length;
        }
    }
    let roots: Vec<u32> = labels
        .iter()
        .map(|&l| {
            if l < 0 {
                return u32::MAX;
            }
            let r = sets.find(l as u32);
            if anchored[r as usize] {
                r
            } else {
                u32::MAX
            }
        })
        .collect();
    Ok(relabel(&roots, limits))
}

/// Settings of [`split_occluders`].
#[derive(Debug, Clone, Copy)]
pub struct OccluderSplit {
    /// Range difference (m) between consecutive returns that counts as a depth jump.
    pub margin: f64,
    /// A depth jump frees a stretch's end only when the return beyond lies farther than
    /// this (m) from the end, the clustering distance: the stretch then joins the rest of
    /// its cluster through a link elsewhere, not along the scan. An object's own limb,
    /// seen at grazing incidence, steps away in range by less.
    pub min_step: f64,
    /// Longest run of missing beams (dropouts) inside one stretch of returns.
    pub max_gap: usize,
    /// Whether the last and first beams are neighbours (a full turn).
    pub wrap: bool,
}

/// Gives its own label to each stretch of a cluster seen in front of the rest of it: a run
/// of consecutive returns of one cluster (`labels`, one per valid return `points[i]`, -1
/// none; `beams[i]` its beam, increasing, out of `n_beams`; `ranges[i]` its range) whose
/// next return beyond each end is absent, or farther in range by more than `split.margin`
/// (m) and in the plane by more than `split.min_step`.
///
/// A walker standing 0.1 m in front of a wall is within the clustering distance of the
/// wall's returns beside it, so one Euclidean link puts both in one cluster; in scan order,
/// though, the walker's returns are a stretch cut off by a depth jump at both ends, the wall
/// behind it continuing on either side. A run stops at a depth jump (`|dr| > margin`) or
/// more than `max_gap` missing beams; a wall piece between closer occluders, or one that
/// meets another surface at a corner, keeps its label. With `wrap`, the last and first
/// returns are consecutive. Labels of cut stretches follow the existing ones, so the result
/// has at most one label per point, as [`link_along_scan`] expects.
pub fn split_occluders(
    points: &[[f64; 2]],
    beams: &[usize],
    n_beams: usize,
    ranges: &[f64],
    labels: &[i64],
    split: OccluderSplit,
) -> Result<Vec<i64>> {
    let OccluderSplit {
        margin,
        min_step,
        max_gap,
        wrap,
    } = split;
    let n = points.len();
    if beams.len() != n || labels.len() != n || ranges.len() != n {
        return Err(invalid!(
            "points, beams, ranges and labels must have the same length, got {n}, {}, {} and {}",
            beams.len(),
            ranges.len(),
            labels.len()
        ));
    }
    if beams.windows(2).any(|w| w[1] <= w[0]) || beams.last().is_some_and(|&b| b >= n_beams) {
        return Err(invalid!("beams must increase and be < n_beams ({n_beams})"));
    }
    if !(margin.is_finite() && margin > 0.0) {
        return Err(invalid!("margin must be finite and > 0, got {margin}"));
    }
    if !(min_step.is_finite() && min_step >= 0.0) {
        return Err(invalid!("min_step must be finite and >= 0, got {min_step}"));
    }
    let mut out = labels.to_vec();
    if n < 3 {
        return Ok(out);
    }
    let n_c = cluster_count(labels, n, "returns")?;
    let mut size = vec![0usize; n_c];
    for &l in labels.iter().filter(|&&l| l >= 0) {
        size[l as usize] += 1;
    }
    // Beams missing between point i and the next one around the scan.
    let next = |i: usize| (i + 1) % n;
    let missing = |i: usize| (beams[next(i)] + n_beams - beams[i] - 1) % n_beams;
    // Whether point i and the next one are consecutive returns at about one range.
    let near = |i: usize| {
        (wrap || i + 1 < n)
            && missing(i) <= max_gap
            && (ranges[next(i)] - ranges[i]).abs() <= margin
    };
    // Whether the stretch ending at `end` is free beyond it, toward `beyond` (the next point
    // on that side, `gap` = the beams missing between them): no return there, or farther.
    let farther = |end: usize, beyond: usize, gap: usize| {
        let (a, b) = (points[end], points[beyond]);
        gap > max_gap
            || ranges[beyond] > ranges[end] + margin && (a[0] - b[0]).hypot(a[1] - b[1]) > min_step
    };
    let continues = |i: usize| near(i) && labels[i] >= 0 && labels[i] == labels[next(i)];
    // Start the walk after a break, so that no run is cut in two by the walk's start.
    let Some(start) = (0..n).find(|&i| !continues(i)).map(next) else {
        return Ok(out); // one cluster around the whole scan
    };
    let mut fresh = n_c as i64;
    let mut i = start;
    let mut walked = 0;
    while walked < n {
        // The run from i to its last point e.
        let mut e = i;
        let mut len = 1;
        while continues(e) && len < n {
            e = next(e);
            len += 1;
        }
        let l = labels[i];
        // At the edges of a scan that is not a full turn, what lies beyond is unknown.
        let prev = (i + n - 1) % n;
        let first_end_free = (i > 0 || wrap) && farther(i, prev, missing(prev));
        let last_end_free = (e + 1 < n || wrap) && farther(e, next(e), missing(e));
        if l >= 0 && len < size[l as usize] && first_end_free && last_end_free {
            let mut k = i;
            for _ in 0..len {
                out[k] = fresh;
                k = next(k);
            }
            fresh += 1;
        }
        walked += len;
        i = next(e);
    }
    Ok(out)
}

/// Checks that `n` returns have one beam and one label each, their beams increasing and
/// below `n_beams` (returns in scan order).
pub(super) fn check_scan_order(
    n: usize,
    beams: &[usize],
    n_beams: usize,
    labels: &[i64],
) -> Result<()> {
    if beams.len() != n || labels.len() != n {
        return Err(invalid!(
            "points, beams and labels must have the same length, got {n}, {} and {}",
            beams.len(),
            labels.len()
        ));
    }
    if beams.windows(2).any(|w| w[1] <= w[0]) || beams.last().is_some_and(|&b| b >= n_beams) {
        return Err(invalid!("beams must increase and be < n_beams ({n_beams})"));
    }
    Ok(())
}

/// The number of clusters `labels` name (its largest label + 1; `< 0`: no cluster), which
/// must not exceed the `n` items (`what`) they label.
pub(super) fn cluster_count(labels: &[i64], n: usize, what: &str) -> Result<usize> {
    let n_c = labels
        .iter()
        .copied()
        .max()
        .map_or(0, |m| (m + 1).max(0) as usize);
    if n_c > n {
        return Err(invalid!("labels must be < the number of {what}"));
    }
    Ok(n_c)
}
