//! Shape fitting of clusters, all clusters of a frame in one call: total-least-squares lines,
//! search-based L-shape rectangles (Zhang et al. 2017, closeness criterion, refined by a
//! joint fit of two orthogonal lines) and circles (Kasa's algebraic fit refined by
//! Gauss-Newton on the geometric distance, with the centre beyond the visible arc).
//!
//! Every fit knows the sensor origin in the points' frame: a LIDAR sees the faces of a box
//! that face it and at most half of a circle.

use crate::detection::{Detection, Kind};
use crate::{invalid, Result};
use nalgebra::{Matrix3, Vector3};

/// Settings of the fitted classifier, the same for every frame (`lidar2d.ClassifierConfig`
/// carries them across the binding whole).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassifierConfig {
    /// Range noise standard deviation of the sensor (m); sets [`Self::residual_tolerance`].
    pub range_noise: f64,
    /// Largest box side (m) expected; longer clusters are not fitted as rectangles.
    pub max_box_side: f64,
    /// Largest circle radius (m) expected; larger clusters are not fitted as circles.
    pub max_radius: f64,
    /// Smallest box side (m) expected; shorter straight or L-shaped pieces are circles seen
    /// by few beams, or bits of wall.
    pub min_box_side: f64,
    /// How a box's two sides are reported.
    pub boxes: BoxModel,
    /// Largest distance (m) from a face's last return to where the next beam meets the
    /// face's line for that face's end to count as measured ([`BoxModel::Auto`]).
    pub measured_end_gap: f64,
}

/// How the fitted classifier reports a box's sides (`lidar2d.ClassifierConfig.square`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxModel {
    /// Boxes are squares (the paper's obstacles): both sides are the longer one seen, so a
    /// face cut short by occlusion or by sparse grazing returns does not shrink the box.
    Square,
    /// Rectangles: a two-face view reports both measured sides; a one-face view is taken
    /// as square (its hidden side is unknown).
    Rectangle,
    /// The measured length and width when two faces are seen, each to a measured end (see
    /// [`ClassifierConfig::measured_end_gap`]); otherwise the square of the longer side
    /// seen, as a one-face view (`faces = 1`, so the view is partial).
    Auto,
}

/// What range noise does not explain in a fit's RMS residual (m): the polygonal sampling of
/// a curved outline by beams and the fits' own bias on clusters of a few points.
pub const RESIDUAL_FLOOR: f64 = 0.005;

/// Box sides are accepted up to this factor over `max_box_side`: the end-point correction
/// and range noise lengthen the measured faces of the largest expected box by a few percent.
pub const BOX_SIDE_SLACK: f64 = 1.15;

impl ClassifierConfig {
    /// Largest RMS residual (m) of a fit that explains its cluster: two noise standard
    /// deviations (an RMS over few points scatters around the noise level) plus
    /// [`RESIDUAL_FLOOR`].
    pub fn residual_tolerance(&self) -> f64 {
        2.0 * self.range_noise + RESIDUAL_FLOOR
    }

    /// Checks that every setting is finite and in range.
    pub fn check(&self) -> Result<()> {
        if !(self.range_noise.is_finite() && self.range_noise >= 0.0) {
            return Err(invalid!(
                "range_noise must be finite and >= 0, got {}",
                self.range_noise
            ));
        }
        for (name, v) in [
            ("max_box_side", self.max_box_side),
            ("max_radius", self.max_radius),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid!("{name} must be finite and > 0, got {v}"));
            }
        }
        for (name, v) in [
            ("min_box_side", self.min_box_side),
            ("measured_end_gap", self.measured_end_gap),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid!("{name} must be finite and >= 0, got {v}"));
            }
        }
        Ok(())
    }
}

/// Where a frame's clusters were seen from, in the frame of their points.
#[derive(Debug, Clone, Copy)]
pub struct View {
    /// Sensor origin (m).
    pub origin: [f64; 2],
    /// Angular step between beams (rad); 0 disables the end-point correction (see
    /// [`fit_shapes`]).
    pub beam_step: f64,
}

/// Results of one cluster; fits that were not attempted or failed have `rms = inf`.
#[derive(Debug, Clone, Copy)]
pub struct ShapeFit {
    /// Points in the cluster.
    pub n: usize,
    /// Mean of the points.
    pub mean: [f64; 2],
    /// Midpoint of the fitted segment.
    pub line_center: [f64; 2],
    /// Direction of the segment (rad, in [-pi/2, pi/2)).
    pub line_angle: f64,
    /// Extent of the points along the line, end points corrected.
    pub line_length: f64,
    /// RMS perpendicular distance of the points to the line.
    pub line_rms: f64,
    /// Rectangle centre.
    pub rect_center: [f64; 2],
    /// Side along `rect_angle` and the side across it.
    pub rect_size: [f64; 2],
    /// Direction of the first side (rad, in [0, pi/2)).
    pub rect_angle: f64,
    /// RMS distance of the points to their face.
    pub rect_rms: f64,
    /// Faces seen (1 or 2); with one, the box is assumed square. With [`BoxModel::Auto`],
    /// a two-face view whose sides were not both measured to their ends counts as one.
    pub rect_faces: usize,
    /// Circle centre.
    pub circle_center: [f64; 2],
    /// Circle radius.
    pub circle_radius: f64,
    /// RMS geometric residual of the circle.
    pub circle_rms: f64,
}

