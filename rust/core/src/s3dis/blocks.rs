//! Cutting a room into fixed-size training blocks (PointNet's `room2blocks`).
//!
//! The grid, membership and dropping rules are PointNet's (see
//! docs/reference-semantics.md); the split is one pass of bucketing: every
//! point is dealt to the few cells whose closed square contains it (at most
//! ⌈block/stride⌉+1 per axis), by a counting sort, instead of testing every
//! point against every block. Blocks are then sampled and featurised in
//! parallel, each with its own random stream, so results do not depend on the
//! number of threads.

use std::str::FromStr;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::parallel;
use crate::sampling::{resample, ResampleMode};

/// Channels per point of a block's features.
pub const CHANNELS: usize = 9;

/// How a block of `count` points is brought to `num_point`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sampling {
    /// Distinct points when the block has enough; otherwise every point, then
    /// copies spread evenly. No point is over-represented by chance.
    NoReplacement,
    /// PointNet's `sample_data`: with replacement when the block has more than
    /// `num_point`, all points plus random duplicates when it has fewer.
    PointNet,
}

impl Sampling {
    pub fn as_str(self) -> &'static str {
        match self {
            Sampling::NoReplacement => "no-replacement",
            Sampling::PointNet => "pointnet",
        }
    }

    fn mode(self) -> ResampleMode {
        match self {
            Sampling::NoReplacement => ResampleMode::NoReplacement,
            Sampling::PointNet => ResampleMode::PointNet,
        }
    }
}

impl FromStr for Sampling {
    type Err = Error;

    fn from_str(text: &str) -> Result<Self> {
        match text {
            "no-replacement" => Ok(Sampling::NoReplacement),
            "pointnet" => Ok(Sampling::PointNet),
            other => Err(Error::invalid(format!(
                "unknown sampling {other:?}; use \"no-replacement\" or \"pointnet\""
            ))),
        }
    }
}

/// The 9 channels of a block point. Both layouts are
/// `[cx, cy, z, r, g, b, x/max_x, y/max_y, z/max_z]` with colour in [0, 1] and
/// the room's maxima; they differ in the centre of `cx, cy`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Features {
    /// PointNet's: `x - (min_x + block/2)` with `min_x` the minimum over the
    /// block's *sampled* points, so the same block can shift with the seed.
    PointNet,
    /// `x - (x0 + block/2)`: centred on the block's geometric centre, which
    /// depends only on the grid; points lie in [-block/2, block/2].
    Centered,
}

impl Features {
    pub fn as_str(self) -> &'static str {
        match self {
            Features::PointNet => "pointnet",
            Features::Centered => "centered",
        }
    }
}

impl FromStr for Features {
    type Err = Error;

    fn from_str(text: &str) -> Result<Self> {
        match text {
            "pointnet" => Ok(Features::PointNet),
            "centered" => Ok(Features::Centered),
            other => Err(Error::invalid(format!(
                "unknown features {other:?}; use \"pointnet\" or \"centered\""
            ))),
        }
    }
}

/// Parameters of [`room_blocks`]; the defaults are PointNet's training ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockOptions {
    pub block_size: f64,
    pub stride: f64,
    pub num_point: usize,
    /// Blocks with fewer points than this are dropped.
    pub min_points: usize,
    pub sampling: Sampling,
    pub features: Features,
    pub seed: u64,
}

impl Default for BlockOptions {
    fn default() -> Self {
        BlockOptions {
            block_size: 1.0,
            stride: 1.0,
            num_point: 4096,
            min_points: 100,
            sampling: Sampling::NoReplacement,
            features: Features::PointNet,
            seed: 0,
        }
    }
}

impl BlockOptions {
    pub fn validate(&self) -> Result<()> {
        if !(self.block_size.is_finite() && self.block_size > 0.0) {
            return Err(Error::invalid(format!("block_size must be a positive number of metres, got {}", self.block_size)));
        }
        if !(self.stride.is_finite() && self.stride > 0.0) {
            return Err(Error::invalid(format!("stride must be a positive number of metres, got {}", self.stride)));
        }
        if self.num_point == 0 {
            return Err(Error::invalid("num_point must be at least 1, got 0"));
        }
        Ok(())
    }
}

