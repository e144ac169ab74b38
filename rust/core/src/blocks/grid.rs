//! Cutting a scene into fixed-size training blocks (PointNet's `room2blocks`).
//!
//! The grid, membership and dropping rules are PointNet's (see
//! docs/reference-semantics.md); the split is one pass of bucketing: every
//! point is dealt to the few cells whose closed square contains it (at most
//! ⌈block/stride⌉+1 per axis), by a counting sort, instead of testing every
//! point against every block. Blocks are then sampled and featurised in
//! parallel, each with its own random stream, so results do not depend on the
//! number of threads.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::parallel;
use super::features::{check_output, par_block_rows, scene_extent, BlockSampling, BlockWriter, Record};

pub use super::features::{Features, Sampling, CHANNELS};

/// Parameters of [`grid_blocks`]; the defaults are PointNet's training ones.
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
    /// The part of the options that says how a block's points are sampled
    /// and written, whatever chose the block.
    pub(crate) fn block_sampling(&self) -> BlockSampling {
        BlockSampling { block_size: self.block_size, sampling: self.sampling, features: self.features }
    }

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

/// The blocks of a scene. `B` blocks of `num_point` points each, row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Blocks {
    pub num_point: usize,
    /// (B, num_point, 9) float32.
    pub features: Vec<f32>,
    /// (B, num_point) class labels.
    pub labels: Vec<u8>,
    /// (B, num_point) indices into the scene's points.
    pub indices: Vec<i64>,
    /// (B,) block origins (x0, y0) in the scene's shifted frame.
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

/// The most blocks along one axis. Cell ids `i * ny + j` then fit 62 bits,
/// and a scene this large is a unit mistake (kilometres of millimetre
/// blocks), not a scene.
pub const MAX_BLOCKS_PER_AXIS: usize = 1 << 31;

/// Memberships (a point in a block) a split may hold: 4 bytes each, and the
/// blocks' rows are at least as many again.
pub const MAX_MEMBERSHIPS: u64 = 1 << 32;

/// Blocks per axis: PointNet's `ceil((limit - block) / stride) + 1`, at least 1
/// (PointNet's formula gives 0 for a scene narrower than `block - stride`);
/// `None` where that is not a count of at most [`MAX_BLOCKS_PER_AXIS`]
/// (an infinite, NaN or absurd extent).
pub fn blocks_per_axis(limit: f64, block_size: f64, stride: f64) -> Option<usize> {
    let t = (limit - block_size) / stride;
    // Also refuses NaN and +inf; a t below 0 (or -inf) is one block.
    if t.is_nan() || t >= MAX_BLOCKS_PER_AXIS as f64 {
        return None;
    }
    let n = if t <= 0.0 { 1 } else { (-floor(-t)) as usize + 1 };
    (n <= MAX_BLOCKS_PER_AXIS).then_some(n)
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

/// A well-mixed 64-bit value (splitmix64), to give every block its own seed.
pub(super) fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The seed of the block in grid cell `cell` (`i * ny + j`).
pub fn block_seed(seed: u64, cell: usize) -> u64 {
    mix(seed ^ mix(cell as u64))
}

/// A point's x and y as the block rule compares them, in float64: the
/// float32 scene coordinates widened, or float64 ones kept from the parse
/// ([`crate::s3dis::Room::xy64`](crate::s3dis::Room::xy64), PointNet's own values).
pub trait Planar: Sync {
    fn xy(&self) -> [f64; 2];
}

impl Planar for [f32; 3] {
    #[inline]
    fn xy(&self) -> [f64; 2] {
        [f64::from(self[0]), f64::from(self[1])]
    }
}

impl Planar for [f64; 2] {
    #[inline]
    fn xy(&self) -> [f64; 2] {
        *self
    }
}

/// Where a scene's point came from (file and 1-based line), for errors that
/// concern one point; `None` where the points have no files (arrays).
pub type Locate<'l> = &'l (dyn Fn(usize) -> Option<(std::path::PathBuf, u64)> + Sync);

/// Cuts a scene (xyz shifted to the origin) into blocks, membership decided on
/// the float32 `xyz` (see [`crate::s3dis::Room::blocks`](crate::s3dis::Room::blocks) for PointNet's
/// float64 membership).
pub fn grid_blocks(xyz: &[[f32; 3]], rgb: &[[u8; 3]], label: &[u8], options: &BlockOptions) -> Result<Blocks> {
    BlockPlan::new(xyz, rgb, label, options)?.into_blocks()
}

/// A scene's blocks, found but not yet sampled: the kept grid cells and their
/// members. The split is in two steps so that a caller can allocate the
/// output once the number of blocks is known: the Python extension has numpy
/// allocate it, and numpy asks the kernel for huge pages, where faulting in
/// 58 MB of fresh 4 KiB pages cost a quarter of the split of a 1 M-point scene.
pub struct BlockPlan<'a> {
    xyz: &'a [[f32; 3]],
    rgb: &'a [[u8; 3]],
    label: &'a [u8],
    options: BlockOptions,
    /// The scene's float32 maxima, by which the last three channels are
    /// normalised (the grid's extent may be the float64 one).
    maxima: [f64; 3],
    buckets: Buckets,
    /// Cells kept, in PointNet's order (x outer, y inner), with their counts.
    kept: Vec<(usize, usize)>,
    origins: Vec<[f64; 2]>,
    /// Grid cells whose members were counted: every cell of a dense grid
    /// (at most a quarter of the points, or 2^16), only the occupied ones of
    /// a sparse grid, however wide the scene.
    cells_visited: usize,
}

/// The members of the kept blocks, in one of two layouts.
enum Buckets {
    /// The counting sort over a dense grid (scenes whose grid has no more
    /// cells than a fraction of their points, i.e. every real scene): every
    /// chunk's members, one region each (see [`ChunkMembers`]).
    Dense { members: Vec<u32>, chunk_lists: Vec<ChunkMembers> },
    /// A sort of the (cell, point) memberships, for grids with far more
    /// cells than points: kept block `b`'s members are
    /// `members[starts[b]..starts[b] + count]`. Memory follows the
    /// memberships, never the bounding box.
    Sparse { members: Vec<u32>, starts: Vec<usize> },
}

