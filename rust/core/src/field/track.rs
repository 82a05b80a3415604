//! One tracking step: align the scan from each motion guess in turn, and keep the first
//! alignment that fits the map near its guess. In one call, because it runs for every scan.

use super::{check, fit, Agreement, CheckConfig, DistanceField, Fit, FitConfig};
use crate::{invalid, Result};

/// Settings of [`track`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackConfig {
    /// The alignment.
    pub fit: FitConfig,
    /// The checks.
    pub check: CheckConfig,
    /// A fit needs at least this agreement...
    pub min_agreement: f64,
    /// ...at most this contradiction...
    pub max_contradiction: f64,
    /// ...and must lie within this distance (m) and turn (rad) of its guess: farther, it
    /// slid into another place.
    pub window: [f64; 2],
}

/// The result of [`track`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracked {
    /// The index of the guess whose fit was kept, `None` when none fits.
    pub accepted: Option<usize>,
    /// The kept fit, or the last one tried.
    pub fit: Fit,
    /// Its agreement with the map.
    pub agreement: Agreement,
}

impl TrackConfig {
    /// Whether `fit` (with `agreement`) is kept for `guess`.
    pub fn accepts(&self, guess: [f64; 3], fit: &Fit, agreement: &Agreement) -> bool {
        let (dx, dy) = (fit.pose[0] - guess[0], fit.pose[1] - guess[1]);
        let turn = (fit.pose[2] - guess[2] + std::f64::consts::PI)
            .rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        agreement.agreement >= self.min_agreement
            && agreement.contradiction <= self.max_contradiction
            && dx.hypot(dy) <= self.window[0]
            && turn.abs() <= self.window[1]
    }
}

/// Aligns `points` (robot frame, m; beams from `origin`, robot frame) from each of `guesses`
/// (field frame) in order and keeps the first fit that [`TrackConfig::accepts`].
pub fn track(
    field: &DistanceField,
    points: &[[f64; 2]],
    origin: [f64; 2],
    guesses: &[[f64; 3]],
    config: &TrackConfig,
) -> Result<Tracked> {
    if guesses.is_empty() {
        return Err(invalid!("track needs at least one guess"));
    }
    let mut last = None;
    for (k, &guess) in guesses.iter().enumerate() {
        let f = fit(field, points, guess, &config.fit)?;
        let a = check(field, points, origin, f.pose, &config.check)?;
        if config.accepts(guess, &f, &a) {
            return Ok(Tracked {
                accepted: Some(k),
                fit: f,
                agreement: a,
            });
        }
        last = Some((f, a));
    }
    let (fit, agreement) = last.expect("at least one guess");
    Ok(Tracked {
        accepted: None,
        fit,
        agreement,
    })
}

#[cfg(test)]
mod tests {
    use super::super::tests::room;
    use super::*;

    #[test]
    fn the_first_guess_that_fits_is_kept() {
        let (field, surface) = room();
        let truth = [-2.0, -1.5, 0.2];
        let scan = crate::se2::to_frame(truth, &surface);
        let config = TrackConfig {
            fit: FitConfig::default(),
            // The whole room's surface is no real scan: no beam is checked.
            check: CheckConfig {
                inlier_distance: 0.1,
                ray_tolerance: 100.0,
            },
            min_agreement: 0.5,
            max_contradiction: 0.2,
            window: [1.0, 0.5],
        };
        // A guess 3 m off fits nothing near it; the second is close.
        let far = [1.0, 1.5, 0.2];
        let near = [-1.9, -1.55, 0.25];
        let t = track(&field, &scan, [0.0, 0.0], &[far, near], &config).unwrap();
        assert_eq!(t.accepted, Some(1));
        assert!((t.fit.pose[0] - truth[0]).abs() < 0.01 && (t.fit.pose[1] - truth[1]).abs() < 0.01);
        let t = track(&field, &scan, [0.0, 0.0], &[far], &config).unwrap();
        assert_eq!(t.accepted, None);
        assert!(track(&field, &scan, [0.0, 0.0], &[], &config).is_err());
    }
}