/// The blocks of a room. `B` blocks of `num_point` points each, row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Blocks {
    pub num_point: usize,
    /// (B, num_point, 9) float32.
    pub features: Vec<f32>,
    /// (B, num_point) class labels.
    pub labels: Vec<u8>,
    /// (B, num_point) indices into the room's points.
    pub indices: Vec<i64>,
    /// (B,) block origins (x0, y0) in the room's shifted frame.
    pub origins: Vec<[f64; 2]>,
    /// (B,) points inside each block before sampling.
    pub counts: Vec<i64>,
}

impl Blocks {
    pub fn len(&self) -> usize {
        self.origins.len()
    }

    pub fn is_empty(&self) -> bool {
        self.origins.is_empty()
    }
}

/// Blocks per axis: PointNet's `ceil((limit - block) / stride) + 1`, at least 1
/// (PointNet's formula gives 0 for a room narrower than `block - stride`).
pub fn blocks_per_axis(limit: f64, block_size: f64, stride: f64) -> usize {
    let n = -(floor(-((limit - block_size) / stride)) as f64) + 1.0;
    if n.is_finite() && n >= 1.0 {
        n as usize
    } else {
        1
    }
}

/// `floor(t)` without a libm call (baseline x86-64 has no rounding
/// instruction); exact for |t| < 2^62.
#[inline]
fn floor(t: f64) -> i64 {
    let truncated = t as i64;
    if (truncated as f64) > t {
        truncated - 1
    } else {
        truncated
    }
}

/// The cells `k` along one axis with `k*stride <= v <= k*stride + block`,
/// as an inclusive range (`low > high` when there is none).
#[inline]
fn cells_containing(v: f64, block_size: f64, stride: f64, inverse_stride: f64, cells: usize) -> (usize, usize) {
    // The closed-form range, widened by one on each side and then checked
    // with exactly the comparisons of the rule, so rounding cannot move a
    // boundary point in or out.
    let last = cells as i64 - 1;
    let inside = |k: i64| {
        let origin = k as f64 * stride;
        origin <= v && v <= origin + block_size
    };
    let mut low = (-floor(-((v - block_size) * inverse_stride))).clamp(0, last);
    let mut high = floor(v * inverse_stride).clamp(0, last);
    if low > 0 && inside(low - 1) {
        low -= 1;
    }
    if high < last && inside(high + 1) {
        high += 1;
    }
    while low <= high && !inside(low) {
        low += 1;
    }
    while high >= low && !inside(high) {
        high -= 1;
    }
    if low > high {
        return (1, 0);
    }
    (low as usize, high as usize)
}

/// A well-mixed 64-bit value (splitmix64), to give every block its own seed.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The seed of the block in grid cell `cell` (`i * ny + j`).
pub fn block_seed(seed: u64, cell: usize) -> u64 {
    mix(seed ^ mix(cell as u64))
}