impl<'a> BlockPlan<'a> {
    /// Buckets the points of a scene (xyz shifted to the origin) by block,
    /// membership decided on the float32 coordinates.
    pub fn new(xyz: &'a [[f32; 3]], rgb: &'a [[u8; 3]], label: &'a [u8], options: &BlockOptions) -> Result<Self> {
        let maxima = scene_extent(xyz, rgb, label)?;
        Self::build(xyz, rgb, label, options, maxima, xyz, [maxima[0], maxima[1]], &|_| None, Layout::Auto)
    }

    /// Like [`BlockPlan::new`], with membership and the grid's extent decided
    /// on `coordinates` (one per point: PointNet's float64 shifted x, y), and
    /// `locate` naming a point's file and line in errors about one point.
    pub fn with_coordinates<P: Planar>(
        xyz: &'a [[f32; 3]],
        coordinates: &[P],
        rgb: &'a [[u8; 3]],
        label: &'a [u8],
        options: &BlockOptions,
        locate: Locate<'_>,
    ) -> Result<Self> {
        let maxima = scene_extent(xyz, rgb, label)?;
        if coordinates.len() != xyz.len() {
            return Err(Error::invalid(format!(
                "{} membership coordinates for {} points; pass one (x, y) per point",
                coordinates.len(),
                xyz.len()
            )));
        }
        let limit = planar_maxima(coordinates)?;
        Self::build(xyz, rgb, label, options, maxima, coordinates, limit, locate, Layout::Auto)
    }

    #[allow(clippy::too_many_arguments)]
    fn build<P: Planar>(
        xyz: &'a [[f32; 3]],
        rgb: &'a [[u8; 3]],
        label: &'a [u8],
        options: &BlockOptions,
        maxima: [f64; 3],
        coordinates: &[P],
        limit: [f64; 2],
        locate: Locate<'_>,
        layout: Layout,
    ) -> Result<Self> {
        let options = *options;
        options.validate()?;
        let mut plan = BlockPlan {
            xyz,
            rgb,
            label,
            options,
            maxima,
            buckets: Buckets::Sparse { members: Vec::new(), starts: Vec::new() },
            kept: Vec::new(),
            origins: Vec::new(),
            cells_visited: 0,
        };
        if xyz.is_empty() {
            return Ok(plan);
        }
        let (block_size, stride) = (options.block_size, options.stride);
        let mut per_axis = [0usize; 2];
        for axis in 0..2 {
            per_axis[axis] = match blocks_per_axis(limit[axis], block_size, stride) {
                Some(n) => n,
                None => return Err(grid_too_large(coordinates, axis, limit[axis], &options, locate)),
            };
        }
        let [nx, ny] = per_axis;
        // Both at most 2^31: the product fits.
        let cells = nx * ny;
        // Cells a point can be in along one axis: the origins k * stride in
        // [v - block, v], one more for rounding.
        let reach = |n: usize| ((block_size / stride).min(n as f64) as usize + 2).min(n) as u64;
        let per_point = reach(nx) * reach(ny);
        let chunk_len = xyz.len().div_ceil(CHUNKS).max(1);
        let dense = match layout {
            Layout::Auto => {
                nx <= usize::from(u16::MAX)
                    && ny <= usize::from(u16::MAX)
                    && cells <= (xyz.len() / 4).max(DENSE_CELLS)
                    && chunk_len as u64 * per_point < u64::from(u32::MAX)
            }
            Layout::Dense => true,
            Layout::Sparse => false,
        };
        let (buckets, kept, cells_visited) = if dense {
            let (buckets, kept) = dense_buckets(coordinates, &options, [nx, ny], limit, chunk_len)?;
            (buckets, kept, cells)
        } else {
            sparse_buckets(coordinates, &options, [nx, ny])?
        };
        plan.cells_visited = cells_visited;
        plan.origins = kept.iter().map(|&(c, _)| [(c / ny) as f64 * stride, (c % ny) as f64 * stride]).collect();
        plan.buckets = buckets;
        plan.kept = kept;
        Ok(plan)
    }

    /// The number of blocks kept.
    pub fn len(&self) -> usize {
        self.kept.len()
    }

    pub fn is_empty(&self) -> bool {
        self.kept.is_empty()
    }

    /// (B,) block origins (x0, y0) in the scene's shifted frame.
    pub fn origins(&self) -> &[[f64; 2]] {
        &self.origins
    }

    /// Grid cells the split looked at: the occupied ones where the grid is
    /// sparse (a scene whose bounding box holds far more cells than points).
    pub fn cells_visited(&self) -> usize {
        self.cells_visited
    }

    /// (B,) points inside each block before sampling.
    pub fn counts(&self) -> Vec<i64> {
        self.kept.iter().map(|&(_, n)| n as i64).collect()
    }

    /// Block `b`'s members (scene indices, increasing), into `inside`.
    fn members_into(&self, b: usize, inside: &mut Vec<u32>) {
        let (cell, n) = self.kept[b];
        inside.clear();
        inside.reserve(n);
        match &self.buckets {
            Buckets::Dense { members, chunk_lists } => {
                for list in chunk_lists {
                    inside.extend_from_slice(list.run(members, cell));
                }
            }
            Buckets::Sparse { members, starts } => inside.extend_from_slice(&members[starts[b]..starts[b] + n]),
        }
    }

    /// The whole output, allocated here.
    pub fn into_blocks(self) -> Result<Blocks> {
        let rows = self.len() * self.options.num_point;
        let mut blocks = Blocks {
            num_point: self.options.num_point,
            features: vec![0.0; rows * CHANNELS],
            labels: vec![0; rows],
            indices: vec![0; rows],
            origins: self.origins.clone(),
            counts: self.counts(),
        };
        self.fill(&mut blocks.features, &mut blocks.labels, &mut blocks.indices)?;
        Ok(blocks)
    }

    /// Samples and featurises every block into `features` (B, num_point, 9)
    /// and `labels`, `indices` (B, num_point), all row-major.
    pub fn fill(&self, features: &mut [f32], labels: &mut [u8], indices: &mut [i64]) -> Result<()> {
        let num_point = self.options.num_point;
        check_output(self.kept.len(), num_point, features, labels, indices)?;
        if self.kept.is_empty() {
            return Ok(());
        }
        let writer = BlockWriter::new(self.xyz, self.rgb, self.label, self.maxima, self.options.block_sampling())?;
        parallel::install(|| {
            par_block_rows(num_point, features, labels, indices)
                .enumerate()
                .map_init(
                    || (Vec::new(), Vec::new()),
                    |(inside, scratch): &mut (Vec<u32>, Vec<Record>), (b, rows)| -> Result<()> {
                        // The block's members, in index order, in one buffer.
                        self.members_into(b, inside);
                        let cell = self.kept[b].0;
                        writer.write(inside, block_seed(self.options.seed, cell), self.origins[b], scratch, rows)
                    },
                )
                .collect::<Result<()>>()
        })?
    }
}

