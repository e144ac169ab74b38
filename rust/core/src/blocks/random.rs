//! Blocks at random places, for training: a fresh set of crops every epoch
//! instead of the same grid.
//!
//! Each block is centred on a scene point drawn uniformly (so blocks fall
//! where the points are, dense parts more often, as PointNet++ and later
//! S3DIS loaders crop); membership is the grid's rule, a closed square
//! `x0 <= x <= x0 + block` in both axes, z unbounded; a draw with fewer than
//! `min_points` points is drawn again, up to `attempts` times, after which
//! the fullest draw is kept (its count tells). Sampling and the 9 channels are
//! those of the grid's blocks. Block `k` draws from its own stream of the
//! seed, so results do not depend on the number of threads.

use rand::{Rng, RngCore};
use rayon::prelude::*;

use super::features::{check_output, par_block_rows, scene_extent, BlockWriter, CHANNELS};
use super::grid::{BlockOptions, Blocks};
use crate::error::{Error, Result};
use crate::parallel;
use crate::random;

/// Parameters of [`random_blocks`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomBlockOptions {
    /// Blocks to draw.
    pub count: usize,
    /// Block size, points a block, minimum points, sampling, features and
    /// seed as for the grid (its `stride` is not used).
    pub block: BlockOptions,
    /// Draws per block before the fullest is kept.
    pub attempts: usize,
}

impl RandomBlockOptions {
    pub fn validate(&self) -> Result<()> {
        self.block.validate()?;
        if self.attempts == 0 {
            return Err(Error::invalid("attempts must be at least 1, got 0"));
        }
        Ok(())
    }
}

/// Draws `options.count` blocks of a scene (xyz shifted to the origin).
pub fn random_blocks(xyz: &[[f32; 3]], rgb: &[[u8; 3]], label: &[u8], options: &RandomBlockOptions) -> Result<Blocks> {
    let rows = options.count * options.block.num_point;
    let mut blocks = Blocks {
        num_point: options.block.num_point,
        features: vec![0.0; rows * CHANNELS],
        labels: vec![0; rows],
        indices: vec![0; rows],
        ..Blocks::default()
    };
    (blocks.origins, blocks.counts) = random_blocks_into(xyz, rgb, label, options, &mut blocks.features, &mut blocks.labels, &mut blocks.indices)?;
    Ok(blocks)
}

/// [`random_blocks`] into caller-allocated rows (`count` x `num_point` x 9
/// features, `count` x `num_point` labels and indices); returns the origins
/// and counts.
pub fn random_blocks_into(
    xyz: &[[f32; 3]],
    rgb: &[[u8; 3]],
    label: &[u8],
    options: &RandomBlockOptions,
    features: &mut [f32],
    labels: &mut [u8],
    indices: &mut [i64],
) -> Result<(Vec<[f64; 2]>, Vec<i64>)> {
    options.validate()?;
    check_output(options.count, options.block.num_point, features, labels, indices)?;
    if options.count == 0 {
        scene_extent(xyz, rgb, label)?;
        return Ok((Vec::new(), Vec::new()));
    }
    let sampler = RandomBlockSampler::new(xyz, rgb, label, &options.block, options.attempts)?;
    sampler.draw_into(options.count, options.block.seed, features, labels, indices)
}

/// A scene made ready for drawing random blocks again and again (a fresh set
/// every epoch): its cell index and sampling records are built once here,
/// where [`random_blocks`] builds them on every call, and a draw gives
/// exactly what `random_blocks` gives for the same seed. It owns copies of
/// the scene's arrays (28 bytes a point), so it outlives them.
pub struct RandomBlockSampler {
    grid: PointGrid,
    writer: BlockWriter,
    points: usize,
    /// Size, points, minimum, sampling and features; `seed` is each draw's.
    block: BlockOptions,
    attempts: usize,
}

impl RandomBlockSampler {
    /// Indexes a scene (xyz shifted to the origin) for blocks of `block`'s
    /// size, points and sampling (its `stride` and `seed` are not used).
    pub fn new(xyz: &[[f32; 3]], rgb: &[[u8; 3]], label: &[u8], block: &BlockOptions, attempts: usize) -> Result<Self> {
        RandomBlockOptions { count: 0, block: *block, attempts }.validate()?;
        let maxima = scene_extent(xyz, rgb, label)?;
        Ok(RandomBlockSampler {
            grid: PointGrid::new(xyz, block.block_size, maxima),
            writer: BlockWriter::new(xyz, rgb, label, maxima, block.block_sampling())?,
            points: xyz.len(),
            block: *block,
            attempts,
        })
    }

    /// The number of points of the scene.
    pub fn len(&self) -> usize {
        self.points
    }

