//! Whole frames through the tracker: a frame's detections (robot or world frame, any class)
//! become the tracker's world-frame measurements, [`Tracker::update`] folds them in, and the
//! detections matched to a confirmed track take its class and size.
//!
//! `lidar2d.Tracker.update` (one frame) and `Tracker.update_frames` (a whole log) both run
//! here, so the mission's per-frame loop costs no Python per frame.

use crate::track::{Measurement, TrackState, Tracker, BOX};
use crate::{invalid, Result};

/// Detection classes, in `lidar2d.perception.detections.KINDS` order.
pub const WALL: i64 = 0;
/// A box ("square" in the paper's words).
pub const SQUARE: i64 = 1;
/// A circle.
pub const CIRCLE: i64 = 2;

/// The detections of consecutive frames, concatenated; frame `f` owns rows
/// `offsets[f]..offsets[f + 1]`.
#[derive(Debug, Clone, Default)]
pub struct Frames {
    /// `F + 1` row offsets.
    pub offsets: Vec<usize>,
    /// Robot pose `(x, y, theta)` of each frame (world frame).
    pub poses: Vec<[f64; 3]>,
    /// Time (s) of each frame.
    pub times: Vec<f64>,
    /// Class of each detection ([`WALL`], [`SQUARE`], [`CIRCLE`], anything else untracked).
    pub kinds: Vec<i64>,
    /// Centre (m), robot frame, or world frame where `world`.
    pub centers: Vec<[f64; 2]>,
    /// Size values: a box's `(width, height, angle)` (the angle in the centre's frame), a
    /// circle's `(radius, 0, 0)`.
    pub sizes: Vec<[f64; 3]>,
    /// Number of meaningful size values (1 for circles and walls, 3 for boxes).
    pub size_len: Vec<i64>,
    /// The centre is in the world frame already.
    pub world: Vec<bool>,
    /// Partly hidden outline (see `Detection.occluded`).
    pub occluded: Vec<bool>,
    /// The size is a lower bound (see `Detection.partial`).
    pub partial: Vec<bool>,
    /// The whole size is a mapped object's rectangle, not measured in the scan.
    pub map_sized: Vec<bool>,
    /// Share of the detection's points on mapped static structure (NaN: not known).
    pub mapped: Vec<f64>,
}

/// How frames are turned into measurements and tracks back into detections.
#[derive(Debug, Clone, Copy)]
pub struct FrameSettings {
    /// Largest side (m) of a whole box tracked by the centre of the square on its corner
    /// nearest the sensor with its longer side (0: every box by its own centre).
    pub box_reference_side: f64,
    /// Matches a confirmed track needs before its detections take its class and size (0:
    /// detections keep their own).
    pub class_hits: u32,
}

/// The tracks after each frame, concatenated; frame `f` owns rows
/// `offsets[f]..offsets[f + 1]`; and the detections with the track classes.
#[derive(Debug, Clone, Default)]
pub struct Tracked {
    /// `F + 1` row offsets of the tracks.
    pub offsets: Vec<usize>,
    /// Each frame's live tracks (in id order), as after its update.
    pub tracks: Vec<TrackState>,
    /// Whether each track row is confirmed.
    pub confirmed: Vec<bool>,
    /// Each track row's size `(length, width, angle)` or `(radius, 0, 0)` and whether it is
    /// a lower bound.
    pub sizes: Vec<([f64; 3], bool)>,
    /// Each track row's class among the tracker's (0 box, 1 circle).
    pub kinds: Vec<usize>,
    /// Each track row's matched detection, an index into its frame's detections (-1: none).
    pub detections: Vec<i64>,
    /// The detections' classes after the track classes.
    pub det_kinds: Vec<i64>,
    /// Their sizes after the track sizes.
    pub det_sizes: Vec<[f64; 3]>,
    /// Their numbers of size values.
    pub det_size_len: Vec<i64>,
    /// Frames where a detection took a track's class or size.
    pub changed: Vec<bool>,
}

