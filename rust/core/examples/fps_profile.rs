use contextnet3d_core::sampling::farthest_point_sample;
use rand::{Rng, SeedableRng};
fn main() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let pts: Vec<[f32; 3]> = (0..4096).map(|_| [rng.random(), rng.random(), rng.random()]).collect();
    let t = std::time::Instant::now();
    for _ in 0..5 { std::hint::black_box(farthest_point_sample(&pts, 1024, 0).unwrap()); }
    println!("{:.3} ms", t.elapsed().as_secs_f64() * 1e3 / 5.0);
}