    pub fn is_empty(&self) -> bool {
        self.points == 0
    }

    /// The options every draw uses (`seed` as last constructed, unused).
    pub fn options(&self) -> &BlockOptions {
        &self.block
    }

    /// Draws `count` blocks from `seed`.
    pub fn draw(&self, count: usize, seed: u64) -> Result<Blocks> {
        let rows = count.checked_mul(self.block.num_point).filter(|&r| r.checked_mul(CHANNELS).is_some()).ok_or_else(|| {
            Error::invalid(format!("{count} blocks of {} points do not fit in memory", self.block.num_point))
        })?;
        let mut blocks = Blocks {
            num_point: self.block.num_point,
            features: vec![0.0; rows * CHANNELS],
            labels: vec![0; rows],
            indices: vec![0; rows],
            ..Blocks::default()
        };
        (blocks.origins, blocks.counts) = self.draw_into(count, seed, &mut blocks.features, &mut blocks.labels, &mut blocks.indices)?;
        Ok(blocks)
    }

    /// [`RandomBlockSampler::draw`] into caller-allocated rows; returns the
    /// origins and counts.
    pub fn draw_into(&self, count: usize, seed: u64, features: &mut [f32], labels: &mut [u8], indices: &mut [i64]) -> Result<(Vec<[f64; 2]>, Vec<i64>)> {
        let num_point = self.block.num_point;
        check_output(count, num_point, features, labels, indices)?;
        if count == 0 {
            return Ok((Vec::new(), Vec::new()));
        }
        if self.points == 0 {
            return Err(Error::invalid(format!("cannot draw {count} blocks from a scene without points")));
        }
        let (grid, writer, attempts, min_points) = (&self.grid, &self.writer, self.attempts, self.block.min_points);
        let half = self.block.block_size / 2.0;
        let drawn: Vec<([f64; 2], i64)> = parallel::install(|| {
            par_block_rows(num_point, features, labels, indices)
                .enumerate()
                .map_init(
                    || (Vec::new(), Vec::new(), Vec::new()),
                    |(inside, fullest, scratch), (k, rows)| -> Result<([f64; 2], i64)> {
                        let mut rng = random::generator(seed, k as u64);
                        let mut origin = [0.0; 2];
                        fullest.clear();
                        for _ in 0..attempts {
                            let centre = writer.point(rng.random_range(0..self.points));
                            let candidate = [f64::from(centre[0]) - half, f64::from(centre[1]) - half];
                            grid.members(candidate, inside);
                            if fullest.is_empty() || inside.len() > fullest.len() {
                                std::mem::swap(inside, fullest);
                                origin = candidate;
                            }
                            if fullest.len() >= min_points {
                                break;
                            }
                        }
                        writer.write(fullest, rng.next_u64(), origin, scratch, rows)?;
                        Ok((origin, fullest.len() as i64))
                    },
                )
                .collect::<Result<Vec<_>>>()
        })??;
        Ok(drawn.into_iter().unzip())
    }
}

/// The scene's points bucketed by square cells half a block wide, so a block's
/// candidates are the points of the few cells its square touches.
struct PointGrid {
    inverse_size: f64,
    block_size: f64,
    nx: usize,
    ny: usize,
    /// Cell `c`'s points are `points[starts[c]..starts[c + 1]]`, increasing.
    starts: Vec<u32>,
    points: Vec<u32>,
    /// Their x, y in the same order, so that testing a cell's candidates is
    /// a sequential read instead of one cache miss each.
    xy: Vec<[f32; 2]>,
}

impl PointGrid {
    /// Cells per axis are capped so that a huge scene with tiny blocks stays
    /// a small table; that only makes cells hold more candidates.
    const MAX_PER_AXIS: usize = 4096;

    fn new(xyz: &[[f32; 3]], block_size: f64, maxima: [f64; 3]) -> Self {
        let extent = maxima[0].max(maxima[1]).max(0.0);
        // Half a block: a block then touches 3 x 3 cells holding 2.25 times
        // its area in candidates (cells one block wide: 2 x 2 cells, 4 times).
        let size = (block_size / 2.0).max(extent / Self::MAX_PER_AXIS as f64);
        // Checked in float64 before the cast: at most MAX_PER_AXIS cells.
        let per_axis = |limit: f64| ((limit.max(0.0) / size).min(Self::MAX_PER_AXIS as f64) as usize + 1).min(Self::MAX_PER_AXIS);
        let mut grid = PointGrid {
            inverse_size: 1.0 / size,
            block_size,
            nx: per_axis(maxima[0]),
            ny: per_axis(maxima[1]),
            starts: Vec::new(),
            points: Vec::new(),
            xy: Vec::new(),
        };
        // A counting sort by cell, in point order.
        let cells: Vec<u32> = xyz.iter().map(|p| grid.cell(f64::from(p[0]), f64::from(p[1])) as u32).collect();
        let mut starts = vec![0u32; grid.nx * grid.ny + 1];
        for &c in &cells {
            starts[c as usize + 1] += 1;
        }
        for c in 1..starts.len() {
            starts[c] += starts[c - 1];
        }
        let mut cursor = starts.clone();
        let mut points = vec![0u32; xyz.len()];
        let mut xy = vec![[0.0f32; 2]; xyz.len()];
        for (i, &c) in cells.iter().enumerate() {
            let at = cursor[c as usize] as usize;
            points[at] = i as u32;
            xy[at] = [xyz[i][0], xyz[i][1]];
            cursor[c as usize] += 1;
        }
        grid.starts = starts;
        grid.points = points;
        grid.xy = xy;
        grid
    }