/// Tracks `frames` in order with `tracker` (its state carries over from earlier calls).
///
/// Per frame: squares and circles become measurements (walls and empties are not tracked);
/// repeats of one mapped rectangle (pieces of one shelf the map sized alike) are one
/// measurement, the first; a whole box up to `box_reference_side` is tracked by the
/// centre of the square of its longer side on its corner nearest the sensor, the point a
/// partial view's square guess gives; centres and box angles are lifted to the world frame
/// with the frame's pose; a partly hidden box or circle keeps a track alive but barely
/// moves it and starts none, except a circle off the map (a walker behind something).
/// Then, with `class_hits` > 0, each detection matched to a confirmed track of at least
/// `class_hits` matches takes the track's class and size where the classes differ, and a
/// whole box detection of a track whose size is whole takes the track's length and width
/// (the longer on its own longer side).
pub fn track_frames(
    tracker: &mut Tracker,
    frames: &Frames,
    settings: FrameSettings,
) -> Result<Tracked> {
    let n_frames = frames.poses.len();
    let n = frames.kinds.len();
    if frames.offsets.len() != n_frames + 1
        || frames.times.len() != n_frames
        || frames.offsets.first() != Some(&0)
        || frames.offsets.last() != Some(&n)
        || frames.offsets.windows(2).any(|w| w[0] > w[1])
        || [
            frames.centers.len(),
            frames.sizes.len(),
            frames.size_len.len(),
            frames.world.len(),
            frames.occluded.len(),
            frames.partial.len(),
            frames.map_sized.len(),
            frames.mapped.len(),
        ]
        .iter()
        .any(|&len| len != n)
    {
        return Err(invalid!("frame arrays have mismatched shapes"));
    }
    if !(settings.box_reference_side.is_finite() && settings.box_reference_side >= 0.0) {
        return Err(invalid!("box_reference_side must be finite and >= 0"));
    }
    let mut out = Tracked {
        offsets: vec![0],
        det_kinds: frames.kinds.clone(),
        det_sizes: frames.sizes.clone(),
        det_size_len: frames.size_len.clone(),
        changed: vec![false; n_frames],
        ..Tracked::default()
    };
    // Every frame's measurements first: a refused frame leaves the tracker as it was.
    let static_share = tracker.params().static_share;
    let mut rows = Vec::with_capacity(n);
    let mut meas = Vec::with_capacity(n);
    let mut at = vec![0];
    for f in 0..n_frames {
        let (a, b) = (frames.offsets[f], frames.offsets[f + 1]);
        let start = rows.len();
        rows.extend((a..b).filter(|&i| frames.kinds[i] == SQUARE || frames.kinds[i] == CIRCLE));
        fold_rectangles(frames, &mut rows, start);
        for &i in &rows[start..] {
            meas.push(measurement(
                frames,
                i,
                frames.poses[f],
                settings.box_reference_side,
                static_share,
            )?);
        }
        at.push(rows.len());
    }
    for f in 0..n_frames {
        let (a, frame_rows) = (frames.offsets[f], &rows[at[f]..at[f + 1]]);
        tracker.update(&meas[at[f]..at[f + 1]], frames.times[f])?;
        let first = out.tracks.len();
        for t in tracker.tracks() {
            let kind = t.kind();
            out.sizes.push(t.size.get(kind));
            out.kinds.push(kind);
            out.confirmed.push(tracker.confirmed(t));
            out.detections.push(if t.detection >= 0 {
                (frame_rows[t.detection as usize] - a) as i64
            } else {
                -1
            });
            out.tracks.push(t.clone());
        }
        out.offsets.push(out.tracks.len());
        if settings.class_hits > 0 {
            out.changed[f] = with_track_classes(&mut out, first, a, frames, settings.class_hits);
        }
    }
    Ok(out)
}

