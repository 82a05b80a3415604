//! Inputs shared by the criterion benches (each bench uses a part of it).
#![allow(dead_code)]

/// A fixed-seed 64-bit LCG (Knuth's constants): the same inputs on every run.
pub struct Rng(pub u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `(0, 1)`: safe under a logarithm.
    pub fn open_unit(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Normal with standard deviation `sigma` (Box-Muller on two open uniforms).
    pub fn normal(&mut self, sigma: f64) -> f64 {
        let (u, v) = (self.open_unit(), self.open_unit());
        sigma * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// `n` points uniform in the square `[0, side)^2`.
pub fn uniform(n: usize, side: f64, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = Rng(seed);
    (0..n)
        .map(|_| [rng.unit() * side, rng.unit() * side])
        .collect()
}