pub(crate) fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

pub(crate) fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

pub(crate) fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

pub(crate) fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

fn mean(pts: &[[f64; 2]]) -> [f64; 2] {
    let n = pts.len() as f64;
    let s = pts
        .iter()
        .fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
    [s[0] / n, s[1] / n]
}

/// Scatter matrix `(sxx, sxy, syy)` about `m`.
fn scatter<'a>(pts: impl Iterator<Item = &'a [f64; 2]>, m: [f64; 2]) -> [f64; 3] {
    pts.fold([0.0; 3], |s, p| {
        let d = sub(*p, m);
        [s[0] + d[0] * d[0], s[1] + d[0] * d[1], s[2] + d[1] * d[1]]
    })
}

/// Angle of the eigenvector of the smallest eigenvalue of the symmetric 2x2 `(a, b, c)`:
/// the normal of the best line through a scatter.
fn min_eig_angle(s: [f64; 3]) -> f64 {
    // The major axis has angle 0.5 atan2(2b, a - c); the minor axis is perpendicular to it.
    0.5 * (2.0 * s[1]).atan2(s[0] - s[2]) + std::f64::consts::FRAC_PI_2
}

/// How far along the face from its last return `end`, in direction `u` (unit, along the
/// face, outwards), the ray turned by `turn` (rad) beyond `end` meets the face's line;
/// infinite when it does not (it runs parallel or away).
fn reach(origin: [f64; 2], end: [f64; 2], u: [f64; 2], turn: f64) -> f64 {
    let r = sub(end, origin);
    if norm(r) == 0.0 {
        return 0.0;
    }
    // Rotate the ray towards `u`, then intersect with the line end + s u.
    let sign = if cross(r, u) >= 0.0 { 1.0 } else { -1.0 };
    let (c, s) = (turn.cos(), (turn * sign).sin());
    let d = [c * r[0] - s * r[1], s * r[0] + c * r[1]];
    let den = cross(d, u);
    if den.abs() < 1e-12 {
        return f64::INFINITY;
    }
    // origin + t d = end + s u; crossing with d eliminates t.
    let along = cross(sub(origin, end), d) / -den;
    if along >= 0.0 {
        along
    } else {
        f64::INFINITY
    }
}

/// How far the true end of a face probably lies beyond its last return `end` in direction
/// `u` (unit, along the face, outwards): the face is hit up to a beam `step` further, so the
/// expected end is the face's intersection with the ray half a step beyond `end`.
fn end_extension(origin: [f64; 2], end: [f64; 2], u: [f64; 2], step: f64) -> f64 {
    if step <= 0.0 {
        return 0.0;
    }
    // A face at grazing incidence would extrapolate far: at most the spacing of beams that
    // meet a face at ~6 degrees (10 times the head-on spacing).
    let range = norm(sub(end, origin));
    reach(origin, end, u, 0.5 * step).min(10.0 * range * step)
}

/// The length of face along which its true end may lie beyond its last return `end` (see
/// [`end_extension`]): up to where the next beam meets the face's line. 0 when the beam
/// step is unknown.
fn end_gap(origin: [f64; 2], end: [f64; 2], u: [f64; 2], step: f64) -> f64 {
    if step <= 0.0 {
        return 0.0;
    }
    reach(origin, end, u, step)
}

fn fit_line(pts: &[[f64; 2]], m: [f64; 2], view: &View) -> ([f64; 2], f64, f64, f64) {
    let s = scatter(pts.iter(), m);
    let normal = min_eig_angle(s);
    let dir_angle = normal + std::f64::consts::FRAC_PI_2;
    let u = [dir_angle.cos(), dir_angle.sin()];
    let nv = [normal.cos(), normal.sin()];
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut ilo, mut ihi) = (0, 0);
    let mut ss = 0.0;
    for (i, q) in pts.iter().enumerate() {
        let d = sub(*q, m);
        let t = dot(d, u);
        if t < lo {
            lo = t;
            ilo = i;
        }
        if t > hi {
            hi = t;
            ihi = i;
        }
        ss += dot(d, nv).powi(2);
    }
    let lo = lo - end_extension(view.origin, pts[ilo], [-u[0], -u[1]], view.beam_step);
    let hi = hi + end_extension(view.origin, pts[ihi], u, view.beam_step);
    let mid = 0.5 * (lo + hi);
    let center = [m[0] + mid * u[0], m[1] + mid * u[1]];
    let mut angle = dir_angle;
    while angle >= std::f64::consts::FRAC_PI_2 {
        angle -= std::f64::consts::PI;
    }
    while angle < -std::f64::consts::FRAC_PI_2 {
        angle += std::f64::consts::PI;
    }
    (center, angle, hi - lo, (ss / pts.len() as f64).sqrt())
}

