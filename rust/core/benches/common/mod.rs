//! Inputs shared by the criterion benches.

/// `n` points uniform in the square `[0, side)^2`, from a fixed-seed LCG (reproducible runs).
pub fn uniform(n: usize, side: f64, seed: u64) -> Vec<[f64; 2]> {
    let mut s = seed;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 * side
    };
    (0..n).map(|_| [next(), next()]).collect()
}