    /// The cell index along one axis: monotone in the coordinate (negative
    /// coordinates in the first cell, the saturating cast), which is all the
    /// candidate search needs; membership itself is decided exactly.
    fn axis(&self, v: f64, cells: usize) -> usize {
        ((v * self.inverse_size) as usize).min(cells - 1)
    }

    fn cell(&self, x: f64, y: f64) -> usize {
        self.axis(x, self.nx) * self.ny + self.axis(y, self.ny)
    }

    /// The points with `x0 <= x <= x0 + block_size` and the same in y, in
    /// increasing index order, into `out`.
    fn members(&self, origin: [f64; 2], out: &mut Vec<u32>) {
        out.clear();
        let [x0, y0] = origin;
        let (x1, y1) = (x0 + self.block_size, y0 + self.block_size);
        for i in self.axis(x0, self.nx)..=self.axis(x1, self.nx) {
            for j in self.axis(y0, self.ny)..=self.axis(y1, self.ny) {
                let c = i * self.ny + j;
                let run = self.starts[c] as usize..self.starts[c + 1] as usize;
                for (&point, &[x, y]) in self.points[run.clone()].iter().zip(&self.xy[run]) {
                    let (x, y) = (f64::from(x), f64::from(y));
                    if x0 <= x && x <= x1 && y0 <= y && y <= y1 {
                        out.push(point);
                    }
                }
            }
        }
        // Each cell's run is in index order; the runs of several cells are
        // merged by a sort.
        out.sort_unstable();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blocks::Features;

    /// A 6 x 4 m scene on a 2 cm lattice (many points on block edges), in a
    /// shuffled order so index order and space disagree.
    fn scene() -> (Vec<[f32; 3]>, Vec<[u8; 3]>, Vec<u8>) {
        let mut xyz = Vec::new();
        for i in 0..=300 {
            for j in 0..=200 {
                xyz.push([i as f32 * 0.02, j as f32 * 0.02, ((i * j) % 11) as f32 * 0.25]);
            }
        }
        let n = xyz.len();
        let order: Vec<usize> = (0..n).map(|k| (k * 7919) % n).collect();
        let xyz: Vec<[f32; 3]> = order.iter().map(|&k| xyz[k]).collect();
        let rgb = (0..n).map(|i| [(i % 256) as u8, (i / 256 % 256) as u8, 7]).collect();
        let label = (0..n).map(|i| (i % 13) as u8).collect();
        (xyz, rgb, label)
    }

    fn options(count: usize, seed: u64) -> RandomBlockOptions {
        RandomBlockOptions {
            count,
            block: BlockOptions { num_point: 256, seed, ..Default::default() },
            attempts: 16,
        }
    }

    /// The rule itself: every point tested against the block.
    fn members_by_scan(xyz: &[[f32; 3]], origin: [f64; 2], size: f64) -> Vec<i64> {
        (0..xyz.len() as i64)
            .filter(|&i| {
                let (x, y) = (f64::from(xyz[i as usize][0]), f64::from(xyz[i as usize][1]));
                origin[0] <= x && x <= origin[0] + size && origin[1] <= y && y <= origin[1] + size
            })
            .collect()
    }

    #[test]
    fn blocks_are_centred_on_room_points_and_hold_exactly_their_square() {
        let (xyz, rgb, label) = scene();
        for size in [1.0, 0.37, 2.5] {
            let mut opts = options(40, 3);
            opts.block.block_size = size;
            let blocks = random_blocks(&xyz, &rgb, &label, &opts).unwrap();
            assert_eq!((blocks.len(), blocks.features.len()), (40, 40 * 256 * CHANNELS));
            for b in 0..blocks.len() {
                let origin = blocks.origins[b];
                let centre = [origin[0] + size / 2.0, origin[1] + size / 2.0];
                assert!(xyz.iter().any(|p| f64::from(p[0]) == centre[0] && f64::from(p[1]) == centre[1]), "block {b} is not centred on a point");
                let inside = members_by_scan(&xyz, origin, size);
                assert_eq!(blocks.counts[b] as usize, inside.len(), "block {b}");
                assert!(blocks.indices[b * 256..(b + 1) * 256].iter().all(|i| inside.binary_search(i).is_ok()));
            }
        }
    }

    #[test]
    fn results_follow_the_seed_not_the_thread_count() {
        let (xyz, rgb, label) = scene();
        let opts = options(24, 11);
        let _pool = parallel::RESIZING.lock().unwrap_or_else(|e| e.into_inner());
        parallel::set_num_threads(1).unwrap();
        let one = random_blocks(&xyz, &rgb, &label, &opts).unwrap();
        parallel::set_num_threads(3).unwrap();
        let three = random_blocks(&xyz, &rgb, &label, &opts).unwrap();
        assert_eq!(one, three);
        let other = random_blocks(&xyz, &rgb, &label, &options(24, 12)).unwrap();
        assert_ne!(one.origins, other.origins);
    }

    #[test]
    fn sparse_draws_are_redrawn_and_the_fullest_is_kept_at_the_end() {
        let (xyz, rgb, label) = scene();
        // No 1 m block holds a million points: every block takes the fullest
        // of its draws, which is at least as full as its first.
        let mut opts = options(8, 5);
        opts.block.min_points = 1_000_000;
        let fullest = random_blocks(&xyz, &rgb, &label, &opts).unwrap();
        opts.attempts = 1;
        let first = random_blocks(&xyz, &rgb, &label, &opts).unwrap();
        assert!(fullest.counts.iter().zip(&first.counts).all(|(f, s)| f >= s));
        assert!(fullest.counts.iter().zip(&first.counts).any(|(f, s)| f > s));
    }

    #[test]
    fn features_are_the_grids_channels() {
        let (xyz, rgb, label) = scene();
        let mut opts = options(6, 2);
        opts.block.features = Features::Centered;
        let blocks = random_blocks(&xyz, &rgb, &label, &opts).unwrap();
        for b in 0..blocks.len() {
            for k in 0..256 {
                let i = blocks.indices[b * 256 + k] as usize;
                let f = &blocks.features[(b * 256 + k) * CHANNELS..(b * 256 + k + 1) * CHANNELS];
                assert_eq!(f[0], (f64::from(xyz[i][0]) - (blocks.origins[b][0] + 0.5)) as f32);
                assert_eq!(f[5], (f64::from(rgb[i][2]) / 255.0) as f32);
                assert_eq!(f[7], (f64::from(xyz[i][1]) / f64::from(4.0f32)) as f32);
                assert_eq!(blocks.labels[b * 256 + k], label[i]);
            }
        }
    }

    #[test]
    fn a_sampler_draws_what_random_blocks_draws_for_every_seed() {
        let (xyz, rgb, label) = scene();
        for features in [Features::PointNet, Features::Centered] {
            let mut opts = options(12, 0);
            opts.block.features = features;
            opts.block.min_points = 2000;
            let sampler = RandomBlockSampler::new(&xyz, &rgb, &label, &opts.block, opts.attempts).unwrap();
            for seed in [0, 1, 7, u64::MAX] {
                opts.block.seed = seed;
                assert_eq!(sampler.draw(12, seed).unwrap(), random_blocks(&xyz, &rgb, &label, &opts).unwrap(), "seed {seed}");
            }
            assert!(sampler.draw(0, 3).unwrap().is_empty());
        }
        let empty = RandomBlockSampler::new(&[], &[], &[], &BlockOptions::default(), 4).unwrap();
        assert!(empty.draw(0, 0).unwrap().is_empty());
        assert!(empty.draw(1, 0).unwrap_err().to_string().contains("without points"));
        assert!(RandomBlockSampler::new(&xyz, &rgb, &label, &BlockOptions::default(), 0).is_err());
    }

    #[test]
    fn bad_requests_are_refused() {
        let (xyz, rgb, label) = scene();
        assert!(random_blocks(&[], &[], &[], &options(1, 0)).unwrap_err().to_string().contains("without points"));
        assert!(random_blocks(&[], &[], &[], &options(0, 0)).unwrap().is_empty());
        let mut opts = options(1, 0);
        opts.attempts = 0;
        assert!(random_blocks(&xyz, &rgb, &label, &opts).is_err());
        let mut short = vec![0.0; 10];
        assert!(random_blocks_into(&xyz, &rgb, &label, &options(1, 0), &mut short, &mut [0; 256], &mut [0; 256]).is_err());
    }
}
