use lidar2d_core::cluster::{euclidean_clusters, SizeLimits};
use std::time::Instant;
fn uniform(n: usize, side: f64) -> Vec<[f64; 2]> {
    let mut s = 42u64;
    let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 11) as f64 / (1u64 << 53) as f64 * side };
    (0..n).map(|_| [next(), next()]).collect()
}
fn main() {
    let pts = uniform(100_000, 100.0);
    let mut best = f64::MAX;
    for _ in 0..30 { let t = Instant::now(); let l = euclidean_clusters(&pts, 0.3, SizeLimits::default()).unwrap(); std::hint::black_box(l); best = best.min(t.elapsed().as_secs_f64()); }
    println!("best {:.3} ms", best * 1e3);
}