/// Which bucketing a plan uses: chosen by size, or forced (tests compare them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layout {
    Auto,
    #[cfg_attr(not(test), allow(dead_code))]
    Dense,
    #[cfg_attr(not(test), allow(dead_code))]
    Sparse,
}

/// Chunks of the dense counting sort.
const CHUNKS: usize = 16;

/// A grid of up to this many cells is dense whatever the number of points
/// (its tables are a few hundred KiB a chunk).
const DENSE_CELLS: usize = 1 << 16;

/// The largest x and y of `coordinates`, checked finite.
fn planar_maxima<P: Planar>(coordinates: &[P]) -> Result<[f64; 2]> {
    let scanned: Vec<(bool, [f64; 2])> = parallel::install(|| {
        coordinates
            .par_chunks(1 << 16)
            .map(|chunk| {
                let (mut finite, mut maxima) = (true, [f64::NEG_INFINITY; 2]);
                for p in chunk {
                    let [x, y] = p.xy();
                    finite &= x.is_finite() && y.is_finite();
                    maxima = [maxima[0].max(x), maxima[1].max(y)];
                }
                (finite, maxima)
            })
            .collect()
    })?;
    if scanned.iter().any(|&(finite, _)| !finite) {
        let bad = coordinates.iter().position(|p| !p.xy().iter().all(|v| v.is_finite())).unwrap_or(0);
        return Err(Error::invalid(format!(
            "the membership coordinates hold a non-finite value at point {bad}; drop or repair such points first"
        )));
    }
    Ok(scanned.iter().fold([f64::NEG_INFINITY; 2], |m, &(_, c)| [m[0].max(c[0]), m[1].max(c[1])]))
}

/// The error of a grid too large along `axis`, naming its farthest point.
fn grid_too_large<P: Planar>(coordinates: &[P], axis: usize, limit: f64, options: &BlockOptions, locate: Locate<'_>) -> Error {
    let name = ["x", "y"][axis];
    let farthest = coordinates.iter().position(|p| p.xy()[axis] == limit).unwrap_or(0);
    let blocks = (limit - options.block_size) / options.stride + 1.0;
    let message = format!(
        "this point lies {limit:e} m from the scene's minimum corner along {name}: {} m blocks every {} m would need \
         {blocks:.3e} blocks along {name} (at most {MAX_BLOCKS_PER_AXIS}); is the file in metres? Repair or remove the point",
        options.block_size, options.stride
    );
    match locate(farthest) {
        Some((path, line)) => Error::at_line(path, line, message),
        None => Error::invalid(format!("the point at index {farthest}: {message}")),
    }
}

/// The dense counting sort (see [`CellGrid`]).
fn dense_buckets<P: Planar>(
    coordinates: &[P],
    options: &BlockOptions,
    [nx, ny]: [usize; 2],
    limit: [f64; 2],
    chunk_len: usize,
) -> Result<(Buckets, Vec<(usize, usize)>)> {
    let grid = CellGrid::new(options, [nx, ny], limit);
    let cells = grid.cells;
    // A parallel counting sort of (point, cell) memberships: the points are
    // cut into chunks, and each chunk sorts its own memberships by cell
    // (count, prefix sum, fill), in point order. A block's members are then
    // its runs in every chunk, concatenated in chunk order: increasing index
    // order, whatever the number of threads. Each chunk's cells are found
    // once, kept in a chunk-sized buffer for the second pass.
    //
    // The chunks' members share one buffer, allocated between the passes
    // once the totals are known: glibc hands a large freed block out again
    // (to the next scene), where it returned sixteen chunk-sized ones to the
    // kernel, and fresh memory costs a page fault per 4 KiB, which was a
    // third of the time of this split (1 M points: 3600 faults a call, now
    // about 450 after the first).
    let counted: Vec<(Vec<u32>, Vec<u32>, u32)> =
        parallel::install(|| coordinates.par_chunks(chunk_len).map(|chunk| grid.count_chunk(chunk)).collect())?;
    // Each chunk's runs, then one spare slot that takes the fast path's
    // writes for the cells a point is not in, whose cursors do not move.
    // Zeroed in parallel (16 MB for a 1 M-point scene): a recycled block is
    // not fresh memory, so `vec![0; len]` would memset it on one thread.
    let len: usize = counted.iter().map(|&(_, _, total)| total as usize + 1).sum();
    if len as u64 > MAX_MEMBERSHIPS {
        return Err(too_many_memberships(len as u64, options));
    }
    let mut members = Vec::new();
    members.try_reserve_exact(len).map_err(|_| too_many_memberships(len as u64, options))?;
    parallel::install(|| members.par_extend(rayon::iter::repeat_n(0u32, len)))?;
    let mut regions = Vec::with_capacity(counted.len());
    let mut rest = &mut members[..];
    for &(_, _, total) in &counted {
        let (region, after) = rest.split_at_mut(total as usize + 1);
        regions.push(region);
        rest = after;
    }
    let starts: Vec<(Vec<u32>, u32)> = parallel::install(|| {
        counted
            .into_par_iter()
            .zip(regions)
            .zip(coordinates.par_chunks(chunk_len))
            .enumerate()
            .map(|(k, (((counts, squares, total), members), chunk))| {
                (grid.fill_chunk(counts, &squares, total, members, chunk, (k * chunk_len) as u32), total)
            })
            .collect()
    })?;
    let mut offset = 0;
    let chunk_lists: Vec<ChunkMembers> = starts
        .into_iter()
        .map(|(starts, total)| {
            let list = ChunkMembers { offset, len: total as usize, starts };
            offset += total as usize + 1;
            list
        })
        .collect();
    let cell_count = |c: usize| chunk_lists.iter().map(|list| list.run(&members, c).len()).sum::<usize>();
    let kept: Vec<(usize, usize)> =
        (0..cells).map(|c| (c, cell_count(c))).filter(|&(_, n)| n > 0 && n >= options.min_points).collect();
    Ok((Buckets::Dense { members, chunk_lists }, kept))
}

fn too_many_memberships(memberships: u64, options: &BlockOptions) -> Error {
    Error::invalid(format!(
        "{} m blocks every {} m put the scene's points in {memberships} blocks in all (at most {MAX_MEMBERSHIPS}); \
         use a stride nearer the block size",
        options.block_size, options.stride
    ))
}