/// Closeness criterion of Zhang et al. (2017) for the rectangle axes at angle `theta`;
/// `buf` is scratch space. The projections are computed once, the reciprocals in a loop of
/// their own (which vectorises) and summed in point order.
fn closeness(pts: &[[f64; 2]], theta: f64, buf: &mut Vec<f64>) -> f64 {
    let (c, s) = (theta.cos(), theta.sin());
    let (mut lo1, mut hi1, mut lo2, mut hi2) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    buf.clear();
    // Points are finite, so plain comparisons equal f64::min/max here.
    for q in pts {
        let a = c * q[0] + s * q[1];
        let b = -s * q[0] + c * q[1];
        lo1 = if a < lo1 { a } else { lo1 };
        hi1 = if a > hi1 { a } else { hi1 };
        lo2 = if b < lo2 { b } else { lo2 };
        hi2 = if b > hi2 { b } else { hi2 };
        buf.push(a);
        buf.push(b);
    }
    // Zhang et al.'s d0 (m): a point on a boundary scores 1 / d0, not infinity, so noise at
    // the centimetre scale does not dominate the criterion.
    const D0: f64 = 0.01;
    for ab in buf.chunks_exact_mut(2) {
        let (a, b) = (ab[0], ab[1]);
        let d1 = (hi1 - a).min(a - lo1);
        let d2 = (hi2 - b).min(b - lo2);
        ab[0] = 1.0 / d1.min(d2).max(D0);
    }
    buf.chunks_exact(2).map(|ab| ab[0]).sum()
}

struct Rect {
    center: [f64; 2],
    size: [f64; 2],
    angle: f64,
    rms: f64,
    faces: usize,
}

/// The face a point belongs to at axes `theta`, given which boundaries face the sensor:
/// returns per point `true` for face A (the face across the first axis).
fn assign_faces(
    pts: &[[f64; 2]],
    theta: f64,
    origin: [f64; 2],
    out: &mut Vec<bool>,
) -> Option<([f64; 2], [f64; 2])> {
    let (e1, e2) = ([theta.cos(), theta.sin()], [-theta.sin(), theta.cos()]);
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for q in pts {
        let c = [dot(*q, e1), dot(*q, e2)];
        for a in 0..2 {
            lo[a] = lo[a].min(c[a]);
            hi[a] = hi[a].max(c[a]);
        }
    }
    let o = [dot(origin, e1), dot(origin, e2)];
    // Boundary on the sensor side per axis, NaN when the sensor is within the extent (that
    // face cannot be seen).
    let bound = |a: usize| {
        if o[a] <= lo[a] {
            lo[a]
        } else if o[a] >= hi[a] {
            hi[a]
        } else {
            f64::NAN
        }
    };
    let b = [bound(0), bound(1)];
    if b[0].is_nan() && b[1].is_nan() {
        return None;
    }
    out.clear();
    for q in pts {
        let c = [dot(*q, e1), dot(*q, e2)];
        let da = if b[0].is_nan() {
            f64::INFINITY
        } else {
            (c[0] - b[0]).abs()
        };
        let db = if b[1].is_nan() {
            f64::INFINITY
        } else {
            (c[1] - b[1]).abs()
        };
        out.push(da < db);
    }
    Some((lo, hi))
}

/// The direction (rad, in `[0, pi/2)`) of the first axis of the rectangle that best explains
/// `local` (points relative to their mean; `origin` the sensor, in the same coordinates):
/// a coarse search of the closeness criterion, refined by refitting two orthogonal lines to
/// the faces the points are assigned to. `None` when no face can face the sensor.
fn rect_angle(local: &[[f64; 2]], origin: [f64; 2], face_a: &mut Vec<bool>) -> Option<f64> {
    use std::f64::consts::FRAC_PI_2;
    // Coarse search of the closeness criterion over [0, pi/2) in 3-degree steps; the
    // refinement below removes the step's error.
    const STEPS: usize = 30;
    // Face assignments settle after one or two refits; a third costs little.
    const REFITS: usize = 3;
    let mut buf = Vec::with_capacity(2 * local.len());
    let mut theta = (0..STEPS)
        .map(|i| i as f64 * FRAC_PI_2 / STEPS as f64)
        .map(|t| (closeness(local, t, &mut buf), t))
        .fold(
            (f64::NEG_INFINITY, 0.0),
            |a, b| if b.0 > a.0 { b } else { a },
        )
        .1;
    // Refine: the best pair of orthogonal lines through the current face assignment.
    for _ in 0..REFITS {
        assign_faces(local, theta, origin, face_a)?;
        let pa: Vec<[f64; 2]> = (0..local.len())
            .filter(|&i| face_a[i])
            .map(|i| local[i])
            .collect();
        let pb: Vec<[f64; 2]> = (0..local.len())
            .filter(|&i| !face_a[i])
            .map(|i| local[i])
            .collect();
        let mut s = [0.0; 3];
        if pa.len() >= 2 {
            // Face A has normal e1: its scatter enters as is.
            let sa = scatter(pa.iter(), mean(&pa));
            s = [s[0] + sa[0], s[1] + sa[1], s[2] + sa[2]];
        }
        if pb.len() >= 2 {
            // Face B has normal e2 = R e1: rotate its scatter by 90 degrees.
            let sb = scatter(pb.iter(), mean(&pb));
            s = [s[0] + sb[2], s[1] - sb[1], s[2] + sb[0]];
        }
        if s == [0.0; 3] {
            break;
        }
        // e1, the normal of face A, is the direction of least combined scatter.
        theta = min_eig_angle(s).rem_euclid(FRAC_PI_2);
    }
    Some(theta)
}

