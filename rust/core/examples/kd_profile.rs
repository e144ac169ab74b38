//! Times `kd_order` on one cloud at a time (one thread), best of many runs:
//! 4096 uniform random points (no ties) and 4096 points of a 1 m block
//! rounded to millimetres, S3DIS's precision (ties on every axis, so the
//! tie-break by the other coordinates has work to do), and 4096 points of a
//! floor (z = 0 for all: the worst case, one run of ties the size of the
//! cloud).
//!
//!     cargo run --release -p contextnet3d-core --example kd_profile
use contextnet3d_core::kd_order::kd_order;
use rand::{Rng, SeedableRng};

fn best_ms(points: &[[f32; 3]], runs: usize) -> f64 {
    let mut best = f64::MAX;
    for _ in 0..runs {
        let t = std::time::Instant::now();
        let o = kd_order(points).unwrap();
        std::hint::black_box(o);
        best = best.min(t.elapsed().as_secs_f64());
    }
    best * 1e3
}

fn main() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let uniform: Vec<[f32; 3]> = (0..4096).map(|_| [rng.random(), rng.random(), rng.random()]).collect();
    let millimetre = |v: f32| (v * 1000.0).round() / 1000.0;
    let rounded: Vec<[f32; 3]> = (0..4096)
        .map(|_| [millimetre(rng.random()), millimetre(rng.random()), millimetre(rng.random::<f32>() * 0.3)])
        .collect();
    let floor: Vec<[f32; 3]> = rounded.iter().map(|p| [p[0], p[1], 0.0]).collect();
    println!("uniform 4096:    {:.4} ms", best_ms(&uniform, 400));
    println!("millimetre 4096: {:.4} ms", best_ms(&rounded, 400));
    println!("floor 4096:      {:.4} ms", best_ms(&floor, 400));
}
