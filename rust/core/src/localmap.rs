//! The local map of SLAM: the keyframes' points, each kept in the robot frame with its world
//! pose, and the voxel-mean cloud of a run of consecutive keyframes (the local ICP target).
//!
//! World-frame points are computed once per keyframe and pose (lazily, again after
//! [`LocalMap::set_poses`]) with the same operations as `lidar2d.scan.transform_points`;
//! the ICP target of a run of keyframes is kept until the keyframes change or move.

use crate::icp::{Target, NORMAL_NEIGHBORS};
use crate::se2::{compose, transform};
use crate::visibility::RangeView;
use crate::voxel::voxel_mean;
use crate::{invalid, Result};
use std::sync::Arc;

/// A keyframe's points in the world frame (shared, not copied, by [`LocalMap::clouds`]).
pub type Cloud = Arc<Vec<[f64; 2]>>;

#[derive(Debug, Clone)]
struct Keyframe {
    /// Robot-frame points (m).
    robot: Vec<[f64; 2]>,
    /// World-frame robot pose `(x, y, theta)`.
    pose: [f64; 3],
    /// `robot` mapped by `pose`, once asked for.
    world: Option<Cloud>,
    /// The free space its scan saw, and the sensor's pose in the robot frame.
    view: Option<(RangeView, [f64; 3])>,
}

/// The keyframes of a SLAM run; see the module docs.
#[derive(Debug, Clone)]
pub struct LocalMap {
    voxel: f64,
    keyframes: Vec<Keyframe>,
    /// The last [`LocalMap::target`] built and its keyframes `first..end`; dropped when a
    /// keyframe is added, loses points or moves.
    target: Option<(usize, usize, Arc<Target>)>,
}

impl LocalMap {
    /// An empty map whose built clouds keep one mean point per `voxel` m square.
    pub fn new(voxel: f64) -> Result<Self> {
        if !(voxel > 0.0 && voxel.is_finite()) {
            return Err(invalid!("voxel size must be > 0 m, got {voxel}"));
        }
        Ok(LocalMap {
            voxel,
            keyframes: Vec::new(),
            target: None,
        })
    }

    /// Voxel size (m).
    pub fn voxel(&self) -> f64 {
        self.voxel
    }

    /// Number of keyframes.
    pub fn len(&self) -> usize {
        self.keyframes.len()
    }

    /// True without keyframes.
    pub fn is_empty(&self) -> bool {
        self.keyframes.is_empty()
    }

