//! Times `grid_blocks` on a synthetic 1 M-point room (12 x 9 x 3 m, mm grid,
//! random order) and prints a checksum of the output, so a change can be
//! checked to keep results bit-identical.
//!
//!     cargo run --release -p contextnet3d-core --example blocks_profile [points] [repeats] [threads]
use contextnet3d_core::blocks::{grid_blocks, BlockOptions, BlockPlan, Blocks, Features, Sampling};
use rand::{Rng, SeedableRng};

fn fnv(hash: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *hash = (*hash ^ u64::from(b)).wrapping_mul(0x100_0000_01b3);
    }
}

fn main() {
    let args: Vec<usize> = std::env::args().skip(1).map(|a| a.parse().expect("a number")).collect();
    let points = args.first().copied().unwrap_or(1_000_000);
    let repeats = args.get(1).copied().unwrap_or(10);
    if let Some(&threads) = args.get(2) {
        contextnet3d_core::parallel::set_num_threads(threads).unwrap();
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let size = [12.0f64, 9.0, 3.0];
    let xyz: Vec<[f32; 3]> = (0..points)
        .map(|_| std::array::from_fn(|a| ((rng.random::<f64>() * size[a] * 1000.0).round() / 1000.0) as f32))
        .collect();
    let rgb: Vec<[u8; 3]> = (0..points).map(|_| [rng.random(), rng.random(), rng.random()]).collect();
    let label: Vec<u8> = (0..points).map(|_| rng.random_range(0..13)).collect();
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    for (sampling, features) in [(Sampling::PointNet, Features::PointNet), (Sampling::NoReplacement, Features::Centered)] {
        let options = BlockOptions { stride: 0.5, sampling, features, ..Default::default() };
        let b = grid_blocks(&xyz, &rgb, &label, &options).unwrap();
        for f in &b.features {
            fnv(&mut hash, &f.to_le_bytes());
        }
        fnv(&mut hash, &b.labels);
        for i in &b.indices {
            fnv(&mut hash, &i.to_le_bytes());
        }
        for c in &b.counts {
            fnv(&mut hash, &c.to_le_bytes());
        }
        for o in &b.origins {
            fnv(&mut hash, &o[0].to_le_bytes());
            fnv(&mut hash, &o[1].to_le_bytes());
        }
    }
    println!("checksum {hash:016x}");
    let options = BlockOptions { stride: 0.5, sampling: Sampling::PointNet, ..Default::default() };
    // The two steps apart, into one output reused across runs (as a caller
    // that owns its buffers would), then the whole call with a fresh output.
    let (mut plans, mut fills, mut wholes) = (Vec::new(), Vec::new(), Vec::new());
    let mut output: Option<Blocks> = None;
    for _ in 0..repeats {
        let t = std::time::Instant::now();
        let plan = BlockPlan::new(&xyz, &rgb, &label, &options).unwrap();
        plans.push(t.elapsed().as_secs_f64() * 1e3);
        let out = output.get_or_insert_with(|| grid_blocks(&xyz, &rgb, &label, &options).unwrap());
        let t = std::time::Instant::now();
        plan.fill(&mut out.features, &mut out.labels, &mut out.indices).unwrap();
        fills.push(t.elapsed().as_secs_f64() * 1e3);
        let t = std::time::Instant::now();
        let b = grid_blocks(&xyz, &rgb, &label, &options).unwrap();
        std::hint::black_box(&b);
        drop(b);
        wholes.push(t.elapsed().as_secs_f64() * 1e3);
    }
    for (name, mut times) in [("bucketing (BlockPlan::new)", plans), ("sampling (fill, output reused)", fills), ("grid_blocks, fresh output", wholes)] {
        times.sort_by(f64::total_cmp);
        if !times.is_empty() {
            println!("{name}: {repeats} run(s), best {:.1} ms, median {:.1} ms", times[0], times[times.len() / 2]);
        }
    }
}