/// Drops from `rows[start..]` the repeats of a mapped rectangle: later map-sized detections
/// with the same centre and size as an earlier one.
fn fold_rectangles(frames: &Frames, rows: &mut Vec<usize>, start: usize) {
    let sized = |i: usize| frames.map_sized[i];
    if rows[start..].iter().filter(|&&i| sized(i)).count() < 2 {
        return;
    }
    let same = |i: usize, j: usize| {
        frames.centers[i] == frames.centers[j] && frames.sizes[i] == frames.sizes[j]
    };
    let mut kept = start;
    for r in start..rows.len() {
        let i = rows[r];
        if !(sized(i) && rows[start..kept].iter().any(|&j| sized(j) && same(i, j))) {
            rows[kept] = i;
            kept += 1;
        }
    }
    rows.truncate(kept);
}

/// Detection `i` of a frame at robot `pose` as the tracker's world-frame measurement.
fn measurement(
    frames: &Frames,
    i: usize,
    pose: [f64; 3],
    largest: f64,
    static_share: f64,
) -> Result<Measurement> {
    let world = frames.world[i];
    let circle = frames.kinds[i] == CIRCLE;
    let mut z = frames.centers[i];
    let size = frames.sizes[i];
    let longer = size[0].max(size[1]);
    if largest > 0.0 && !circle && !frames.partial[i] && longer <= largest {
        z = square_reference(
            z,
            size,
            if world {
                [pose[0], pose[1]]
            } else {
                [0.0, 0.0]
            },
        );
    }
    if !(z[0].is_finite() && z[1].is_finite()) {
        return Err(invalid!("detections must have finite centres"));
    }
    let (s, c) = pose[2].sin_cos();
    let (z, turn) = if world {
        (z, 0.0)
    } else {
        (
            [pose[0] + c * z[0] - s * z[1], pose[1] + s * z[0] + c * z[1]],
            pose[2],
        )
    };
    let mut zsize = [size[0], size[1], if circle { 0.0 } else { size[2] + turn }];
    if zsize.iter().any(|v| !v.is_finite()) {
        for v in &mut zsize {
            *v = if v.is_nan() {
                0.0
            } else {
                v.clamp(f64::MIN, f64::MAX)
            };
        }
    }
    let mapped = frames.mapped[i];
    // Off the map, a partly hidden circle is a walker behind something: a circle fitted to
    // a partial arc keeps its centre (a box's partial outline does not), so it moves and
    // starts tracks like a whole one. NaN shares (no map) compare false.
    let walker = circle && mapped < static_share;
    let occluded = frames.occluded[i];
    Ok(Measurement {
        z,
        kind: usize::from(circle),
        size: zsize,
        occluded: occluded && !walker,
        whole: !frames.partial[i],
        map_sized: frames.map_sized[i],
        seeds: !occluded || walker,
        mapped,
    })
}

/// The centre of the square with a box's longer side on its corner nearest `sensor` (the
/// box's centre `z`, size `(w, h, angle)`, all in one frame).
fn square_reference(z: [f64; 2], size: [f64; 3], sensor: [f64; 2]) -> [f64; 2] {
    let longer = size[0].max(size[1]);
    let (s, c) = size[2].sin_cos();
    let mut r = z;
    for (axis, side) in [([c, s], size[0]), ([-s, c], size[1])] {
        // Towards the sensor along this axis: the corner is half a side that way, and the
        // square's centre half the longer side back.
        let toward = sign((sensor[0] - z[0]) * axis[0] + (sensor[1] - z[1]) * axis[1]);
        let step = toward * (0.5 * (side - longer));
        r = [r[0] + step * axis[0], r[1] + step * axis[1]];
    }
    r
}

/// numpy's sign: -1, 0 or 1 (NaN stays NaN).
fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        v * 0.0
    }
}