/// What [`sparse_buckets`] returns: the kept blocks and the number of
/// occupied cells seen.
type SparseLayout = (Buckets, Vec<(usize, usize)>, usize);

/// The sparse bucketing: every point's cells found exactly (without tables),
/// the (cell, point) memberships sorted, and runs of at least `min_points`
/// kept. Memory follows the memberships, not the grid's area.
fn sparse_buckets<P: Planar>(
    coordinates: &[P],
    options: &BlockOptions,
    [nx, ny]: [usize; 2],
) -> Result<SparseLayout> {
    let x_rule = AxisRule { cells: nx, block_size: options.block_size, stride: options.stride };
    let y_rule = AxisRule { cells: ny, ..x_rule };
    let ranges = |p: &P| {
        let [x, y] = p.xy();
        (x_rule.range(x), y_rule.range(y))
    };
    let total: u64 = parallel::install(|| {
        coordinates
            .par_iter()
            .map(|p| match ranges(p) {
                (Some((xl, xh)), Some((yl, yh))) => (xh - xl + 1) as u64 * (yh - yl + 1) as u64,
                _ => 0,
            })
            .sum()
    })?;
    if total > MAX_MEMBERSHIPS {
        return Err(too_many_memberships(total, options));
    }
    let mut pairs: Vec<u128> = Vec::new();
    pairs.try_reserve_exact(total as usize).map_err(|_| too_many_memberships(total, options))?;
    for (point, p) in coordinates.iter().enumerate() {
        if let (Some((xl, xh)), Some((yl, yh))) = ranges(p) {
            for i in xl..=xh {
                for j in yl..=yh {
                    // Cell ids below 2^62 (both counts at most 2^31).
                    let cell = (i * ny + j) as u128;
                    pairs.push(cell << 32 | point as u128);
                }
            }
        }
    }
    parallel::install(|| pairs.par_sort_unstable())?;
    let mut members = Vec::new();
    members.try_reserve_exact(pairs.len()).map_err(|_| too_many_memberships(total, options))?;
    members.extend(pairs.iter().map(|&pair| pair as u32));
    let (mut kept, mut starts) = (Vec::new(), Vec::new());
    let (mut at, mut visited) = (0, 0);
    while at < pairs.len() {
        let cell = pairs[at] >> 32;
        let end = at + pairs[at..].partition_point(|&pair| pair >> 32 == cell);
        let n = end - at;
        visited += 1;
        if n >= options.min_points {
            kept.push((cell as usize, n));
            starts.push(at);
        }
        at = end;
    }
    Ok((Buckets::Sparse { members, starts }, kept, visited))
}

/// The cells containing a coordinate along one axis, computed exactly from
/// the rule (origins `k * stride`, ends `k * stride + block` in float64, as
/// [`AxisCells`] tabulates them) without a table per cell.
#[derive(Clone, Copy)]
pub(super) struct AxisRule {
    pub(super) cells: usize,
    pub(super) block_size: f64,
    pub(super) stride: f64,
}

impl AxisRule {
    fn origin(self, k: usize) -> f64 {
        k as f64 * self.stride
    }

    /// The number of `k < cells` with `key(k) <= v` for a key non-decreasing
    /// in `k` (float64 rounding is monotone), from an estimate `guess`.
    fn count_at_or_below(self, v: f64, guess: f64, key: impl Fn(usize) -> f64) -> usize {
        // Start near the estimate, then step to the exact boundary.
        let mut k = if guess.is_nan() || guess < 0.0 { 0 } else { (guess as usize).min(self.cells) };
        while k < self.cells && key(k) <= v {
            k += 1;
        }
        while k > 0 && key(k - 1) > v {
            k -= 1;
        }
        k
    }

    /// `low..=high`, the cells with `origin <= v <= origin + block`; `None`
    /// when there are none.
    pub(super) fn range(self, v: f64) -> Option<(usize, usize)> {
        // high + 1: origins at or below v.
        let above = self.count_at_or_below(v, (v / self.stride).floor() + 1.0, |k| self.origin(k));
        // low: ends strictly below v, i.e. the first k with end >= v.
        let low = {
            let guess = ((v - self.block_size) / self.stride).ceil();
            let mut k = if guess.is_nan() || guess < 0.0 { 0 } else { (guess as usize).min(self.cells) };
            let end = |k: usize| self.origin(k) + self.block_size;
            while k < self.cells && end(k) < v {
                k += 1;
            }
            while k > 0 && end(k - 1) >= v {
                k -= 1;
            }
            k
        };
        (above > 0 && low < above).then(|| (low, above - 1))
    }
}

/// The grid of a scene's blocks and the cells (blocks) each point is in, with
/// the two passes of the counting sort of one chunk's memberships.
///
/// A point in one or two cells along each axis (all but the few on a
/// boundary of three or more blocks) takes a path without branches: it
/// is counted once, by its square, and its fill updates the four cells
/// of the 2 x 2 square from its first one, `first`, `first + 1` (y),
/// `first + ny` (x) and `first + ny + 1`, adding 0 to the cursors of
/// those it is not in. Its square is kept packed as
/// `first | dx << 30 | dy << 31` (dx, dy: 1 if the point is in two cells
/// along the axis); the other points are kept as `SLOW`, and their cells
/// looked up again.
struct CellGrid {
    x_cells: AxisCells,
    y_cells: AxisCells,
    ny: usize,
    cells: usize,
}

impl CellGrid {
    /// A point kept for the slow path of the fill (see the type's comment).
    const SLOW: u32 = u32::MAX;

    /// The grid of `nx` x `ny` cells (each at most 65535, the packing's
    /// limit: see `unpack`) over a scene whose largest x, y are `limit`.
    fn new(options: &BlockOptions, [nx, ny]: [usize; 2], limit: [f64; 2]) -> Self {
        let (block_size, stride) = (options.block_size, options.stride);
        debug_assert!(nx <= usize::from(u16::MAX) && ny <= usize::from(u16::MAX));
        let x_cells = AxisCells::new(nx, block_size, stride, limit[0]);
        let y_cells = AxisCells::new(ny, block_size, stride, limit[1]);
        CellGrid { x_cells, y_cells, ny, cells: nx * ny }
    }