    /// Appends a keyframe: its robot-frame points (m) and world pose; all finite.
    pub fn push(&mut self, robot: Vec<[f64; 2]>, pose: [f64; 3]) -> Result<()> {
        check_pose(&pose)?;
        if let Some(i) = robot
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(invalid!("points[{i}] is not finite"));
        }
        self.keyframes.push(Keyframe {
            robot,
            pose,
            world: None,
            view: None,
        });
        self.target = None;
        Ok(())
    }

    /// The world pose of the last keyframe, `None` without keyframes.
    pub fn last_pose(&self) -> Option<[f64; 3]> {
        self.keyframes.last().map(|kf| kf.pose)
    }

    /// The local map of keyframes `first..end` as an ICP target: the voxel means of their
    /// world points (see [`voxel_means`]), built once until the keyframes change.
    pub fn target(&mut self, first: usize, end: usize) -> Result<Arc<Target>> {
        if let Some((f, e, t)) = &self.target {
            if (*f, *e) == (first, end) {
                return Ok(t.clone());
            }
        }
        let means = voxel_means(&self.clouds(first, end)?, self.voxel)?;
        let t = Arc::new(Target::new(&means, NORMAL_NEIGHBORS)?);
        self.target = Some((first, end, t.clone()));
        Ok(t)
    }

    /// Attaches to keyframe `k` the free space its scan saw (`view`), taken by a sensor at
    /// `mount` (robot frame).
    pub fn set_view(&mut self, k: usize, view: RangeView, mount: [f64; 3]) -> Result<()> {
        check_pose(&mount)?;
        let n = self.keyframes.len();
        let kf = self
            .keyframes
            .get_mut(k)
            .ok_or_else(|| invalid!("keyframe {k} out of range (have {n})"))?;
        kf.view = Some((view, mount));
        Ok(())
    }

    /// Per world point: some keyframe of `first..end` saw through it by more than `margin`
    /// m (see [`RangeView::sees_through`]); keyframes without a view see nothing.
    pub fn seen_through(
        &self,
        first: usize,
        end: usize,
        points: &[[f64; 2]],
        margin: f64,
    ) -> Result<Vec<bool>> {
        self.check_range(first, end)?;
        let mut flags = vec![false; points.len()];
        for kf in &self.keyframes[first..end] {
            if let Some((view, mount)) = &kf.view {
                view.mark_seen_through(compose(kf.pose, *mount), points, margin, &mut flags)?;
            }
        }
        Ok(flags)
    }

    /// Removes from the keyframes of `first..end` (but `k`) the points keyframe `k` saw
    /// through by more than `margin` m: they have moved since. Returns, per keyframe that
    /// lost points, its index and one flag per point it had (true: removed).
    pub fn clear_seen_by(
        &mut self,
        k: usize,
        first: usize,
        end: usize,
        margin: f64,
    ) -> Result<Vec<(usize, Vec<bool>)>> {
        self.check_range(first, end)?;
        let n = self.keyframes.len();
        let kf = self
            .keyframes
            .get(k)
            .ok_or_else(|| invalid!("keyframe {k} out of range (have {n})"))?;
        let Some((view, mount)) = kf.view.clone() else {
            return Ok(Vec::new());
        };
        let sensor = compose(kf.pose, mount);
        let mut removed = Vec::new();
        for j in (first..end).filter(|&j| j != k) {
            let cloud = self.world(j)?;
            let gone = view.seen_through(sensor, &cloud, margin)?;
            if gone.iter().any(|&g| g) {
                let keep: Vec<bool> = gone.iter().map(|g| !g).collect();
                self.retain(j, &keep)?;
                removed.push((j, gone));
            }
        }
        Ok(removed)
    }

    fn check_range(&self, first: usize, end: usize) -> Result<()> {
        if first > end || end > self.keyframes.len() {
            return Err(invalid!(
                "keyframes {first}..{end} out of range (have {})",
                self.keyframes.len()
            ));
        }
        Ok(())
    }

    /// Replaces every keyframe's pose (e.g. after a pose-graph optimisation), one per
    /// keyframe in order; world points are recomputed when next asked for.
    pub fn set_poses(&mut self, poses: &[[f64; 3]]) -> Result<()> {
        if poses.len() != self.keyframes.len() {
            return Err(invalid!(
                "expected {} poses (one per keyframe), got {}",
                self.keyframes.len(),
                poses.len()
            ));
        }
        if let Some(p) = poses.iter().find(|p| check_pose(p).is_err()) {
            return Err(invalid!("poses must be finite, got {p:?}"));
        }
        for (kf, &pose) in self.keyframes.iter_mut().zip(poses) {
            kf.pose = pose;
            kf.world = None;
        }
        self.target = None;
        Ok(())
    }

    /// Keyframe `k`'s points in the world frame.
    pub fn world(&mut self, k: usize) -> Result<Cloud> {
        let n = self.keyframes.len();
        let kf = self
            .keyframes
            .get_mut(k)
            .ok_or_else(|| invalid!("keyframe {k} out of range (have {n})"))?;
        Ok(kf
            .world
            .get_or_insert_with(|| Arc::new(transform(kf.pose, &kf.robot)))
            .clone())
    }

    /// Keeps only keyframe `k`'s points whose `keep` flag is set (one flag per point, in
    /// order): points found to belong to something that moved leave the map.
    pub fn retain(&mut self, k: usize, keep: &[bool]) -> Result<()> {
        let n = self.keyframes.len();
        let kf = self
            .keyframes
            .get_mut(k)
            .ok_or_else(|| invalid!("keyframe {k} out of range (have {n})"))?;
        if keep.len() != kf.robot.len() {
            return Err(invalid!(
                "keep must have one flag per point of keyframe {k} ({}), got {}",
                kf.robot.len(),
                keep.len()
            ));
        }
        let mut flags = keep.iter();
        kf.robot.retain(|_| *flags.next().unwrap_or(&false));
        kf.world = None;
        self.target = None;
        Ok(())
    }

    /// The world-frame clouds of keyframes `first..end`, in order.
    pub fn clouds(&mut self, first: usize, end: usize) -> Result<Vec<Cloud>> {
        self.check_range(first, end)?;
        (first..end).map(|k| self.world(k)).collect()
    }
}

/// The voxel means (`size` m squares) of the clouds taken together, in order: the
/// [`voxel_mean`] of their concatenation.
pub fn voxel_means(clouds: &[Cloud], size: f64) -> Result<Vec<[f64; 2]>> {
    let all: Vec<[f64; 2]> = clouds.iter().flat_map(|c| c.iter().copied()).collect();
    voxel_mean(&all, size)
}