/// The detections of the frame starting at row `a` matched to its tracks (rows `first..`
/// of `out`) take the track classes and sizes; whether any changed.
fn with_track_classes(
    out: &mut Tracked,
    first: usize,
    a: usize,
    frames: &Frames,
    class_hits: u32,
) -> bool {
    let mut changed = false;
    for r in first..out.tracks.len() {
        let t = &out.tracks[r];
        if !(out.confirmed[r] && out.detections[r] >= 0 && t.hits >= class_hits) {
            continue;
        }
        let d = a + out.detections[r] as usize;
        let want = if out.kinds[r] == BOX { SQUARE } else { CIRCLE };
        let (size, partial) = out.sizes[r];
        if frames.kinds[d] != want {
            out.det_kinds[d] = want;
            out.det_sizes[d] = if want == CIRCLE {
                [size[0] * 1.0, size[1] * 0.0, size[2] * 0.0]
            } else {
                size
            };
            out.det_size_len[d] = if want == CIRCLE { 1 } else { 3 };
            changed = true;
        } else if want == SQUARE && !partial && !frames.partial[d] {
            let s = &mut out.det_sizes[d];
            let (length, width) = (size[0], size[1]);
            if s[0] >= s[1] {
                (s[0], s[1]) = (length, width);
            } else {
                (s[0], s[1]) = (width, length);
            }
            changed = true;
        }
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::TrackerParams;

    fn tracker() -> Tracker {
        // Noisier than the track tests' filters: whole frames of lifted box references.
        Tracker::new(TrackerParams {
            measurement_noise: 0.05,
            acceleration_noise: 0.5,
            ..crate::track::tests::params()
        })
        .unwrap()
    }

    /// One frame per pose, each with the same detections (robot frame).
    fn frames(poses: &[[f64; 3]], dets: &[(i64, [f64; 2], [f64; 3], bool)]) -> Frames {
        let mut fr = Frames {
            offsets: vec![0],
            ..Frames::default()
        };
        for (k, p) in poses.iter().enumerate() {
            fr.poses.push(*p);
            fr.times.push(0.1 * k as f64);
            for &(kind, c, s, map_sized) in dets {
                fr.kinds.push(kind);
                fr.centers.push(c);
                fr.sizes.push(s);
                fr.size_len.push(if kind == CIRCLE { 1 } else { 3 });
                fr.world.push(false);
                fr.occluded.push(false);
                fr.partial.push(false);
                fr.map_sized.push(map_sized);
                fr.mapped.push(f64::NAN);
            }
            fr.offsets.push(fr.kinds.len());
        }
        fr
    }

    const SETTINGS: FrameSettings = FrameSettings {
        box_reference_side: 1.725,
        class_hits: 3,
    };

    #[test]
    fn detections_are_lifted_to_the_world_frame() {
        // A circle 2 m ahead of a robot at (1, 1) facing +y is at (1, 3).
        let fr = frames(
            &[[1.0, 1.0, std::f64::consts::FRAC_PI_2]],
            &[(CIRCLE, [2.0, 0.0], [0.2, 0.0, 0.0], false)],
        );
        let out = track_frames(&mut tracker(), &fr, SETTINGS).unwrap();
        let x = out.tracks[0].x;
        assert!((x[0] - 1.0).abs() < 1e-12 && (x[1] - 3.0).abs() < 1e-12);
        assert_eq!(out.detections, vec![0]);
    }

    #[test]
    fn walls_are_not_tracked_and_repeats_of_a_mapped_rectangle_are_one_track() {
        let shelf = (SQUARE, [3.0, 1.0], [8.0, 1.0, 0.0], true);
        let fr = frames(
            &[[0.0; 3]; 4],
            &[(WALL, [0.0, 5.0], [4.0, 0.0, 0.0], false), shelf, shelf],
        );
        let out = track_frames(&mut tracker(), &fr, SETTINGS).unwrap();
        assert_eq!(out.offsets, vec![0, 1, 2, 3, 4]);
        assert!(out.detections.iter().all(|&d| d == 1));
        // Measured (not map-sized) boxes at one place stay two measurements.
        let measured = (SQUARE, [3.0, 1.0], [0.5, 0.5, 0.0], false);
        let out = track_frames(
            &mut tracker(),
            &frames(&[[0.0; 3]], &[measured, measured]),
            SETTINGS,
        )
        .unwrap();
        assert_eq!(out.tracks.len(), 2);
    }

    #[test]
    fn a_whole_box_is_tracked_by_the_square_on_its_nearest_corner() {
        // A 1.0 x 0.6 box centred at (3, 2), first side along x: its corner nearest the
        // origin is (2.5, 1.7); the square of side 1.0 on it is centred at (3.0, 2.2).
        let fr = frames(&[[0.0; 3]], &[(SQUARE, [3.0, 2.0], [1.0, 0.6, 0.0], false)]);
        let out = track_frames(&mut tracker(), &fr, SETTINGS).unwrap();
        let x = out.tracks[0].x;
        assert!((x[0] - 3.0).abs() < 1e-12 && (x[1] - 2.2).abs() < 1e-12);
        let off = FrameSettings {
            box_reference_side: 0.0,
            ..SETTINGS
        };
        let out = track_frames(&mut tracker(), &fr, off).unwrap();
        assert!((out.tracks[0].x[1] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_confirmed_track_gives_its_class_to_its_detections() {
        // Three circles, then the same object called a box: it takes the circle's class and
        // radius once the track has three matches.
        let mut fr = frames(
            &[[0.0; 3]; 3],
            &[(CIRCLE, [2.0, 0.0], [0.2, 0.0, 0.0], false)],
        );
        let box_view = frames(&[[0.0; 3]], &[(SQUARE, [2.0, 0.0], [0.3, 0.3, 0.1], false)]);
        fr.poses.push(box_view.poses[0]);
        fr.times.push(0.3);
        fr.kinds.push(SQUARE);
        fr.centers.push(box_view.centers[0]);
        fr.sizes.push(box_view.sizes[0]);
        fr.size_len.push(3);
        fr.world.push(false);
        fr.occluded.push(false);
        fr.partial.push(false);
        fr.map_sized.push(false);
        fr.mapped.push(f64::NAN);
        fr.offsets.push(4);
        let out = track_frames(&mut tracker(), &fr, SETTINGS).unwrap();
        assert_eq!(out.changed, vec![false, false, false, true]);
        assert_eq!((out.det_kinds[3], out.det_size_len[3]), (CIRCLE, 1));
        assert!((out.det_sizes[3][0] - 0.2).abs() < 1e-12);
        let none = FrameSettings {
            class_hits: 0,
            ..SETTINGS
        };
        assert_eq!(
            track_frames(&mut tracker(), &fr, none).unwrap().det_kinds[3],
            SQUARE
        );
    }

    #[test]
    fn rejects_bad_input_and_a_refused_frame_tracks_nothing() {
        let good = (CIRCLE, [2.0, 0.0], [0.2, 0.0, 0.0], false);
        let mut fr = frames(&[[0.0; 3]; 2], &[good]);
        fr.centers[1] = [f64::NAN, 0.0];
        let mut t = tracker();
        assert!(track_frames(&mut t, &fr, SETTINGS).is_err());
        assert!(t.tracks().is_empty());
        fr.offsets = vec![0, 2, 2];
        fr.centers[1] = [2.0, 0.0];
        assert!(track_frames(&mut t, &fr, SETTINGS).is_ok());
        fr.offsets = vec![0, 3];
        assert!(track_frames(&mut t, &fr, SETTINGS).is_err());
        let bad = FrameSettings {
            box_reference_side: f64::NAN,
            ..SETTINGS
        };
        assert!(track_frames(&mut tracker(), &frames(&[[0.0; 3]], &[good]), bad).is_err());
    }
}
