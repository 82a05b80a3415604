//! The local map of SLAM: the keyframes' points, each kept in the robot frame with its world
//! pose, and the voxel-mean cloud of a run of consecutive keyframes (the local ICP target).
//!
//! World-frame points are computed once per keyframe and pose (lazily, again after
//! [`LocalMap::set_poses`]) with the same operations as `lidar2d.scan.transform_points`.

use crate::se2::transform;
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
}

/// The keyframes of a SLAM run; see the module docs.
#[derive(Debug, Clone)]
pub struct LocalMap {
    voxel: f64,
    keyframes: Vec<Keyframe>,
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
        });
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

    /// The world-frame clouds of keyframes `first..end`, in order.
    pub fn clouds(&mut self, first: usize, end: usize) -> Result<Vec<Cloud>> {
        if first > end || end > self.keyframes.len() {
            return Err(invalid!(
                "keyframes {first}..{end} out of range (have {})",
                self.keyframes.len()
            ));
        }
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