fn check_pose(p: &[f64; 3]) -> Result<()> {
    if p.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(invalid!("pose must be finite, got {p:?}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(n: usize) -> Vec<[f64; 2]> {
        (0..n)
            .flat_map(|i| {
                let t = i as f64 / n as f64 * 4.0 - 2.0;
                [[t, -2.0], [t, 2.0], [-2.0, t], [2.0, t]]
            })
            .collect()
    }

    #[test]
    fn clouds_follow_poses_and_voxel_means_match_voxel_mean() {
        let mut map = LocalMap::new(0.05).unwrap();
        let poses = [[0.0, 0.0, 0.0], [0.3, -0.1, 0.2], [0.5, 0.2, -0.4]];
        for p in poses {
            map.push(square(100), p).unwrap();
        }
        let clouds = map.clouds(1, 3).unwrap();
        assert_eq!(clouds.len(), 2);
        assert_eq!(*clouds[0], transform(poses[1], &square(100)));
        let means = voxel_means(&clouds, 0.05).unwrap();
        let all: Vec<[f64; 2]> = clouds.iter().flat_map(|c| c.iter().copied()).collect();
        assert_eq!(means, voxel_mean(&all, 0.05).unwrap());
        // New poses move the clouds.
        let moved = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        map.set_poses(&moved).unwrap();
        assert_eq!(*map.world(2).unwrap(), transform(moved[2], &square(100)));
        let c = map.world(0).unwrap();
        assert!((c[0][0] - (square(100)[0][0] + 1.0)).abs() < 1e-12);
    }

    #[test]
    fn retain_drops_the_flagged_points() {
        let mut map = LocalMap::new(0.05).unwrap();
        map.push(vec![[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]], [0.0, 1.0, 0.0])
            .unwrap();
        let _ = map.world(0).unwrap();
        map.retain(0, &[true, false, true]).unwrap();
        assert_eq!(*map.world(0).unwrap(), vec![[1.0, 1.0], [3.0, 1.0]]);
        assert!(map.retain(0, &[true]).is_err());
        assert!(map.retain(1, &[]).is_err());
    }

    #[test]
    fn views_find_and_clear_what_moved() {
        // Keyframe 0 sees a wall 4 m ahead and a walker 2 m ahead (beams near 0 rad);
        // keyframe 1, from the same place, sees the wall through the walker's old place.
        let angles: Vec<f64> = (0..360)
            .map(|i| -std::f64::consts::PI + i as f64 * std::f64::consts::TAU / 360.0)
            .collect();
        let walker = |a: f64| a.abs() < 0.05;
        let r0: Vec<f64> = angles
            .iter()
            .map(|&a| if walker(a) { 2.0 } else { 4.0 })
            .collect();
        let r1 = vec![4.0; angles.len()];
        let cloud = |r: &[f64]| -> Vec<[f64; 2]> {
            angles
                .iter()
                .zip(r)
                .map(|(a, r)| [r * a.cos(), r * a.sin()])
                .collect()
        };
        let mut map = LocalMap::new(0.05).unwrap();
        for (k, r) in [&r0, &r1].into_iter().enumerate() {
            map.push(cloud(r), [0.0; 3]).unwrap();
            let view = RangeView::new(&angles, r, 1).unwrap();
            map.set_view(k, view, [0.0; 3]).unwrap();
        }
        // A new walker point at 1 m where both saw free space; the wall is not free.
        let flags = map
            .seen_through(0, 2, &[[1.0, 0.0], [4.0, 0.5]], 0.2)
            .unwrap();
        assert_eq!(flags, vec![true, false]);
        // Keyframe 1's free space clears the walker's points out of keyframe 0.
        let removed = map.clear_seen_by(1, 0, 2, 0.2).unwrap();
        assert_eq!(removed.len(), 1);
        let (j, gone) = &removed[0];
        assert_eq!(*j, 0);
        let walker_beams: Vec<bool> = angles.iter().map(|&a| walker(a)).collect();
        assert_eq!(*gone, walker_beams);
        assert_eq!(map.world(0).unwrap().len(), angles.len() - 5);
        assert!(map.clear_seen_by(2, 0, 2, 0.2).is_err());
        assert!(map.seen_through(1, 3, &[], 0.2).is_err());
    }

    #[test]
    fn bad_input_and_empty() {
        assert!(LocalMap::new(0.0).is_err());
        assert!(LocalMap::new(f64::NAN).is_err());
        let mut map = LocalMap::new(0.1).unwrap();
        assert!(map.push(vec![[f64::NAN, 0.0]], [0.0; 3]).is_err());
        assert!(map
            .push(vec![[0.0, 0.0]], [0.0, f64::INFINITY, 0.0])
            .is_err());
        map.push(Vec::new(), [0.0; 3]).unwrap();
        assert!(map.clouds(0, 2).is_err());
        assert!(map.clouds(1, 0).is_err());
        assert!(map.set_poses(&[]).is_err());
        assert!(map.set_poses(&[[f64::NAN, 0.0, 0.0]]).is_err());
        assert!(voxel_means(&map.clouds(0, 1).unwrap(), 0.1)
            .unwrap()
            .is_empty());
    }
}