    /// A point's cell ranges, packed by [`AxisCells::span`] (x low, y high).
    #[inline]
    fn span<P: Planar>(&self, p: &P) -> u64 {
        let [x, y] = p.xy();
        u64::from(self.x_cells.span(x)) | u64::from(self.y_cells.span(y)) << 32
    }

    /// The first pass over a chunk: the start of every cell's run in the
    /// chunk's region, each point's square (or `SLOW`), and the total.
    fn count_chunk<P: Planar>(&self, chunk: &[P]) -> (Vec<u32>, Vec<u32>, u32) {
        let (cells, ny) = (self.cells, self.ny);
        // `ny + 1` counts past the last cell leave room for the
        // square of a point in the last cell; they stay 0, as a
        // point is in no cell past the last.
        let mut counts = vec![0u32; cells + ny + 1];
        // The fast points are counted by square, one increment each
        // (`4 * first + 2 * dx + dy`), and the squares' counts folded
        // into the cells' below; but a grid with more squares than
        // the chunk has points, where the fold would cost more than
        // it saves, counts their four cells.
        let by_squares = 4 * cells <= chunk.len();
        let mut by_square = vec![0u32; if by_squares { 4 * cells } else { 0 }];
        let squares: Vec<u32> = chunk
            .iter()
            .map(|p| {
                let (xl, xh, yl, yh) = unpack(self.span(p));
                // Wrapping: an empty range (low > high) goes the slow way.
                let (dx, dy) = (xh.wrapping_sub(xl), yh.wrapping_sub(yl));
                let first = xl * ny + yl;
                // Below 2^30 - 1, so that no square packs to `SLOW`.
                if dx | dy <= 1 && first < (1 << 30) - 1 {
                    if by_squares {
                        by_square[4 * first + 2 * dx + dy] += 1;
                    } else {
                        let square = &mut counts[first..first + ny + 2];
                        square[0] += 1;
                        square[1] += dy as u32;
                        square[ny] += dx as u32;
                        square[ny + 1] += (dx & dy) as u32;
                    }
                    first as u32 | (dx as u32) << 30 | (dy as u32) << 31
                } else {
                    for i in xl..=xh {
                        for count in &mut counts[i * ny + yl..=i * ny + yh] {
                            *count += 1;
                        }
                    }
                    Self::SLOW
                }
            })
            .collect();
        for (first, n) in by_square.chunks_exact(4).enumerate() {
            let square = &mut counts[first..first + ny + 2];
            square[0] += n[0] + n[1] + n[2] + n[3];
            square[1] += n[1] + n[3];
            square[ny] += n[2] + n[3];
            square[ny + 1] += n[3];
        }
        // counts[c] becomes the start of cell c's run; the fill below
        // advances it to the end, i.e. the next cell's start.
        let mut total = 0u32;
        for count in counts.iter_mut() {
            let n = *count;
            *count = total;
            total += n;
        }
        (counts, squares, total)
    }

    /// The second pass: writes the chunk's points (indices from `base`) into
    /// its region `members` (its runs, then the spare slot at `total`);
    /// returns the start of every cell's run.
    fn fill_chunk<P: Planar>(&self, mut counts: Vec<u32>, squares: &[u32], total: u32, members: &mut [u32], chunk: &[P], base: u32) -> Vec<u32> {
        let (cells, ny) = (self.cells, self.ny);
        let starts = counts[..cells].to_vec();
        let spare = total as usize;
        for (offset, (&packed, p)) in squares.iter().zip(chunk).enumerate() {
            let point = base + offset as u32;
            if packed != Self::SLOW {
                let first = (packed & ((1 << 30) - 1)) as usize;
                let (dx, dy) = ((packed >> 30 & 1) as usize, (packed >> 31) as usize);
                let square = &mut counts[first..first + ny + 2];
                // The slot of a cell in the square: its cursor if the
                // point is in it (`inside` is 1), else the spare slot,
                // by a mask rather than a branch that the ~15% of
                // points in one cell along an axis would mispredict.
                let slot = |cursor: u32, inside: usize| spare ^ ((cursor as usize ^ spare) & inside.wrapping_neg());
                let (a, b) = (square[0] as usize, slot(square[1], dy));
                let (c, d) = (slot(square[ny], dx), slot(square[ny + 1], dx & dy));
                members[a] = point;
                members[b] = point;
                members[c] = point;
                members[d] = point;
                square[0] += 1;
                square[1] += dy as u32;
                square[ny] += dx as u32;
                square[ny + 1] += (dx & dy) as u32;
            } else {
                let (xl, xh, yl, yh) = unpack(self.span(p));
                for i in xl..=xh {
                    for cursor in &mut counts[i * ny + yl..=i * ny + yh] {
                        members[*cursor as usize] = point;
                        *cursor += 1;
                    }
                }
            }
        }
        starts
    }
}

/// The members of one chunk of points, sorted by cell, in its region
/// `members[offset..offset + len]` of the plan's buffer: cell `c`'s
/// run is `starts[c]..starts[c + 1]` in the region (the last one runs to the
/// end).
struct ChunkMembers {
    starts: Vec<u32>,
    offset: usize,
    len: usize,
}

impl ChunkMembers {
    fn run<'m>(&self, members: &'m [u32], c: usize) -> &'m [u32] {
        let end = self.starts.get(c + 1).map_or(self.len, |&e| e as usize);
        &members[self.offset..self.offset + self.len][self.starts[c] as usize..end]
    }
}

/// A point's cell range `[xl, xh] x [yl, yh]`, packed by [`AxisCells::span`].
#[inline]
fn unpack(span: u64) -> (usize, usize, usize, usize) {
    let part = |k: u32| ((span >> k) & 0xffff) as usize;
    (part(0), part(16), part(32), part(48))
}

/// The cells containing a coordinate along one axis, by table.
///
/// With `origin[k] = k * stride` and `end[k] = origin[k] + block` (in f64,
/// as the rule computes them), both non-decreasing in `k`, the cells with
/// `origin[k] <= v <= end[k]` are `low..=high` with `low` the number of ends
/// below `v` and `high + 1` the number of origins at or below it. Both counts
/// are non-decreasing in `v`, so on an interval where they agree at both ends
/// they are constant: the table stores them for every short bin whose
/// neighbourhood has no boundary, and the few coordinates in a bin near one
/// are looked up exactly.
struct AxisCells {
    origin: Vec<f64>,
    end: Vec<f64>,
    inverse_width: f64,
    /// `low | high << 16` per bin, or [`AxisCells::NEAR_BOUNDARY`].
    bins: Vec<u32>,
}