/// The L-shape rectangle of a cluster with mean `m`: axes from [`rect_angle`], face offsets
/// as the means of their points, sides from the far ends of the faces.
fn fit_rect(pts: &[[f64; 2]], m: [f64; 2], view: &View, config: &ClassifierConfig) -> Option<Rect> {
    let local: Vec<[f64; 2]> = pts.iter().map(|q| sub(*q, m)).collect();
    let origin = sub(view.origin, m);
    let mut face_a = Vec::with_capacity(pts.len());
    let theta = rect_angle(&local, origin, &mut face_a)?;
    let (lo, hi) = assign_faces(&local, theta, origin, &mut face_a)?;
    let (e1, e2) = ([theta.cos(), theta.sin()], [-theta.sin(), theta.cos()]);
    let o = [dot(origin, e1), dot(origin, e2)];
    let c: Vec<[f64; 2]> = local.iter().map(|q| [dot(*q, e1), dot(*q, e2)]).collect();
    let na = face_a.iter().filter(|&&a| a).count();
    let nb = c.len() - na;
    // Face offsets as means (unbiased by the range noise, unlike min/max).
    let off = |face: bool, axis: usize| {
        let v: Vec<f64> = (0..c.len())
            .filter(|&i| face_a[i] == face)
            .map(|i| c[i][axis])
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    let mut ss = 0.0;
    let (ma, mb) = (off(true, 0), off(false, 1));
    for (i, q) in c.iter().enumerate() {
        ss += if face_a[i] {
            (q[0] - ma).powi(2)
        } else {
            (q[1] - mb).powi(2)
        };
    }
    let rms = (ss / c.len() as f64).sqrt();
    // Interior direction along each axis: away from the sensor.
    let into = |a: usize| {
        if o[a] <= lo[a] {
            1.0
        } else if o[a] >= hi[a] {
            -1.0
        } else {
            0.0
        }
    };
    let (s1, s2) = (into(0), into(1));
    // Far ends of each face, measured from the other face, with the end-point correction.
    let far_end = |face: bool, axis: usize, dir: f64| -> Option<(f64, [f64; 2])> {
        (0..c.len())
            .filter(|&i| face_a[i] == face)
            .map(|i| (c[i][axis] * dir, local[i]))
            .fold(None, |acc: Option<(f64, [f64; 2])>, x| match acc {
                Some(a) if a.0 >= x.0 => Some(a),
                _ => Some(x),
            })
    };
    let dir_vec = |axis: usize, dir: f64| {
        let e = if axis == 0 { e1 } else { e2 };
        [e[0] * dir, e[1] * dir]
    };
    let step = view.beam_step;
    let two_faces = na >= 2 && nb >= 2 && s1 != 0.0 && s2 != 0.0;
    let (size, corner_c, faces) = if two_faces {
        // Face B runs along e1 from the corner (at ma) into +s1; face A along e2 from mb.
        let (fb, pb) = far_end(false, 0, s1)?;
        let (fa, pa) = far_end(true, 1, s2)?;
        let w1 = fb * s1 - ma;
        let w2 = fa * s2 - mb;
        let (u1, u2) = (dir_vec(0, s1), dir_vec(1, s2));
        let mut w1 = w1.abs() + end_extension(origin, pb, u1, step);
        let mut w2 = w2.abs() + end_extension(origin, pa, u2, step);
        // A face whose next beam would meet its line far beyond the last return (grazing
        // incidence, or a spurious second face of a few returns at a corner) may end
        // anywhere up to there: its side is not measured. Nor is a side shorter than any
        // box expected: a few noisy returns round the corner of a face seen head-on.
        let measured = end_gap(origin, pb, u1, step) <= config.measured_end_gap
            && end_gap(origin, pa, u2, step) <= config.measured_end_gap
            && w1.min(w2) >= config.min_box_side;
        let square = match config.boxes {
            BoxModel::Square => true,
            BoxModel::Rectangle => false,
            BoxModel::Auto => !measured,
        };
        if square {
            w1 = w1.max(w2);
            w2 = w1;
        }
        let faces = if config.boxes == BoxModel::Auto && !measured {
            1
        } else {
            2
        };
        ([w1, w2], [ma + s1 * w1 / 2.0, mb + s2 * w2 / 2.0], faces)
    } else {
        // One face: the one whose points dominate; the box is taken as square.
        let (axis_along, off_face, into_sign) = if nb >= na && s2 != 0.0 {
            (0, mb, s2)
        } else if s1 != 0.0 {
            (1, ma, s1)
        } else {
            (0, mb, s2)
        };
        if into_sign == 0.0 {
            return None;
        }
        let (mut l, mut h) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut pl, mut ph) = ([0.0; 2], [0.0; 2]);
        for (i, q) in c.iter().enumerate() {
            if q[axis_along] < l {
                l = q[axis_along];
                pl = local[i];
            }
            if q[axis_along] > h {
                h = q[axis_along];
                ph = local[i];
            }
        }
        l -= end_extension(origin, pl, dir_vec(axis_along, -1.0), step);
        h += end_extension(origin, ph, dir_vec(axis_along, 1.0), step);
        let w = h - l;
        let mut cc = [0.0; 2];
        cc[axis_along] = 0.5 * (l + h);
        cc[1 - axis_along] = off_face + into_sign * w / 2.0;
        ([w, w], cc, 1)
    };
    let center = [
        m[0] + corner_c[0] * e1[0] + corner_c[1] * e2[0],
        m[1] + corner_c[0] * e1[1] + corner_c[1] * e2[1],
    ];
    Some(Rect {
        center,
        size,
        angle: theta,
        rms,
        faces,
    })
}

