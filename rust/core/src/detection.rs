//! What classification produces: one [`Detection`] per cluster, whichever the classifier.

/// The class of a detection, in the order of `lidar2d.perception.classify.KINDS`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A wall (straight runs, corners, polylines).
    Wall = 0,
    /// A box ("square" in the paper's words).
    Square = 1,
    /// A circle (a pole, a pedestrian's legs or body).
    Circle = 2,
    /// A cluster without points.
    Empty = 3,
}

/// One classified cluster, whichever the classifier.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// The class.
    pub kind: Kind,
    /// Centre (m), NaN when empty: wall segment midpoint, box centre, circle centre.
    pub center: [f64; 2],
    /// Wall `(length)`, box `(width, height, angle)`, circle `(radius)`; zeros after `n_size`.
    pub size: [f64; 3],
    /// Entries of `size` in use.
    pub n_size: usize,
    /// RMS residual (m) of the chosen shape (0 when nothing is fitted).
    pub residual: f64,
    /// Direction (rad) of a wall or of a box's first side, NaN for circles.
    pub angle: f64,
    /// Points in the cluster.
    pub n_points: usize,
    /// An end of the outline is hidden behind something closer (fewer than two free ends).
    pub occluded: bool,
    /// The classifier's own figure: the fitted rectangle's faces seen (1 or 2) for the fit,
    /// eq. 21's total angle for the paper's Algorithm 1.
    pub extra: f64,
}