/// Cuts a room (xyz shifted to the origin) into blocks.
pub fn room_blocks(xyz: &[[f32; 3]], rgb: &[[u8; 3]], label: &[u8], options: &BlockOptions) -> Result<Blocks> {
    options.validate()?;
    if rgb.len() != xyz.len() || label.len() != xyz.len() {
        return Err(Error::invalid(format!(
            "xyz, rgb and label must hold the same number of points, got {}, {} and {}",
            xyz.len(),
            rgb.len(),
            label.len()
        )));
    }
    if let Some(bad) = xyz.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        return Err(Error::invalid(format!("xyz[{bad}] = {:?} is not finite", xyz[bad])));
    }
    let num_point = options.num_point;
    if xyz.is_empty() {
        return Ok(Blocks { num_point, ..Blocks::default() });
    }
    let mut maxima = [f64::NEG_INFINITY; 3];
    for p in xyz {
        for axis in 0..3 {
            // Plain comparisons: the points are finite (checked above), and
            // f64::max's NaN handling costs a branch per value.
            let v = f64::from(p[axis]);
            if v > maxima[axis] {
                maxima[axis] = v;
            }
        }
    }
    let (block_size, stride) = (options.block_size, options.stride);
    let nx = blocks_per_axis(maxima[0], block_size, stride);
    let ny = blocks_per_axis(maxima[1], block_size, stride);
    let cells = nx.checked_mul(ny).filter(|&c| c <= 1 << 32).ok_or_else(|| {
        Error::invalid(format!(
            "a {nx} x {ny} grid of blocks is too large; is the room in metres and shifted to the origin?"
        ))
    })?;

    // A parallel counting sort of (point, cell) memberships: the points are
    // cut into chunks; each chunk counts its memberships per cell, prefix
    // sums over (cell, chunk) give every chunk its own run inside each
    // cell's list, and the chunks fill their runs in point order. So every
    // block's members come out in increasing index order, whatever the
    // number of threads, without storing per-point ranges.
    let inverse_stride = 1.0 / stride;
    if nx > usize::from(u16::MAX) || ny > usize::from(u16::MAX) {
        return Err(Error::invalid(format!(
            "a {nx} x {ny} grid of blocks is too large (at most 65535 per axis); is the room in metres?"
        )));
    }
    // Each point's cell range [xl, xh] x [yl, yh], packed into a u64 once
    // (the arithmetic is the costly part) and read by both passes below.
    let spans: Vec<u64> = parallel::install(|| {
        xyz.par_iter()
            .map(|p| {
                let (xl, xh) = cells_containing(f64::from(p[0]), block_size, stride, inverse_stride, nx);
                let (yl, yh) = cells_containing(f64::from(p[1]), block_size, stride, inverse_stride, ny);
                (xl as u64) | (xh as u64) << 16 | (yl as u64) << 32 | (yh as u64) << 48
            })
            .collect()
    })?;
    let unpack = |span: u64| {
        let part = |k: u32| ((span >> k) & 0xffff) as usize;
        (part(0), part(16), part(32), part(48))
    };
    const CHUNKS: usize = 16;
    let chunk_len = xyz.len().div_ceil(CHUNKS).max(1);
    let chunk_counts: Vec<Vec<u32>> = parallel::install(|| {
        spans
            .par_chunks(chunk_len)
            .map(|chunk| {
                let mut counts = vec![0u32; cells];
                for &span in chunk {
                    let (xl, xh, yl, yh) = unpack(span);
                    for i in xl..=xh {
                        let row = i * ny;
                        for j in yl..=yh {
                            counts[row + j] += 1;
                        }
                    }
                }
                counts
            })
            .collect()
    })?;
    let mut starts = vec![0usize; cells + 1];
    // run_start[k][c]: where chunk k writes its members of cell c.
    let mut run_start = vec![vec![0usize; cells]; chunk_counts.len()];
    let mut total = 0usize;
    for c in 0..cells {
        starts[c] = total;
        for (k, counts) in chunk_counts.iter().enumerate() {
            run_start[k][c] = total;
            total += counts[c] as usize;
        }
    }
    starts[cells] = total;
    drop(chunk_counts);
    let mut members = vec![0u32; total];
    {
        // Each chunk's runs are disjoint; hand every chunk its slices by
        // walking the list once in (cell, chunk) order.
        let chunks = run_start.len();
        let mut pieces: Vec<Vec<&mut [u32]>> = (0..chunks).map(|_| Vec::with_capacity(cells)).collect();
        let mut rest = &mut members[..];
        for c in 0..cells {
            for k in 0..chunks {
                let end = if k + 1 < chunks { run_start[k + 1][c] } else if c + 1 < cells { run_start[0][c + 1] } else { total };
                let (piece, tail) = std::mem::take(&mut rest).split_at_mut(end - run_start[k][c]);
                pieces[k].push(piece);
                rest = tail;
            }
        }
        parallel::install(|| {
            spans.par_chunks(chunk_len).zip(pieces.into_par_iter()).enumerate().for_each(|(k, (chunk, mut runs))| {
                let mut fill = vec![0usize; cells];
                let base = (k * chunk_len) as u32;
                for (offset, &span) in chunk.iter().enumerate() {
                    let (xl, xh, yl, yh) = unpack(span);
                    for i in xl..=xh {
                        let row = i * ny;
                        for j in yl..=yh {
                            let c = row + j;
                            runs[c][fill[c]] = base + offset as u32;
                            fill[c] += 1;
                        }
                    }
                }
            })
        })?;
    }
    drop(run_start);
    drop(spans);

    // Sampled points are read in random order: one 16-byte record per point
    // costs one cache miss where three separate arrays would cost three.
    let packed: Vec<([f32; 3], [u8; 4])> = parallel::install(|| {
        xyz.par_iter()
            .zip(rgb.par_iter())
            .zip(label.par_iter())
            .map(|((p, c), &l)| (*p, [c[0], c[1], c[2], l]))
            .collect()
    })?;

    // Cells kept, in PointNet's order (x outer, y inner).
    let kept: Vec<usize> = (0..cells)
        .filter(|&c| {
            let n = starts[c + 1] - starts[c];
            n > 0 && n >= options.min_points
        })
        .collect();
    let count = kept.len();
    let mut blocks = Blocks {
        num_point,
        features: vec![0.0; count * num_point * CHANNELS],
        labels: vec![0; count * num_point],
        indices: vec![0; count * num_point],
        origins: kept.iter().map(|&c| [(c / ny) as f64 * stride, (c % ny) as f64 * stride]).collect(),
        counts: kept.iter().map(|&c| (starts[c + 1] - starts[c]) as i64).collect(),
    };
    let origins = blocks.origins.clone();
    // Colour channels by table: the same float32 values as `(v / 255.0) as
    // f32` in float64, without three divisions per point.
    let colour: [f32; 256] = std::array::from_fn(|v| (v as f64 / 255.0) as f32);
    parallel::install(|| {
        blocks
            .features
            .par_chunks_mut(num_point * CHANNELS)
            .zip(blocks.labels.par_chunks_mut(num_point))
            .zip(blocks.indices.par_chunks_mut(num_point))
            .enumerate()
            .try_for_each(|(b, ((features, labels), indices))| -> Result<()> {
                let cell = kept[b];
                let inside = &members[starts[cell]..starts[cell + 1]];
                let picks = resample(inside.len(), num_point, block_seed(options.seed, cell), options.sampling.mode())?;
                let (mut min_x, mut min_y) = (f64::INFINITY, f64::INFINITY);
                for (slot, &pick) in indices.iter_mut().zip(&picks) {
                    let at = inside[pick as usize];
                    *slot = i64::from(at);
                    let p = packed[at as usize].0;
                    let (x, y) = (f64::from(p[0]), f64::from(p[1]));
                    if x < min_x {
                        min_x = x;
                    }
                    if y < min_y {
                        min_y = y;
                    }
                }
                let (centre_x, centre_y) = match options.features {
                    Features::Centered => (origins[b][0] + block_size / 2.0, origins[b][1] + block_size / 2.0),
                    Features::PointNet => (min_x + block_size / 2.0, min_y + block_size / 2.0),
                };
                let scale = |v: f64, max: f64| if max > 0.0 { v / max } else { 0.0 };
                for ((row, &at), label_slot) in features.chunks_exact_mut(CHANNELS).zip(indices.iter()).zip(labels.iter_mut()) {
                    let at = at as usize;
                    let (point, [r, g, bl, class]) = packed[at];
                    let [x, y, z] = point.map(f64::from);
                    row[0] = (x - centre_x) as f32;
                    row[1] = (y - centre_y) as f32;
                    row[2] = z as f32;
                    row[3] = colour[r as usize];
                    row[4] = colour[g as usize];
                    row[5] = colour[bl as usize];
                    row[6] = scale(x, maxima[0]) as f32;
                    row[7] = scale(y, maxima[1]) as f32;
                    row[8] = scale(z, maxima[2]) as f32;
                    *label_slot = class;
                }
                Ok(())
            })
    })??;
    Ok(blocks)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rule itself, per block: the reference the bucketing must equal.
    fn members_by_scan(xyz: &[[f32; 3]], x0: f64, y0: f64, size: f64) -> Vec<usize> {
        (0..xyz.len())
            .filter(|&i| {
                let (x, y) = (f64::from(xyz[i][0]), f64::from(xyz[i][1]));
                x0 <= x && x <= x0 + size && y0 <= y && y <= y0 + size
            })
            .collect()
    }

    fn grid_room() -> (Vec<[f32; 3]>, Vec<[u8; 3]>, Vec<u8>) {
        // Points on a 0.05 m lattice, so many sit exactly on block boundaries.
        let mut xyz = Vec::new();
        for i in 0..=60 {
            for j in 0..=44 {
                xyz.push([i as f32 * 0.05, j as f32 * 0.05, ((i + j) % 7) as f32 * 0.1]);
            }
        }
        let rgb = (0..xyz.len()).map(|i| [(i % 256) as u8, 3, 200]).collect();
        let label = (0..xyz.len()).map(|i| (i % 13) as u8).collect();
        (xyz, rgb, label)
    }

    #[test]
    fn bucketing_equals_the_per_block_scan_including_boundaries() {
        let (xyz, rgb, label) = grid_room();
        for (size, stride) in [(1.0, 1.0), (1.0, 0.5), (0.7, 0.3)] {
            let options = BlockOptions { block_size: size, stride, min_points: 1, num_point: 64, ..Default::default() };
            let blocks = room_blocks(&xyz, &rgb, &label, &options).unwrap();
            let nx = blocks_per_axis(3.0, size, stride);
            let ny = blocks_per_axis(2.2, size, stride);
            let mut b = 0;
            for i in 0..nx {
                for j in 0..ny {
                    let (x0, y0) = (i as f64 * stride, j as f64 * stride);
                    let inside = members_by_scan(&xyz, x0, y0, size);
                    if inside.is_empty() {
                        continue;
                    }
                    assert_eq!(blocks.origins[b], [x0, y0]);
                    assert_eq!(blocks.counts[b] as usize, inside.len(), "block ({i}, {j})");
                    let rows = &blocks.indices[b * 64..(b + 1) * 64];
                    assert!(rows.iter().all(|&k| inside.binary_search(&(k as usize)).is_ok()));
                    b += 1;
                }
            }
            assert_eq!(b, blocks.len());
        }
    }

    #[test]
    fn small_blocks_are_dropped_and_results_are_seeded() {
        let (xyz, rgb, label) = grid_room();
        let options = BlockOptions { min_points: 300, stride: 0.5, ..Default::default() };
        let blocks = room_blocks(&xyz, &rgb, &label, &options).unwrap();
        assert!(!blocks.is_empty() && blocks.counts.iter().all(|&c| c >= 300));
        assert_eq!(blocks, room_blocks(&xyz, &rgb, &label, &options).unwrap());
        let other = room_blocks(&xyz, &rgb, &label, &BlockOptions { seed: 1, ..options }).unwrap();
        assert_ne!(blocks.indices, other.indices);
    }

    #[test]
    fn features_follow_the_nine_channel_layout() {
        let (xyz, rgb, label) = grid_room();
        for features in [Features::PointNet, Features::Centered] {
            let options = BlockOptions { features, num_point: 128, ..Default::default() };
            let blocks = room_blocks(&xyz, &rgb, &label, &options).unwrap();
            for b in 0..blocks.len() {
                let rows = &blocks.indices[b * 128..(b + 1) * 128];
                let min_x = rows.iter().map(|&i| f64::from(xyz[i as usize][0])).fold(f64::INFINITY, f64::min);
                let centre = match features {
                    Features::PointNet => min_x + 0.5,
                    Features::Centered => blocks.origins[b][0] + 0.5,
                };
                for (k, &i) in rows.iter().enumerate() {
                    let f = &blocks.features[(b * 128 + k) * 9..(b * 128 + k + 1) * 9];
                    let p = xyz[i as usize];
                    assert_eq!(f[0], (f64::from(p[0]) - centre) as f32);
                    assert_eq!(f[2], p[2]);
                    assert_eq!(f[3], (f64::from(rgb[i as usize][0]) / 255.0) as f32);
                    assert_eq!(f[6], (f64::from(p[0]) / 3.0f32 as f64) as f32);
                    assert_eq!(blocks.labels[b * 128 + k], label[i as usize]);
                }
            }
        }
    }

    #[test]
    fn bad_options_and_mismatched_arrays_are_refused() {
        let (xyz, rgb, label) = grid_room();
        assert!(room_blocks(&xyz, &rgb, &label, &BlockOptions { stride: 0.0, ..Default::default() }).is_err());
        assert!(room_blocks(&xyz, &rgb[1..], &label, &BlockOptions::default()).is_err());
        assert!("sideways".parse::<Features>().is_err());
    }
}
