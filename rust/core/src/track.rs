//! Multi-object tracking in the world frame: a constant-velocity Kalman filter per object,
//! minimum-cost assignment of detections to predicted tracks inside a distance gate, track
//! birth, confirmation and deletion, and a moving/static label with hysteresis that also
//! weighs what the map says about the track's points.
//!
//! `lidar2d.Tracker` (Python) documents the behaviour; this is its engine, so that a frame
//! costs a few microseconds whatever the number of tracks.

use crate::assign::linear_assignment;
use crate::{invalid, Result};

/// Tracker settings (units: m, s, m/s, m/s^2; counts in frames).
#[derive(Debug, Clone, Copy)]
pub struct TrackerParams {
    /// Largest distance between a predicted track and a detection to match them.
    pub gate: f64,
    /// Standard deviation of a detection's centre.
    pub measurement_noise: f64,
    /// Standard deviation of the white acceleration of the motion model.
    pub acceleration_noise: f64,
    /// Standard deviation of a new track's velocity.
    pub initial_speed_std: f64,
    /// Matches that confirm a track.
    pub confirm_hits: u32,
    /// Consecutive misses that delete a confirmed track.
    pub max_misses: u32,
    /// Speed above which a track becomes moving.
    pub moving_speed: f64,
    /// Speed below which a moving track becomes static.
    pub static_speed: f64,
    /// Frames a track must have lived before it may be moving.
    pub min_age_moving: u32,
    /// Added cost for matching a detection of another class.
    pub kind_mismatch_cost: f64,
    /// Standard deviation of an occluded detection's centre.
    pub occluded_noise: f64,
    /// Mean share of a track's points on mapped static structure at or above which it is
    /// static (see [`Tracker::update`]).
    pub static_share: f64,
}

/// One detection given to [`Tracker::update`], world frame.
#[derive(Debug, Clone, Copy)]
pub struct Measurement {
    /// Centre (m).
    pub z: [f64; 2],
    /// Class index (the caller's numbering, `< KINDS`).
    pub kind: usize,
    /// Size values (unused entries 0): a box's `(width, height, angle)` with the angle
    /// (rad) of its first side in the world frame, a circle's `(radius)`.
    pub size: [f64; 3],
    /// Partial outline: it keeps a track alive but barely moves it.
    pub occluded: bool,
    /// The size was measured whole (a box's two sides, an unoccluded circle's radius);
    /// otherwise it is a lower bound (see [`SizeEstimate`]).
    pub whole: bool,
    /// A whole size taken from the map (a mapped object's rectangle), not measured in this
    /// scan: a track prefers measured sizes (see [`SizeEstimate`]).
    pub map_sized: bool,
    /// It may start a track when no track takes it.
    pub seeds: bool,
    /// Share of the detection's points on mapped static structure, in `[0, 1]`; NaN when no
    /// map is known.
    pub mapped: f64,
}

/// Number of classes a track votes over.
pub const KINDS: usize = 2;

/// The state of one track.
#[derive(Debug, Clone)]
pub struct TrackState {
    /// Unique id, increasing in birth order.
    pub id: u64,
    /// `(x, y, vx, vy)`.
    pub x: [f64; 4],
    /// Covariance of `x`.
    pub p: [[f64; 4]; 4],
    /// Frames with a match.
    pub hits: u32,
    /// Consecutive frames without one.
    pub misses: u32,
    /// Frames since birth.
    pub age: u32,
    /// Moving/static label.
    pub moving: bool,
    /// Matches per class.
    pub votes: [u32; KINDS],
    /// The object's size from the matches so far.
    pub size: SizeEstimate,
    /// Sum and count of the map shares of the matches that had one.
    pub mapped_sum: f64,
    /// Number of map shares summed.
    pub mapped_n: u32,
    /// Index of the measurement matched in the last update, -1 if none.
    pub detection: i64,
}

impl TrackState {
    /// Whether the track lies on mapped static structure: the mean map share of its matches
    /// is at least `share` (`None`: no match had a map share).
    pub fn on_map(&self, share: f64) -> Option<bool> {
        (self.mapped_n > 0).then(|| self.mapped_sum >= share * f64::from(self.mapped_n))
    }

    /// The class with most votes (the first on ties).
    pub fn kind(&self) -> usize {
        let mut best = 0;
        for k in 1..KINDS {
            if self.votes[k] > self.votes[best] {
                best = k;
            }
        }
        best
    }
}