/// Gauss-Newton on the geometric circle residuals from `(a, b, r)`; `None` if singular.
fn circle_gauss_newton(pts: &[[f64; 2]], mut x: Vector3<f64>) -> Option<(Vector3<f64>, f64)> {
    // Gauss-Newton converges in a few steps from Kasa's start; the cap bounds a bad start.
    const MAX_ITERATIONS: usize = 20;
    for _ in 0..MAX_ITERATIONS {
        // J^T J (upper triangle; J^T J is symmetric) and J^T r, each entry summed in point
        // order, with the Jacobian row (-dx / d, -dy / d, -1).
        let (mut a00, mut a01, mut a02, mut a11, mut a12, mut a22) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let (mut b0, mut b1, mut b2) = (0.0, 0.0, 0.0);
        let (cx, cy, cr) = (x[0], x[1], x[2]);
        for q in pts {
            let (dx, dy) = (q[0] - cx, q[1] - cy);
            let d = dx.hypot(dy);
            if d == 0.0 {
                return None;
            }
            let (j0, j1, j2) = (-dx / d, -dy / d, -1.0f64);
            let r = d - cr;
            a00 += j0 * j0;
            a01 += j0 * j1;
            a02 += j0 * j2;
            a11 += j1 * j1;
            a12 += j1 * j2;
            a22 += j2 * j2;
            b0 += j0 * r;
            b1 += j1 * r;
            b2 += j2 * r;
        }
        let jtj = Matrix3::new(a00, a01, a02, a01, a11, a12, a02, a12, a22);
        let jtr = Vector3::new(b0, b1, b2);
        let step = jtj.lu().solve(&(-jtr))?;
        x += step;
        if step.norm() < 1e-12 {
            break;
        }
    }
    let ss: f64 = pts
        .iter()
        .map(|q| ((q[0] - x[0]).hypot(q[1] - x[1]) - x[2]).powi(2))
        .sum();
    Some((x, (ss / pts.len() as f64).sqrt()))
}

fn fit_circle(
    pts: &[[f64; 2]],
    m: [f64; 2],
    view: &View,
    max_radius: f64,
) -> Option<([f64; 2], f64, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let local: Vec<[f64; 2]> = pts.iter().map(|q| sub(*q, m)).collect();
    // Kasa: x^2 + y^2 + D x + E y + F = 0 in least squares, in centred coordinates.
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for q in &local {
        let row = Vector3::new(q[0], q[1], 1.0);
        a += row * row.transpose();
        b -= row * (q[0] * q[0] + q[1] * q[1]);
    }
    let toward = sub(m, view.origin);
    let dist = norm(toward);
    let away = if dist > 0.0 {
        [toward[0] / dist, toward[1] / dist]
    } else {
        [1.0, 0.0]
    };
    let mut starts = Vec::with_capacity(2);
    if let Some(s) = a.lu().solve(&b) {
        let (cx, cy) = (-s[0] / 2.0, -s[1] / 2.0);
        let r2 = cx * cx + cy * cy - s[2];
        if r2 > 0.0 {
            starts.push(Vector3::new(cx, cy, r2.sqrt()));
        }
    }
    // The arc is the near side of the circle: also start from a centre behind the points.
    let spread = local.iter().map(|q| norm(*q)).fold(0.0, f64::max).max(1e-3);
    starts.push(Vector3::new(away[0] * spread, away[1] * spread, spread));
    let mut best: Option<([f64; 2], f64, f64)> = None;
    for s in starts {
        let Some((x, rms)) = circle_gauss_newton(&local, s) else {
            continue;
        };
        let r = x[2].abs();
        // The centre must lie beyond the visible arc, as seen from the sensor.
        if dot([x[0], x[1]], away) <= 0.0 || r > max_radius || !rms.is_finite() {
            continue;
        }
        if best.is_none_or(|b| rms < b.2) {
            best = Some(([m[0] + x[0], m[1] + x[1]], r, rms));
        }
    }
    best
}