impl AxisCells {
    const NEAR_BOUNDARY: u32 = u32::MAX;
    const BINS: usize = 1 << 12;

    fn new(cells: usize, block_size: f64, stride: f64, limit: f64) -> Self {
        let origin: Vec<f64> = (0..cells).map(|k| k as f64 * stride).collect();
        let end: Vec<f64> = origin.iter().map(|&o| o + block_size).collect();
        let mut table = AxisCells { origin, end, inverse_width: 0.0, bins: Vec::new() };
        if limit > 0.0 && limit.is_finite() {
            let width = limit / Self::BINS as f64;
            table.inverse_width = 1.0 / width;
            // Bin b holds the coordinates v with trunc(v / width) = b, up to
            // rounding; [b - 1, b + 2) * width covers them with room to spare.
            // edges[e] is the range at (e - 1) * width.
            let edges: Vec<u32> = (0..=Self::BINS + 3).map(|e| table.exact((e as f64 - 1.0) * width)).collect();
            table.bins = (0..=Self::BINS)
                .map(|b| {
                    let (below, above) = (edges[b], edges[b + 3]);
                    if below == above {
                        below
                    } else {
                        Self::NEAR_BOUNDARY
                    }
                })
                .collect();
        }
        table
    }

    /// `low | high << 16`; an empty range has `low > high`.
    fn exact(&self, v: f64) -> u32 {
        let low = self.end.partition_point(|&e| e < v);
        let high = self.origin.partition_point(|&o| o <= v);
        if high == 0 || low >= high {
            return 1;
        }
        (low as u32) | ((high - 1) as u32) << 16
    }

    #[inline]
    fn span(&self, v: f64) -> u32 {
        // The bin is `t = v / width` rounded to the nearest integer by adding
        // 2^52, where the float64 ulp is 1: for 0 <= t < 2^52 the sum's bits
        // less those of 2^52 are round(t), a few instructions where a
        // saturating `as usize` costs a dozen. Rounding instead of truncating
        // moves a coordinate at most half a bin (plus the product's rounding,
        // far below a bin), within the table's slack of a bin on either side.
        // A negative t makes a sum below 2^52 (or a negative one), whose bits
        // wrap below those of 2^52, and a huge, infinite or NaN t (a degenerate
        // width) makes bits far above them: either way the index falls past
        // the table's end and the coordinate is looked up exactly. -0.0 lands
        // in bin 0, where the rule treats it as 0.
        const MAGIC: f64 = (1u64 << 52) as f64;
        let bin = (v * self.inverse_width + MAGIC).to_bits().wrapping_sub(MAGIC.to_bits());
        match self.bins.get(bin as usize) {
            Some(&entry) if entry != Self::NEAR_BOUNDARY => entry,
            _ => self.exact(v),
        }
    }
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