/// What a track knows of its object's size from the detections matched to it, per class
/// (a track's class is its majority; the size reported is that class's).
///
/// A box: the mean length and width (longer and shorter side) of the matches whose two
/// sides were measured, the length along their mean direction; without one, the mean of
/// the whole sizes the map gave (a mapped object's rectangle, on a 5 cm grid: a few cm
/// off where the scans measured better); until there is either, the box is a square of
/// the longest side seen in partial views (each a lower bound on the length), and partial.
/// So a box seen from one side first and from two sides later ends with its measured length
/// and width. A circle: the mean radius of its unoccluded matches, else of all its matches
/// (partial).
#[derive(Debug, Clone, Copy, Default)]
pub struct SizeEstimate {
    /// Whole box matches measured in their scans.
    measured: SideSums,
    /// Whole box matches sized by the map.
    mapped: SideSums,
    /// Longest side of the partial box matches (m).
    length_bound: f64,
    /// Direction (rad) of the last box match's first side.
    last_angle: f64,
    /// Sums of the radii of the whole and of all circle matches.
    radius_sum: [f64; 2],
    /// Circle matches summed, whole and all.
    radius_n: [u32; 2],
}

/// Running sums of whole box sizes: length and width, and their direction.
#[derive(Debug, Clone, Copy, Default)]
struct SideSums {
    /// Sums of the length and width.
    sides: [f64; 2],
    /// Sums of `cos 2a`, `sin 2a` of the length's direction `a` (directions mod pi).
    direction: [f64; 2],
    /// Sizes summed.
    n: u32,
}

impl SideSums {
    /// Folds in a box's `(w, h)` with the direction `angle` of its first side.
    fn add(&mut self, w: f64, h: f64, angle: f64) {
        let (length, width, dir) = if w >= h {
            (w, h, angle)
        } else {
            (h, w, angle + std::f64::consts::FRAC_PI_2)
        };
        self.sides[0] += length;
        self.sides[1] += width;
        self.direction[0] += (2.0 * dir).cos();
        self.direction[1] += (2.0 * dir).sin();
        self.n += 1;
    }

    /// The mean `(length, width, direction of the length)`, if any size was summed.
    fn mean(&self) -> Option<[f64; 3]> {
        (self.n > 0).then(|| {
            let n = f64::from(self.n);
            let dir = 0.5 * self.direction[1].atan2(self.direction[0]);
            [self.sides[0] / n, self.sides[1] / n, dir]
        })
    }
}

/// The class index of boxes among a track's [`KINDS`] (the caller's numbering: 0 square,
/// 1 circle).
pub const BOX: usize = 0;

impl SizeEstimate {
    /// Folds in one matched detection.
    pub fn add(&mut self, m: &Measurement) {
        if m.kind == BOX {
            let [w, h, angle] = m.size;
            self.last_angle = angle;
            match (m.whole, m.map_sized) {
                (true, false) => self.measured.add(w, h, angle),
                (true, true) => self.mapped.add(w, h, angle),
                (false, _) => self.length_bound = self.length_bound.max(w.max(h)),
            }
        } else {
            if m.whole {
                self.radius_sum[0] += m.size[0];
                self.radius_n[0] += 1;
            }
            self.radius_sum[1] += m.size[0];
            self.radius_n[1] += 1;
        }
    }

    /// The size of a track of class `kind`: a box's `(length, width, angle)` (the angle of
    /// the length in the world frame), a circle's `(radius, 0, 0)`; and whether it is
    /// partial (no whole match yet: a box's size is then a lower bound).
    pub fn get(&self, kind: usize) -> ([f64; 3], bool) {
        if kind == BOX {
            match self.measured.mean().or_else(|| self.mapped.mean()) {
                Some(size) => (size, false),
                None => {
                    let l = self.length_bound;
                    ([l, l, self.last_angle], true)
                }
            }
        } else {
            let whole = self.radius_n[0] > 0;
            let k = usize::from(!whole);
            let r = self.radius_sum[k] / f64::from(self.radius_n[k].max(1));
            ([r, 0.0, 0.0], !whole)
        }
    }
}

/// The tracker: its tracks in id order.
#[derive(Debug, Clone)]
pub struct Tracker {
    params: TrackerParams,
    tracks: Vec<TrackState>,
    next_id: u64,
    time: Option<f64>,
}

