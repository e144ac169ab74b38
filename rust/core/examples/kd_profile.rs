use contextnet3d_core::kd_order::kd_order;
use rand::{Rng, SeedableRng};
fn main() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let pts: Vec<[f32; 3]> = (0..4096).map(|_| [rng.random(), rng.random(), rng.random()]).collect();
    let mut best = f64::MAX;
    for _ in 0..200 {
        let t = std::time::Instant::now();
        let o = kd_order(&pts).unwrap();
        std::hint::black_box(o);
        best = best.min(t.elapsed().as_secs_f64());
    }
    println!("{:.4} ms", best * 1e3);
}