    /// A plan with the bucketing forced, membership on the float32 xyz. The
    /// maxima are taken here, not by `scene_extent`, which refuses negative
    /// coordinates: the bucketing itself must still leave points outside
    /// every block out.
    fn forced<'a>(xyz: &'a [[f32; 3]], rgb: &'a [[u8; 3]], label: &'a [u8], options: &BlockOptions, layout: Layout) -> BlockPlan<'a> {
        let mut maxima = [f64::NEG_INFINITY; 3];
        for p in xyz {
            for axis in 0..3 {
                maxima[axis] = maxima[axis].max(f64::from(p[axis]));
            }
        }
        BlockPlan::build(xyz, rgb, label, options, maxima, xyz, [maxima[0], maxima[1]], &|_| None, layout).unwrap()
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
            let blocks = grid_blocks(&xyz, &rgb, &label, &options).unwrap();
            let nx = blocks_per_axis(3.0, size, stride).unwrap();
            let ny = blocks_per_axis(2.2, size, stride).unwrap();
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
    fn every_block_holds_exactly_its_members_in_index_order() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (lattice, _, _) = grid_room();
        // Scenes for the paths of the bucketing: points on boundaries of up to
        // four blocks per axis, random points in several chunks, some outside
        // every block (negative coordinates), and scenes one block deep or wide
        // (ny or nx = 1).
        let random: Vec<[f32; 3]> = (0..5000).map(|_| [rng.random_range(-0.3..4.0f32), rng.random_range(-0.2..3.0f32), 1.0]).collect();
        let narrow: Vec<[f32; 3]> = lattice.iter().map(|p| [p[0], p[1] * 0.1, p[2]]).collect();
        let deep: Vec<[f32; 3]> = lattice.iter().map(|p| [p[1] * 0.1, p[0], p[2]]).collect();
        for xyz in [lattice, random, narrow, deep] {
            let (rgb, label) = (vec![[0; 3]; xyz.len()], vec![0; xyz.len()]);
            for (size, stride) in [(1.0, 1.0), (1.0, 0.5), (0.7, 0.3), (1.0, 0.25), (0.5, 1.0)] {
                let options = BlockOptions { block_size: size, stride, min_points: 1, ..Default::default() };
                // Both bucketings, dense and sparse, must give the rule's blocks.
                for layout in [Layout::Dense, Layout::Sparse, Layout::Auto] {
                    let plan = forced(&xyz, &rgb, &label, &options, layout);
                    let ny = blocks_per_axis(plan.maxima[1], size, stride).unwrap();
                    let mut kept = plan.kept.iter().enumerate();
                    let mut members = Vec::new();
                    for c in 0..blocks_per_axis(plan.maxima[0], size, stride).unwrap() * ny {
                        let inside = members_by_scan(&xyz, (c / ny) as f64 * stride, (c % ny) as f64 * stride, size);
                        if inside.is_empty() {
                            continue;
                        }
                        let (b, &kept_cell) = kept.next().expect("a kept block");
                        assert_eq!(kept_cell, (c, inside.len()), "{layout:?}");
                        plan.members_into(b, &mut members);
                        let members: Vec<usize> = members.iter().map(|&i| i as usize).collect();
                        assert_eq!(members, inside, "cell {c}, block {size}, stride {stride}, {layout:?}");
                    }
                    assert_eq!(kept.next(), None);
                }
            }
        }
    }

    #[test]
    fn small_blocks_are_dropped_and_results_are_seeded() {
        let (xyz, rgb, label) = grid_room();
        let options = BlockOptions { min_points: 300, stride: 0.5, ..Default::default() };
        let blocks = grid_blocks(&xyz, &rgb, &label, &options).unwrap();
        assert!(!blocks.is_empty() && blocks.counts.iter().all(|&c| c >= 300));
        assert_eq!(blocks, grid_blocks(&xyz, &rgb, &label, &options).unwrap());
        let other = grid_blocks(&xyz, &rgb, &label, &BlockOptions { seed: 1, ..options }).unwrap();
        assert_ne!(blocks.indices, other.indices);
    }

    #[test]
    fn features_follow_the_nine_channel_layout() {
        let (xyz, rgb, label) = grid_room();
        for features in [Features::PointNet, Features::Centered] {
            let options = BlockOptions { features, num_point: 128, ..Default::default() };
            let blocks = grid_blocks(&xyz, &rgb, &label, &options).unwrap();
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
    fn the_cell_table_equals_the_rule_for_every_coordinate() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for (size, stride, limit) in [(1.0, 0.5, 12.0), (1.0, 1.0, 9.3), (0.7, 0.3, 3.0), (1.5, 0.1, 2.05), (1.0, 0.5, 0.4), (1.0, 0.5, 1e-40)] {
            let cells = blocks_per_axis(limit, size, stride).unwrap();
            let table = AxisCells::new(cells, size, stride, limit);
            let rule = AxisRule { cells, block_size: size, stride };
            let mut values: Vec<f64> = (0..20_000).map(|_| f64::from(rng.random_range(-0.1..limit + 0.1) as f32)).collect();
            // Every boundary, and the float32 values either side of it.
            for k in 0..cells {
                for edge in [k as f64 * stride, k as f64 * stride + size] {
                    let e = edge as f32;
                    values.extend([e, f32::from_bits(e.to_bits() + 1), f32::from_bits(e.to_bits().saturating_sub(1))].map(f64::from));
                }
            }
            values.extend([0.0, -0.0, limit, f64::from(limit as f32)]);
            for v in values {
                let inside: Vec<usize> = (0..cells)
                    .filter(|&k| {
                        let origin = k as f64 * stride;
                        origin <= v && v <= origin + size
                    })
                    .collect();
                let span = table.span(v);
                let (low, high) = ((span & 0xffff) as usize, (span >> 16) as usize);
                assert_eq!((low..=high).collect::<Vec<_>>(), inside, "v = {v}, block {size}, stride {stride}");
                // The sparse grid's rule without tables, the same cells.
                let exact = rule.range(v).map_or_else(Vec::new, |(low, high)| (low..=high).collect());
                assert_eq!(exact, inside, "AxisRule, v = {v}, block {size}, stride {stride}");
            }
        }
    }

    #[test]
    fn a_plan_fills_caller_buffers_of_the_right_size_only() {
        let (xyz, rgb, label) = grid_room();
        let options = BlockOptions { stride: 0.5, num_point: 32, ..Default::default() };
        let whole = grid_blocks(&xyz, &rgb, &label, &options).unwrap();
        let plan = BlockPlan::new(&xyz, &rgb, &label, &options).unwrap();
        assert_eq!((plan.len(), plan.origins(), plan.counts()), (whole.len(), &whole.origins[..], whole.counts.clone()));
        let rows = plan.len() * 32;
        // Buffers holding stale values: every element must be overwritten.
        let (mut features, mut labels, mut indices) = (vec![f32::NAN; rows * CHANNELS], vec![255; rows], vec![-1; rows]);
        plan.fill(&mut features, &mut labels, &mut indices).unwrap();
        assert_eq!((features, labels, indices), (whole.features, whole.labels, whole.indices));
        let error = plan.fill(&mut vec![0.0; rows * CHANNELS - 1], &mut vec![0; rows], &mut vec![0; rows]).unwrap_err();
        assert!(error.to_string().contains("feature values"), "{error}");
    }

    #[test]
    fn the_sparse_grid_gives_the_dense_grids_blocks_bit_for_bit() {
        let (xyz, rgb, label) = grid_room();
        for (size, stride) in [(1.0, 1.0), (1.0, 0.5), (0.7, 0.3)] {
            let options = BlockOptions { block_size: size, stride, min_points: 20, num_point: 64, ..Default::default() };
            let dense = forced(&xyz, &rgb, &label, &options, Layout::Dense).into_blocks().unwrap();
            let sparse = forced(&xyz, &rgb, &label, &options, Layout::Sparse).into_blocks().unwrap();
            assert!(!dense.is_empty());
            assert_eq!(dense, sparse, "block {size}, stride {stride}");
        }
    }

    #[test]
    fn a_fine_grid_costs_the_occupied_cells_not_the_bounding_box() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        // 500 points over 6.5 x 4 m with 0.1 mm blocks: 2.6e9 cells in the
        // box (a dense table per chunk would be tens of GB), 500 to 2000 occupied.
        let xyz: Vec<[f32; 3]> = (0..500).map(|_| [rng.random_range(0.0..6.5f32), rng.random_range(0.0..4.0f32), 0.0]).collect();
        let (rgb, label) = (vec![[0; 3]; 500], vec![0; 500]);
        let options = BlockOptions { block_size: 1e-4, stride: 1e-4, min_points: 1, num_point: 8, ..Default::default() };
        let plan = BlockPlan::new(&xyz, &rgb, &label, &options).unwrap();
        assert!(matches!(plan.buckets, Buckets::Sparse { .. }));
        let blocks = plan.into_blocks().unwrap();
        assert!((500..=2000).contains(&blocks.len()), "{}", blocks.len());
        // Every point is in a block, and each block holds just its square.
        let mut covered = vec![false; 500];
        for b in 0..blocks.len() {
            let [x0, y0] = blocks.origins[b];
            let inside = members_by_scan(&xyz, x0, y0, 1e-4);
            assert_eq!(blocks.counts[b] as usize, inside.len());
            inside.iter().for_each(|&i| covered[i] = true);
        }
        assert!(covered.iter().all(|&c| c));
        // A kilometre-wide scan of two rooms far apart, with 1 m blocks.
        let mut far: Vec<[f32; 3]> = xyz.iter().map(|p| [p[0], p[1], 1.0]).collect();
        far.extend(xyz.iter().map(|p| [p[0] + 1000.0, p[1] + 1000.0, 1.0]));
        let (rgb, label) = (vec![[0; 3]; 1000], vec![0; 1000]);
        let plan = BlockPlan::new(&far, &rgb, &label, &BlockOptions { min_points: 1, num_point: 8, ..Default::default() }).unwrap();
        assert!(matches!(plan.buckets, Buckets::Sparse { .. }));
        assert!(plan.len() <= 2 * 7 * 5 * 4, "{}", plan.len());
        assert_eq!(plan.origins().last(), Some(&[1006.0, 1003.0]));
    }

    #[test]
    fn a_scene_two_kilometres_wide_visits_only_its_occupied_cells() {
        // 60 patches of 1 x 1 m scattered over 2 km x 2 km: 4 million cells of
        // 1 m, of which about 60 to 240 hold points (a patch straddles up to 4).
        let mut xyz = Vec::new();
        let mut state = 12345u64;
        let mut next = || {
            state = mix(state);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..60 {
            let (x0, y0) = (next() * 1998.0, next() * 1998.0);
            for _ in 0..50 {
                xyz.push([(x0 + next()) as f32, (y0 + next()) as f32, next() as f32]);
            }
        }
        xyz.push([2000.0, 2000.0, 0.5]);
        // The occupied cells, independently: with block = stride = 1 m a point
        // lies in the cells floor(v) and, on an integer v, v - 1 as well.
        let cells_of = |v: f32| {
            let v = f64::from(v);
            let mut cells = vec![(v.floor() as i64).min(1999)];
            if v.fract() == 0.0 && v >= 1.0 {
                cells.push(v as i64 - 1);
            }
            cells
        };
        let mut occupied = std::collections::BTreeSet::new();
        for p in &xyz {
            for i in cells_of(p[0]) {
                for j in cells_of(p[1]) {
                    occupied.insert((i, j));
                }
            }
        }
        let (rgb, label) = (vec![[0; 3]; xyz.len()], vec![0; xyz.len()]);
        let options = BlockOptions { min_points: 1, num_point: 16, ..Default::default() };
        let plan = BlockPlan::new(&xyz, &rgb, &label, &options).unwrap();
        assert_eq!(plan.cells_visited(), occupied.len());
        assert_eq!(plan.len(), occupied.len());
        let kept: std::collections::BTreeSet<(i64, i64)> = plan.origins().iter().map(|o| (o[0] as i64, o[1] as i64)).collect();
        assert_eq!(kept, occupied);
        // A dense room of the same points per cell visits its whole grid.
        let room: Vec<[f32; 3]> = (0..4000).map(|k| [(k % 40) as f32 * 0.1 + 0.05, (k / 40) as f32 * 0.04 + 0.02, 1.0]).collect();
        let (rgb, label) = (vec![[0; 3]; room.len()], vec![0; room.len()]);
        let plan = BlockPlan::new(&room, &rgb, &label, &options).unwrap();
        assert_eq!(plan.cells_visited(), 4 * 4);
    }

    #[test]
    fn a_grid_of_too_many_blocks_or_memberships_is_refused_not_wrapped() {
        let xyz = vec![[0.0f32, 0.0, 0.0], [1e38, 1.0, 2.0], [0.5, 0.5, 0.5]];
        let (rgb, label) = (vec![[0; 3]; 3], vec![0; 3]);
        let options = BlockOptions { min_points: 1, ..Default::default() };
        let error = grid_blocks(&xyz, &rgb, &label, &options).unwrap_err().to_string();
        assert!(error.contains("index 1") && error.contains("along x"), "{error}");
        assert_eq!(blocks_per_axis(1e38, 1.0, 1.0), None);
        assert_eq!(blocks_per_axis(f64::NAN, 1.0, 1.0), None);
        assert_eq!(blocks_per_axis(f64::INFINITY, 1.0, 1.0), None);
        assert_eq!(blocks_per_axis(0.2, 1.0, 0.5), Some(1));
        assert_eq!(blocks_per_axis(3.0, 1.0, 0.5), Some(5));
        // Blocks far wider than the stride put every point in ~1e10 blocks.
        let xyz = vec![[0.0f32, 0.0, 0.0], [15.0, 15.0, 0.0], [30.0, 30.0, 0.0]];
        let wide = BlockOptions { block_size: 10.0, stride: 1e-4, min_points: 1, ..Default::default() };
        let error = grid_blocks(&xyz, &[[0; 3]; 3], &[0; 3], &wide).unwrap_err().to_string();
        assert!(error.contains("stride nearer the block size"), "{error}");
    }

    #[test]
    fn float64_coordinates_decide_membership_where_they_are_given() {
        // x64 = 1.0000000001 rounds to 1.0 in float32: by the float32 value
        // the point is in blocks 0 and 1, by PointNet's float64 one only in 1.
        let x64 = [0.0, 1.000_000_000_1, 0.5, 1.7, 2.0];
        let coordinates: Vec<[f64; 2]> = x64.iter().map(|&x| [x, 0.5]).collect();
        let xyz: Vec<[f32; 3]> = coordinates.iter().map(|p| [p[0] as f32, p[1] as f32, 0.0]).collect();
        assert_eq!(xyz[1][0], 1.0);
        let (rgb, label) = (vec![[0; 3]; 5], vec![0; 5]);
        let options = BlockOptions { min_points: 1, num_point: 4, ..Default::default() };
        let by_f32 = grid_blocks(&xyz, &rgb, &label, &options).unwrap();
        let by_f64 = BlockPlan::with_coordinates(&xyz, &coordinates, &rgb, &label, &options, &|_| None).unwrap().into_blocks().unwrap();
        assert_eq!(by_f32.counts, vec![3, 3]);
        assert_eq!(by_f64.counts, vec![2, 3]);
        // The grid's extent is the float64 one too: 2.0000000001 m needs a
        // third block where its float32 value, 2.0, does not.
        let mut wider = coordinates.clone();
        wider[4][0] = 2.000_000_000_1;
        let blocks = BlockPlan::with_coordinates(&xyz, &wider, &rgb, &label, &options, &|_| None).unwrap().into_blocks().unwrap();
        assert_eq!(blocks.origins, vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]);
        assert!(BlockPlan::with_coordinates(&xyz, &wider[1..], &rgb, &label, &options, &|_| None).is_err());
    }

    #[test]
    fn bad_options_and_mismatched_arrays_are_refused() {
        let (xyz, rgb, label) = grid_room();
        assert!(grid_blocks(&xyz, &rgb, &label, &BlockOptions { stride: 0.0, ..Default::default() }).is_err());
        assert!(grid_blocks(&xyz, &rgb[1..], &label, &BlockOptions::default()).is_err());
        assert!("sideways".parse::<Features>().is_err());
    }
}