/// Fits a line, a rectangle and a circle to every cluster of `labels` (`0..n_clusters`,
/// negative labels ignored), keeping each cluster's points in their given order. Lengths
/// and box sides include an end-point correction when `view.beam_step > 0`: a face is seen
/// up to its last return and unseen from the next beam on, so its expected end is half a
/// beam step beyond the last return.
pub fn fit_shapes(
    points: &[[f64; 2]],
    labels: &[i64],
    view: View,
    config: &ClassifierConfig,
) -> Result<Vec<ShapeFit>> {
    if points.len() != labels.len() {
        return Err(invalid!(
            "points and labels must have the same length, got {} and {}",
            points.len(),
            labels.len()
        ));
    }
    if !(view.origin[0].is_finite() && view.origin[1].is_finite()) {
        return Err(invalid!("sensor origin must be finite"));
    }
    if !(view.beam_step.is_finite() && view.beam_step >= 0.0) {
        return Err(invalid!(
            "beam_step must be finite and >= 0, got {}",
            view.beam_step
        ));
    }
    config.check()?;
    Ok(members(points, labels)?
        .iter()
        .map(|pts| fit_cluster(pts, &view, config))
        .collect())
}

/// The points of each cluster `0..=max(labels)`, in their given order.
pub fn members(points: &[[f64; 2]], labels: &[i64]) -> Result<Vec<Vec<[f64; 2]>>> {
    let n_clusters = labels.iter().copied().max().map_or(0, |m| (m + 1).max(0)) as usize;
    if n_clusters > points.len() {
        return Err(invalid!("labels must be < the number of points"));
    }
    let mut members: Vec<Vec<[f64; 2]>> = vec![Vec::new(); n_clusters];
    for (i, (&l, p)) in labels.iter().zip(points).enumerate() {
        if l >= 0 {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(invalid!("points[{i}] is not finite but has label {l}"));
            }
            members[l as usize].push(*p);
        }
    }
    Ok(members)
}

/// The three fits of one cluster. A rectangle is attempted only when the cluster is no
/// longer than the diagonal of the largest box, a circle when it is no longer than the
/// diameter of the largest circle.
fn fit_cluster(pts: &[[f64; 2]], view: &View, config: &ClassifierConfig) -> ShapeFit {
    let none = [f64::NAN, f64::NAN];
    let mut fit = ShapeFit {
        n: pts.len(),
        mean: none,
        line_center: none,
        line_angle: f64::NAN,
        line_length: 0.0,
        line_rms: f64::INFINITY,
        rect_center: none,
        rect_size: [f64::NAN; 2],
        rect_angle: f64::NAN,
        rect_rms: f64::INFINITY,
        rect_faces: 0,
        circle_center: none,
        circle_radius: f64::NAN,
        circle_rms: f64::INFINITY,
    };
    if pts.is_empty() {
        return fit;
    }
    let m = mean(pts);
    fit.mean = m;
    let (lc, la, ll, lr) = fit_line(pts, m, view);
    (
        fit.line_center,
        fit.line_angle,
        fit.line_length,
        fit.line_rms,
    ) = (lc, la, ll, lr);
    if pts.len() >= 3 && ll <= config.max_box_side * std::f64::consts::SQRT_2 {
        if let Some(r) = fit_rect(pts, m, view, config) {
            fit.rect_center = r.center;
            fit.rect_size = r.size;
            fit.rect_angle = r.angle;
            fit.rect_rms = r.rms;
            fit.rect_faces = r.faces;
        }
    }
    if ll <= 2.0 * config.max_radius {
        if let Some((c, r, rms)) = fit_circle(pts, m, view, config.max_radius) {
            fit.circle_center = c;
            fit.circle_radius = r;
            fit.circle_rms = rms;
        }
    }
    fit
}

/// The class chosen for a cluster by [`decide`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Choice {
    /// No points.
    Empty = 0,
    /// A wall: the line fit.
    Wall = 1,
    /// A box: the rectangle fit.
    Square = 2,
    /// A circle: the circle fit.
    Circle = 3,
    /// A circle through the ends of a short segment, behind it (no circle fit).
    EndCircle = 4,
}

/// Chooses each cluster's class from its fits (the rules of `lidar2d.classify`,
/// `method="fit"`), with `tol` the config's [`ClassifierConfig::residual_tolerance`]: 1-2
/// points, or shorter than `min_box_side` without a box fit, make a circle (the fitted one if
/// any, else one through the ends) unless `free_ends` is 0 (a piece of wall between
/// occluders); a rectangle with RMS <= `tol`, sides in `[min_box_side, BOX_SIDE_SLACK
/// max_box_side]` and a free end makes a box, a circle with RMS <= `tol` and radius <=
/// `max_radius` a circle, the smaller RMS winning when both qualify; anything else is a wall.
/// `free_ends` (one per fit) may be `None` (no occlusion information); `origin` is the
/// sensor's, in the frame of the fits.
pub fn decide(
    fits: &[ShapeFit],
    free_ends: Option<&[i64]>,
    origin: [f64; 2],
    p: &ClassifierConfig,
) -> Result<Vec<Detection>> {
    p.check()?;
    let tol = p.residual_tolerance();
    if let Some(e) = free_ends {
        if e.len() < fits.len() {
            return Err(invalid!(
                "free_ends must have one entry per cluster ({}), got {}",
                fits.len(),
                e.len()
            ));
        }
    }
    Ok(fits
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let ends = free_ends.map(|e| e[i]);
            detection(choose(f, ends, p, tol), f, origin, ends)
        })
        .collect())
}