fn mat_mul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            c[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

impl Tracker {
    /// A tracker with no tracks; errors on out-of-domain settings.
    pub fn new(params: TrackerParams) -> Result<Self> {
        let p = &params;
        let positive = [
            p.gate,
            p.measurement_noise,
            p.initial_speed_std,
            p.moving_speed,
            p.occluded_noise,
        ];
        if !(p.static_share > 0.0 && p.static_share <= 1.0) {
            return Err(invalid!(
                "static_share must be in (0, 1], got {}",
                p.static_share
            ));
        }
        if positive.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(invalid!("tracker settings must be finite and > 0"));
        }
        let nonneg = [p.acceleration_noise, p.static_speed, p.kind_mismatch_cost];
        if nonneg.iter().any(|v| !(v.is_finite() && *v >= 0.0)) || p.static_speed > p.moving_speed {
            return Err(invalid!("tracker settings out of range"));
        }
        if p.confirm_hits < 1 || p.max_misses < 1 {
            return Err(invalid!("confirm_hits and max_misses must be >= 1"));
        }
        Ok(Tracker {
            params,
            tracks: Vec::new(),
            next_id: 0,
            time: None,
        })
    }

    /// The settings.
    pub fn params(&self) -> &TrackerParams {
        &self.params
    }

    /// The live tracks, in id order.
    pub fn tracks(&self) -> &[TrackState] {
        &self.tracks
    }

    /// Whether a track has been matched `confirm_hits` times.
    pub fn confirmed(&self, t: &TrackState) -> bool {
        t.hits >= self.params.confirm_hits
    }

    fn predict(&mut self, dt: f64) {
        let f = [
            [1.0, 0.0, dt, 0.0],
            [0.0, 1.0, 0.0, dt],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let mut ft = f;
        for (i, row) in ft.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = f[j][i];
            }
        }
        let q = self.params.acceleration_noise.powi(2);
        let (q11, q12, q22) = (q * dt.powi(4) / 4.0, q * dt.powi(3) / 2.0, q * dt * dt);
        for t in &mut self.tracks {
            let x = t.x;
            t.x = [x[0] + dt * x[2], x[1] + dt * x[3], x[2], x[3]];
            let mut p = mat_mul(&mat_mul(&f, &t.p), &ft);
            p[0][0] += q11;
            p[1][1] += q11;
            p[0][2] += q12;
            p[2][0] += q12;
            p[1][3] += q12;
            p[3][1] += q12;
            p[2][2] += q22;
            p[3][3] += q22;
            t.p = p;
        }
    }

    fn correct(t: &mut TrackState, z: [f64; 2], sigma: f64) {
        let p = t.p;
        let (a, b, c) = (p[0][0] + sigma * sigma, p[0][1], p[1][1] + sigma * sigma);
        let det = a * c - b * b;
        let inv = [[c / det, -b / det], [-b / det, a / det]];
        // K = P[:, :2] S^-1 (4 x 2).
        let mut k = [[0.0; 2]; 4];
        for (i, row) in k.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = p[i][0] * inv[0][j] + p[i][1] * inv[1][j];
            }
        }
        let innov = [z[0] - t.x[0], z[1] - t.x[1]];
        for (x, ki) in t.x.iter_mut().zip(&k) {
            *x += ki[0] * innov[0] + ki[1] * innov[1];
        }
        let mut np = p;
        for i in 0..4 {
            for j in 0..4 {
                np[i][j] -= k[i][0] * p[0][j] + k[i][1] * p[1][j];
            }
        }
        t.p = np;
    }

    /// Advances to `time` (s, non-decreasing) and folds in one frame's measurements.
    ///
    /// The moving/static label: without map shares, a track becomes moving above
    /// `moving_speed` once `min_age_moving` frames old and static again below
    /// `static_speed`. With them, a track on the map (mean share >= `static_share`) is
    /// static whatever its speed (the centre of a box seen from a passing robot slides as
    /// other parts of it come into view), and a track off the map is a mover from birth (a
    /// static object was mapped where it stands; walkers are cleared from the map) until,
    /// past `min_age_moving` frames, its speed says otherwise.
    pub fn update(&mut self, meas: &[Measurement], time: f64) -> Result<()> {
        if !time.is_finite() {
            return Err(invalid!("time must be finite, got {time}"));
        }
        if let Some(t0) = self.time {
            if time < t0 {
                return Err(invalid!("time must not decrease: {time} after {t0}"));
            }
        }
        if let Some(i) = meas.iter().position(|m| {
            !(m.z[0].is_finite() && m.z[1].is_finite())
                || m.kind >= KINDS
                || !(m.mapped.is_nan() || (0.0..=1.0).contains(&m.mapped))
        }) {
            return Err(invalid!(
                "detection {i} has a non-finite centre, an unknown class or a map share outside [0, 1]"
            ));
        }
        let dt = self.time.map_or(0.0, |t0| time - t0);
        self.time = Some(time);
        self.predict(dt);
        let prm = self.params;
        let (nt, nm) = (self.tracks.len(), meas.len());
        let mut matched = vec![-1i64; nt];
        let mut used = vec![false; nm];
        if nt > 0 && nm > 0 {
            let mut cost = vec![0.0; nt * nm];
            for (i, t) in self.tracks.iter().enumerate() {
                let kind = t.kind();
                for (j, m) in meas.iter().enumerate() {
                    let d = (t.x[0] - m.z[0]).hypot(t.x[1] - m.z[1])
                        + if kind != m.kind {
                            prm.kind_mismatch_cost
                        } else {
                            0.0
                        };
                    cost[i * nm + j] = d;
                }
            }
            let gated: Vec<f64> = cost
                .iter()
                .map(|&c| if c <= prm.gate { c } else { 1e6 * prm.gate })
                .collect();
            for (i, j) in linear_assignment(&gated, nt, nm)? {
                if cost[i * nm + j] <= prm.gate {
                    matched[i] = j as i64;
                    used[j] = true;
                }
            }
        }
        for (t, &j) in self.tracks.iter_mut().zip(&matched) {
            t.age += 1;
            t.detection = j;
            if j >= 0 {
                let m = &meas[j as usize];
                if m.mapped.is_finite() {
                    t.mapped_sum += m.mapped;
                    t.mapped_n += 1;
                }
                let sigma = if m.occluded {
                    prm.occluded_noise
                } else {
                    prm.measurement_noise
                };
                Self::correct(t, m.z, sigma);
                t.votes[m.kind] += 1;
                t.size.add(m);
                t.hits += 1;
                t.misses = 0;
            } else {
                t.misses += 1;
            }
            let speed = t.x[2].hypot(t.x[3]);
            let by_speed = if t.moving {
                speed >= prm.static_speed
            } else {
                t.age >= prm.min_age_moving && speed > prm.moving_speed
            };
            t.moving = match t.on_map(prm.static_share) {
                None => by_speed,
                Some(on_map) => !on_map && (by_speed || t.age < prm.min_age_moving),
            };
        }
        self.tracks.retain(|t| {
            if t.hits >= prm.confirm_hits {
                t.misses <= prm.max_misses
            } else {
                t.misses == 0
            }
        });
        let (s2, v2) = (prm.measurement_noise.powi(2), prm.initial_speed_std.powi(2));
        for (j, m) in meas.iter().enumerate() {
            if used[j] || !m.seeds {
                continue;
            }
            let mut votes = [0; KINDS];
            votes[m.kind] = 1;
            let mut p = [[0.0; 4]; 4];
            (p[0][0], p[1][1], p[2][2], p[3][3]) = (s2, s2, v2, v2);
            let mut size = SizeEstimate::default();
            size.add(m);
            self.tracks.push(TrackState {
                id: self.next_id,
                x: [m.z[0], m.z[1], 0.0, 0.0],
                p,
                hits: 1,
                misses: 0,
                age: 1,
                moving: m.mapped.is_finite() && m.mapped < prm.static_share,
                votes,
                size,
                mapped_sum: if m.mapped.is_finite() { m.mapped } else { 0.0 },
                mapped_n: u32::from(m.mapped.is_finite()),
                detection: j as i64,
            });
            self.next_id += 1;
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The tracker settings of the core's tracking tests (those of `track_frames` too).
    pub(crate) fn params() -> TrackerParams {
        TrackerParams {
            gate: 0.8,
            measurement_noise: 0.02,
            acceleration_noise: 0.05,
            initial_speed_std: 0.5,
            confirm_hits: 3,
            max_misses: 10,
            moving_speed: 0.15,
            static_speed: 0.08,
            min_age_moving: 5,
            kind_mismatch_cost: 0.3,
            occluded_noise: 0.5,
            static_share: 0.5,
        }
    }

    fn at(x: f64, y: f64) -> Measurement {
        Measurement {
            z: [x, y],
            kind: 1,
            size: [0.2, 0.0, 0.0],
            occluded: false,
            whole: true,
            map_sized: false,
            seeds: true,
            mapped: f64::NAN,
        }
    }

    #[test]
    fn constant_velocity_is_estimated() {
        let mut tr = Tracker::new(params()).unwrap();
        for k in 0..100 {
            let t = k as f64 * 0.1;
            tr.update(&[at(0.3 * t, -0.1 * t), at(5.0, 5.0)], t)
                .unwrap();
        }
        let ts = tr.tracks();
        assert_eq!(ts.len(), 2);
        assert!((ts[0].x[2] - 0.3).abs() < 1e-3 && (ts[0].x[3] + 0.1).abs() < 1e-3);
        assert!(ts[0].moving && !ts[1].moving);
        assert!(tr.confirmed(&ts[0]));
    }

    #[test]
    fn the_map_tells_movers_from_static_objects() {
        // A static box whose centre slides at 0.3 m/s as the robot passes, on the map, and
        // a walker standing still, off it: the speed alone would call both wrong.
        let mut tr = Tracker::new(params()).unwrap();
        for k in 0..50 {
            let t = k as f64 * 0.1;
            let sliding = Measurement {
                mapped: 0.9,
                ..at(0.3 * t, 0.0)
            };
            let standing = Measurement {
                mapped: 0.0,
                ..at(5.0, 5.0)
            };
            tr.update(&[sliding, standing], t).unwrap();
            let ts = tr.tracks();
            assert!(!ts[0].moving, "frame {k}: a track on the map is static");
            assert_eq!(
                ts[1].moving,
                k < 4,
                "frame {k}: off the map, a mover until its speed says otherwise"
            );
        }
    }

    #[test]
    fn measured_box_sizes_outrank_the_maps() {
        // The map's rectangle first (a few cm off), then one measured whole view.
        let mut size = SizeEstimate::default();
        let view = |w: f64, h: f64, map_sized: bool| Measurement {
            kind: BOX,
            size: [w, h, 0.0],
            map_sized,
            ..at(2.0, 1.0)
        };
        for _ in 0..5 {
            size.add(&view(1.05, 0.55, true));
        }
        assert_eq!(size.get(BOX), ([1.05, 0.55, 0.0], false));
        size.add(&view(1.0, 0.6, false));
        assert_eq!(size.get(BOX), ([1.0, 0.6, 0.0], false));
        size.add(&view(1.4, 1.4, true)); // more map views change nothing now
        assert_eq!(size.get(BOX), ([1.0, 0.6, 0.0], false));
    }

    #[test]
    fn a_box_seen_by_one_face_then_two_ends_with_its_length_and_width() {
        use std::f64::consts::FRAC_PI_2;
        // A 1.4 x 0.5 m box: five partial views of its long face (a square guess, the
        // length a lower bound), then whole views measuring both sides.
        let mut tr = Tracker::new(params()).unwrap();
        let view = |w: f64, h: f64, angle: f64, whole: bool| Measurement {
            kind: BOX,
            size: [w, h, angle],
            whole,
            ..at(2.0, 1.0)
        };
        for k in 0..5 {
            let seen = 1.36 + 0.01 * k as f64;
            tr.update(&[view(seen, seen, 0.0, false)], k as f64 * 0.1)
                .unwrap();
        }
        let (size, partial) = tr.tracks()[0].size.get(BOX);
        assert!(
            partial && (size[0] - 1.4).abs() < 1e-9 && size[1] == size[0],
            "{size:?}"
        );
        // Whole views, the first side along x or along y: the length is the longer side.
        for (k, (w, h, a)) in [
            (0.51, 1.41, FRAC_PI_2),
            (1.39, 0.49, 0.0),
            (1.40, 0.50, 0.0),
        ]
        .into_iter()
        .enumerate()
        {
            tr.update(&[view(w, h, a, true)], 0.5 + k as f64 * 0.1)
                .unwrap();
        }
        let (size, partial) = tr.tracks()[0].size.get(BOX);
        assert!(!partial);
        assert!(
            (size[0] - 1.4).abs() < 1e-9 && (size[1] - 0.5).abs() < 1e-9,
            "{size:?}"
        );
        assert!(
            size[2].cos().abs() > 0.99,
            "the length along x: {}",
            size[2]
        );
    }

    #[test]
    fn rejects_bad_input() {
        let mut tr = Tracker::new(params()).unwrap();
        tr.update(&[], 1.0).unwrap();
        assert!(tr.update(&[], 0.5).is_err());
        assert!(tr.update(&[at(f64::NAN, 0.0)], 2.0).is_err());
        assert!(Tracker::new(TrackerParams {
            gate: 0.0,
            ..params()
        })
        .is_err());
    }
}
