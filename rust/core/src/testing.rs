//! Helpers shared by the unit tests of the core (compiled for `cargo test` only).

/// Knuth's 64-bit linear congruential generator: fixed-seed, dependency-free test inputs.
pub(crate) struct Lcg(pub(crate) u64);

impl Lcg {
    /// The next raw state.
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }

    /// Uniform in `[0, 1)` from the top 53 bits.
    pub(crate) fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// `n` points uniform in `[lo, lo + side)^2`.
    pub(crate) fn points(&mut self, n: usize, lo: f64, side: f64) -> Vec<[f64; 2]> {
        (0..n)
            .map(|_| [lo + self.unit() * side, lo + self.unit() * side])
            .collect()
    }
}
