//! Times `TwoPassScene::fill` of a PLY into columns that are already in
//! memory (no page faults of fresh columns), best of a few rounds: the file
//! reads, the decode and the shift, without the allocation.
//!
//!     cargo run --release -p contextnet3d-core --example ply_profile -- FILE.ply [ROUNDS]
//!
//! With `RAYON_NUM_THREADS=1` and `perf stat -e task-clock` run for 1 and
//! for N rounds, the difference over N - 1 is the CPU time of one fill,
//! which a busy machine disturbs less than wall time.
use std::time::Instant;

use contextnet3d_core::scenes::{ColumnsMut, TwoPassScene};

fn main() {
    let mut args = std::env::args().skip(1);
    let path = std::path::PathBuf::from(args.next().expect("a PLY file"));
    let rounds: usize = args.next().map_or(15, |s| s.parse().expect("a number of rounds"));
    let shape = TwoPassScene::open(&path).unwrap().expect("a fixed-size binary PLY").shape();
    let n = shape.count;
    let mut xyz = vec![[1f32; 3]; n];
    let mut xy64 = vec![[1f64; 2]; n];
    let mut rgb = vec![[1u8; 3]; if shape.rgb { n } else { 0 }];
    let mut labels = vec![1u8; if shape.labels { n } else { 0 }];
    let mut best = f64::MAX;
    for _ in 0..rounds {
        let scene = TwoPassScene::open(&path).unwrap().unwrap();
        let start = Instant::now();
        let columns = ColumnsMut { xyz: &mut xyz, xy64: &mut xy64, rgb: shape.rgb.then_some(&mut rgb[..]), labels: shape.labels.then_some(&mut labels[..]) };
        std::hint::black_box(scene.fill(columns).unwrap());
        best = best.min(start.elapsed().as_secs_f64());
    }
    println!("{n} points: fill into warm columns, best of {rounds}: {:.1} ms", best * 1e3);
}