/// The class of one cluster from its fits and free ends (`None`: unknown), by the rules of
/// [`decide`].
fn choose(f: &ShapeFit, ends: Option<i64>, p: &ClassifierConfig, tol: f64) -> Choice {
    let side = f.rect_size[0].max(f.rect_size[1]);
    let boxy = side >= p.min_box_side
        && side <= p.max_box_side * BOX_SIDE_SLACK
        && ends.is_none_or(|e| e > 0);
    let rect_ok = f.rect_rms <= tol && boxy;
    let circ_ok = f.circle_rms <= tol && f.circle_radius <= p.max_radius;
    let tiny = f.n < 3 || (f.line_length < p.min_box_side && !rect_ok);
    if f.n == 0 {
        Choice::Empty
    } else if tiny {
        if ends == Some(0) {
            Choice::Wall
        } else if circ_ok && f.n >= 3 {
            Choice::Circle
        } else {
            Choice::EndCircle
        }
    } else if rect_ok {
        if circ_ok && f.circle_rms < f.rect_rms {
            Choice::Circle
        } else {
            Choice::Square
        }
    } else if circ_ok {
        Choice::Circle
    } else {
        Choice::Wall
    }
}

/// The detection of one cluster of class `choice` from its fits; `origin` is the sensor's,
/// `ends` the cluster's free ends (fewer than two: occluded). Its `extra` is the number of
/// faces of the rectangle fit.
fn detection(choice: Choice, f: &ShapeFit, origin: [f64; 2], ends: Option<i64>) -> Detection {
    let nan = f64::NAN;
    let (kind, center, size, n_size, residual, angle) = match choice {
        Choice::Empty => (Kind::Empty, [nan; 2], [0.0; 3], 0, 0.0, nan),
        Choice::Wall => (
            Kind::Wall,
            f.line_center,
            [f.line_length, 0.0, 0.0],
            1,
            f.line_rms,
            f.line_angle,
        ),
        Choice::Square => (
            Kind::Square,
            f.rect_center,
            [f.rect_size[0], f.rect_size[1], f.rect_angle],
            3,
            f.rect_rms,
            f.rect_angle,
        ),
        Choice::Circle => (
            Kind::Circle,
            f.circle_center,
            [f.circle_radius, 0.0, 0.0],
            1,
            f.circle_rms,
            nan,
        ),
        Choice::EndCircle => {
            // A circle through the ends of the segment, its centre behind it.
            let half = 0.5 * f.line_length;
            let away = sub(f.line_center, origin);
            let d = norm(away).max(1e-12);
            let center = [
                f.line_center[0] + half * away[0] / d,
                f.line_center[1] + half * away[1] / d,
            ];
            (Kind::Circle, center, [half, 0.0, 0.0], 1, f.line_rms, nan)
        }
    };
    Detection {
        kind,
        center,
        size,
        n_size,
        residual,
        angle,
        n_points: f.n,
        occluded: ends.is_some_and(|e| e < 2),
        extra: f.rect_faces as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const VIEW: View = View {
        origin: [0.0, 0.0],
        beam_step: 0.0,
    };

    const CONFIG: ClassifierConfig = ClassifierConfig {
        range_noise: 0.01,
        max_box_side: 1.5,
        max_radius: 0.5,
        min_box_side: 0.4,
        boxes: BoxModel::Rectangle,
        measured_end_gap: 0.1,
    };

    fn fits(pts: &[[f64; 2]], labels: &[i64]) -> Result<Vec<ShapeFit>> {
        fit_shapes(pts, labels, VIEW, &CONFIG)
    }

    /// Ray-cast a scene of one convex shape from the origin with `f` giving the range of a
    /// beam (None: miss).
    fn cast(f: impl Fn(f64) -> Option<f64>, step: f64) -> Vec<[f64; 2]> {
        let n = (2.0 * PI / step) as usize;
        (0..n)
            .filter_map(|i| {
                let a = -PI + i as f64 * step;
                f(a).map(|r| [r * a.cos(), r * a.sin()])
            })
            .collect()
    }

    fn ray_circle(c: [f64; 2], r: f64, a: f64) -> Option<f64> {
        let d = [a.cos(), a.sin()];
        let b = dot(d, c);
        let disc = b * b - (dot(c, c) - r * r);
        (disc >= 0.0 && b > 0.0).then(|| b - disc.sqrt())
    }

    #[test]
    fn circle_from_a_visible_arc() {
        let (c, r) = ([3.0, 1.0], 0.2);
        let pts = cast(|a| ray_circle(c, r, a), PI / 360.0);
        assert!(pts.len() > 5);
        let labels = vec![0; pts.len()];
        let fit = fits(&pts, &labels).unwrap()[0];
        assert!(
            (fit.circle_radius - r).abs() < 1e-9,
            "{}",
            fit.circle_radius
        );
        assert!(norm(sub(fit.circle_center, c)) < 1e-9);
        assert!(fit.circle_rms < 1e-9);
    }

    #[test]
    fn line_of_a_wall() {
        let pts: Vec<[f64; 2]> = (0..50).map(|i| [2.0, -1.0 + i as f64 * 0.04]).collect();
        let fit = fits(&pts, &[0; 50]).unwrap()[0];
        assert!((fit.line_length - 1.96).abs() < 1e-9);
        assert!((fit.line_angle.abs() - PI / 2.0).abs() < 1e-9);
        assert!(fit.line_rms < 1e-9);
    }

    #[test]
    fn rectangle_from_an_l_shape() {
        // Box centre (3, 2), sides 1.0 x 0.6, rotated 0.3 rad: sample the two faces that
        // face the origin.
        let (c, w, h, th) = ([3.0, 2.0], 1.0, 0.6, 0.3_f64);
        let (e1, e2) = ([th.cos(), th.sin()], [-th.sin(), th.cos()]);
        let corner = [
            c[0] - e1[0] * w / 2.0 - e2[0] * h / 2.0,
            c[1] - e1[1] * w / 2.0 - e2[1] * h / 2.0,
        ];
        let mut pts = Vec::new();
        for i in 0..=20 {
            let t = h * (20 - i) as f64 / 20.0;
            pts.push([corner[0] + e2[0] * t, corner[1] + e2[1] * t]);
        }
        for i in 1..=30 {
            let t = w * i as f64 / 30.0;
            pts.push([corner[0] + e1[0] * t, corner[1] + e1[1] * t]);
        }
        let fit = fits(&pts, &vec![0; pts.len()]).unwrap()[0];
        assert_eq!(fit.rect_faces, 2);
        assert!(fit.rect_rms < 1e-9);
        assert!(
            norm(sub(fit.rect_center, c)) < 1e-9,
            "{:?}",
            fit.rect_center
        );
        assert!((fit.rect_angle - th).abs() < 1e-9);
        assert!((fit.rect_size[0] - w).abs() < 1e-9 && (fit.rect_size[1] - h).abs() < 1e-9);
    }

    /// Range from `o` along direction `a` to the axis-aligned box `[lo, hi]` (slabs).
    fn ray_box(o: [f64; 2], lo: [f64; 2], hi: [f64; 2], a: f64) -> Option<f64> {
        let d = [a.cos(), a.sin()];
        let (mut t0, mut t1) = (0.0_f64, f64::INFINITY);
        for k in 0..2 {
            let (ta, tb) = ((lo[k] - o[k]) / d[k], (hi[k] - o[k]) / d[k]);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
        (t0 <= t1 && t0 > 0.0).then_some(t0)
    }

    #[test]
    fn auto_boxes_measure_two_faces_only_to_measured_ends() {
        // A 0.6 x 1.4 m box seen from two places with 0.25 degree beams: from the diagonal,
        // both faces at a fair incidence; from near the long face's line, the short face
        // is hit by a few beams centimetres apart along it.
        let (lo, hi) = ([2.7, -0.7], [3.3, 0.7]);
        let step = PI / 720.0;
        let auto = ClassifierConfig {
            boxes: BoxModel::Auto,
            ..CONFIG
        };
        for (origin, measured) in [([1.0, 2.5], true), ([0.2, 1.0], false)] {
            let pts: Vec<[f64; 2]> = cast(|a| ray_box(origin, lo, hi, a), step)
                .iter()
                .map(|p| [p[0] + origin[0], p[1] + origin[1]])
                .collect();
            let view = View {
                origin,
                beam_step: step,
            };
            let labels = vec![0; pts.len()];
            let rect = fit_shapes(&pts, &labels, view, &CONFIG).unwrap()[0];
            let fit = fit_shapes(&pts, &labels, view, &auto).unwrap()[0];
            assert_eq!(rect.rect_faces, 2);
            let mut sides = rect.rect_size;
            sides.sort_by(f64::total_cmp);
            if measured {
                assert_eq!(fit.rect_faces, 2);
                assert_eq!(fit.rect_size, rect.rect_size);
                assert!((sides[0] - 0.6).abs() < 0.02 && (sides[1] - 1.4).abs() < 0.02);
            } else {
                // Rectangles report the cut short face as measured; Auto says one face,
                // a square of the longer side.
                assert!((sides[0] - 0.6).abs() > 0.03, "{sides:?}");
                assert_eq!(fit.rect_faces, 1);
                assert_eq!(fit.rect_size, [sides[1], sides[1]]);
            }
        }
    }

    #[test]
    fn end_extension_is_half_a_beam() {
        // Face x = 2 seen head-on; the next beam at angle +step hits y = 2 tan(step).
        let step = 0.01;
        let ext = end_extension([0.0, 0.0], [2.0, 0.0], [0.0, 1.0], step);
        assert!((ext - 2.0 * (step / 2.0).tan()).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_input() {
        assert!(fits(&[[0.0, 0.0]], &[0, 0]).is_err());
        assert!(fits(&[[f64::NAN, 0.0]], &[0]).is_err());
        assert!(fits(&[[0.0, 0.0]], &[5]).is_err());
        assert_eq!(fits(&[[0.0, 0.0]], &[-1]).unwrap().len(), 0);
    }
}
