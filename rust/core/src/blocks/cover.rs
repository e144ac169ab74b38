//! The covering of a scene for inference: every point in the blocks of the
//! stride grid that hold it, every block cut into passes of `num_point`
//! points that together see each of its points.
//!
//! Membership is the training grid's rule ([`super::grid`]'s `AxisRule`, the
//! closed square `k * stride <= v <= k * stride + block` in float64, z
//! unbounded) on the float64 shifted x, y, over the grid of the *whole*
//! scene (`maxima`), so that a tile of the scene finds the very blocks the
//! whole scene has. Unlike training, every block with a point is kept, and a
//! point no closed square holds (a floating-point gap at the seams when
//! `stride == block_size` is not a binary fraction) joins the block whose
//! half-open cell `floor(v / stride)` holds it: inference labels every point.
//!
//! A block of `m` members is shuffled and cut into `ceil(m / num_point)`
//! passes without replacement; slot `t` of pass `k` holds shuffled member
//! `(k * num_point + t) mod m`, so the last pass is filled up from the start
//! (a block smaller than a pass repeats its members cyclically, and each slot
//! weighs `1 / multiplicity` so a repeated point counts once). The shuffle
//! sorts the members by a splitmix64 chain of `seed`, the block's grid
//! position `(i, j)` and the member's rank in scene order: a pure function
//! of the block's members, so a tile holding them all gets the same passes.

use rayon::prelude::*;

use super::grid::{blocks_per_axis, mix, AxisRule, MAX_MEMBERSHIPS};
use crate::error::{Error, Result};
use crate::{memory, parallel};

/// How a scene is covered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoverOptions {
    pub block_size: f64,
    /// Distance between block origins, in `(0, block_size]`.
    pub stride: f64,
    /// Points per pass (at least 1).
    pub num_point: usize,
    pub seed: u64,
}

impl CoverOptions {
    pub fn validate(&self) -> Result<()> {
        if !(self.block_size.is_finite() && self.block_size > 0.0) {
            return Err(Error::invalid(format!("block_size must be a positive number of metres, got {}", self.block_size)));
        }
        if !(self.stride.is_finite() && self.stride > 0.0 && self.stride <= self.block_size) {
            return Err(Error::invalid(format!(
                "stride must be in (0, block_size = {}] so that the blocks cover every point, got {}",
                self.block_size, self.stride
            )));
        }
        if self.num_point == 0 {
            return Err(Error::invalid("num_point must be at least 1, got 0"));
        }
        Ok(())
    }
}

/// The blocks and passes of a scene (or of a tile of it), row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Cover {
    pub num_point: usize,
    /// (B,) each block's grid position (i, j), in increasing `i * ny + j`.
    pub grid: Vec<[i64; 2]>,
    /// (B,) members of each block.
    pub counts: Vec<i64>,
    /// (P,) the block of each pass (non-decreasing).
    pub pass_block: Vec<i64>,
    /// (P, num_point) the points of each pass (indices into the scene), shuffled.
    pub pass_points: Vec<i64>,
    /// (P, num_point) `1 / multiplicity` of the slot's point within its pass.
    pub pass_weights: Vec<f32>,
}

impl Cover {
    pub fn len(&self) -> usize {
        self.grid.len()
    }

    pub fn is_empty(&self) -> bool {
        self.grid.is_empty()
    }

    pub fn num_passes(&self) -> usize {
        self.pass_block.len()
    }
}

/// A point's cells along x and y, inclusive: `[x low, x high, y low, y high]`.
type Span = [u32; 4];

/// Covers the points `xy` (float64, shifted to the scene's minimum corner).
///
/// `maxima`: the whole scene's largest x, y in the same frame (they fix the
/// grid). `core`: only the blocks holding at least one of these points are
/// covered (a tile's core; its other points are the halo).
pub fn cover_scene(xy: &[[f64; 2]], maxima: [f64; 2], core: Option<&[bool]>, options: &CoverOptions) -> Result<Cover> {
    options.validate()?;
    if xy.len() >= u32::MAX as usize {
        return Err(Error::invalid(format!("{} points in one covering (at most {}); label the scene tile by tile", xy.len(), u32::MAX - 1)));
    }
    if let Some(core) = core {
        if core.len() != xy.len() {
            return Err(Error::invalid(format!("core holds {} flags for {} points; pass one per point", core.len(), xy.len())));
        }
    }
    check_coordinates(xy)?;
    let mut cover = Cover { num_point: options.num_point, ..Cover::default() };
    if xy.is_empty() {
        return Ok(cover);
    }
    let mut per_axis = [0usize; 2];
    for axis in 0..2 {
        per_axis[axis] = blocks_per_axis(maxima[axis], options.block_size, options.stride).ok_or_else(|| {
            Error::invalid(format!(
                "the scene reaches {:e} m along {}: {} m blocks every {} m are too many; is it in metres?",
                maxima[axis],
                ["x", "y"][axis],
                options.block_size,
                options.stride
            ))
        })?;
    }
    let [nx, ny] = per_axis;
    let spans = point_spans(xy, options, [nx, ny])?;
    let total: u64 = spans.iter().map(|s| u64::from(s[1] - s[0] + 1) * u64::from(s[3] - s[2] + 1)).sum();
    if total > MAX_MEMBERSHIPS {
        return Err(Error::invalid(format!(
            "{} m blocks every {} m put the points in {total} blocks in all (at most {MAX_MEMBERSHIPS}); use a stride nearer the block size",
            options.block_size, options.stride
        )));
    }
    // Blocks as (cell, start, count) over `members`, each run in scene order.
    let (members, mut blocks) = if nx.saturating_mul(ny) <= (total as usize).max(1 << 16) {
        bucket_dense(&spans, nx * ny, ny, total as usize)?
    } else {
        bucket_sparse(&spans, ny, total as usize)?
    };
    if let Some(core) = core {
        blocks = parallel::install(|| {
            blocks.into_par_iter().filter(|&(_, start, n)| members[start..start + n].iter().any(|&p| core[p as usize])).collect()
        })?;
    }
    let num_point = options.num_point;
    let mut pass_block = Vec::new();
    for (b, &(_, _, n)) in blocks.iter().enumerate() {
        pass_block.extend(std::iter::repeat_n(b as i64, n.div_ceil(num_point)));
    }
    let slots = pass_block.len() * num_point;
    let mut pass_points: Vec<i64> = memory::try_with_capacity(slots, || format!("the {} passes of {num_point} points", pass_block.len()))?;
    pass_points.resize(slots, 0);
    let mut pass_weights: Vec<f32> = memory::try_with_capacity(slots, || format!("the weights of {} passes", pass_block.len()))?;
    pass_weights.resize(slots, 1.0);
    // Each block's own rows of the outputs, to fill them in parallel.
    let mut rows = Vec::with_capacity(blocks.len());
    let (mut points_rest, mut weights_rest) = (&mut pass_points[..], &mut pass_weights[..]);
    for &(_, _, n) in &blocks {
        let len = n.div_ceil(num_point) * num_point;
        let (points, after_points) = points_rest.split_at_mut(len);
        let (weights, after_weights) = weights_rest.split_at_mut(len);
        rows.push((points, weights));
        (points_rest, weights_rest) = (after_points, after_weights);
    }
    let seed = options.seed;
    parallel::install(|| {
        rows.into_par_iter().zip(blocks.par_iter()).for_each_init(Vec::new, |keyed: &mut Vec<(u64, u32)>, ((points, weights), &(cell, start, n))| {
            let (i, j) = ((cell / ny) as u64, (cell % ny) as u64);
            let block_key = mix(mix(mix(seed) ^ i) ^ j);
            keyed.clear();
            keyed.extend((0..n).map(|rank| (mix(block_key ^ rank as u64), rank as u32)));
            // Ties of the 64-bit keys (never seen) fall back to scene order.
            keyed.sort_unstable();
            for (slot, point) in points.iter_mut().enumerate() {
                *point = i64::from(members[start + keyed[slot % n].1 as usize]);
            }
            if n < num_point {
                // Slot t holds member t mod n, which the pass holds
                // num_point / n times, once more where t mod n < num_point mod n.
                for (slot, weight) in weights.iter_mut().enumerate() {
                    let multiplicity = num_point / n + usize::from(slot % n < num_point % n);
                    *weight = (1.0 / multiplicity as f64) as f32;
                }
            }
        })
    })?;
    cover.grid = blocks.iter().map(|&(cell, _, _)| [(cell / ny) as i64, (cell % ny) as i64]).collect();
    cover.counts = blocks.iter().map(|&(_, _, n)| n as i64).collect();
    cover.pass_block = pass_block;
    cover.pass_points = pass_points;
    cover.pass_weights = pass_weights;
    Ok(cover)
}

/// Refuses a non-finite or negative coordinate, naming the point.
fn check_coordinates(xy: &[[f64; 2]]) -> Result<()> {
    if let Some(bad) = xy.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(Error::invalid(format!("xy holds a non-finite value at point {bad}; drop or repair such points first")));
    }
    if let Some(bad) = xy.iter().position(|p| p[0] < 0.0 || p[1] < 0.0) {
        return Err(Error::invalid(format!(
            "xy holds a negative coordinate at point {bad}: shift the scene to its minimum corner first"
        )));
    }
    Ok(())
}

/// Every point's cells along each axis by the grid's rule; a point outside
/// every closed square gets its half-open cell along both axes.
fn point_spans(xy: &[[f64; 2]], options: &CoverOptions, [nx, ny]: [usize; 2]) -> Result<Vec<Span>> {
    let x_rule = AxisRule { cells: nx, block_size: options.block_size, stride: options.stride };
    let y_rule = AxisRule { cells: ny, ..x_rule };
    let cell_of = |v: f64, n: usize| ((v / options.stride).floor() as usize).min(n - 1) as u32;
    parallel::install(|| {
        xy.par_iter()
            .map(|&[x, y]| match (x_rule.range(x), y_rule.range(y)) {
                (Some((xl, xh)), Some((yl, yh))) => [xl as u32, xh as u32, yl as u32, yh as u32],
                _ => {
                    let (fx, fy) = (cell_of(x, nx), cell_of(y, ny));
                    [fx, fx, fy, fy]
                }
            })
            .collect()
    })
}

/// The cells of a span, `i * ny + j`, x outer.
fn span_cells(span: Span, ny: usize) -> impl Iterator<Item = usize> {
    (span[0] as usize..=span[1] as usize).flat_map(move |i| (span[2] as usize..=span[3] as usize).map(move |j| i * ny + j))
}

type Buckets = (Vec<u32>, Vec<(usize, usize, usize)>);

/// A counting sort over every cell of the grid (grids with no more cells
/// than memberships): members of a cell in scene order.
fn bucket_dense(spans: &[Span], cells: usize, ny: usize, total: usize) -> Result<Buckets> {
    let mut starts: Vec<u32> = memory::try_with_capacity(cells + 1, || format!("the counts of {cells} grid cells"))?;
    starts.resize(cells + 1, 0);
    for &span in spans {
        for cell in span_cells(span, ny) {
            starts[cell + 1] += 1;
        }
    }
    for c in 0..cells {
        starts[c + 1] += starts[c];
    }
    let mut cursor = starts.clone();
    let mut members: Vec<u32> = memory::try_with_capacity(total, || format!("{total} block memberships"))?;
    members.resize(total, 0);
    for (point, &span) in spans.iter().enumerate() {
        for cell in span_cells(span, ny) {
            members[cursor[cell] as usize] = point as u32;
            cursor[cell] += 1;
        }
    }
    let blocks = (0..cells)
        .filter(|&c| starts[c + 1] > starts[c])
        .map(|c| (c, starts[c] as usize, (starts[c + 1] - starts[c]) as usize))
        .collect();
    Ok((members, blocks))
}

/// A sort of the (cell, point) memberships, for grids with far more cells
/// than points (a scan kilometres wide): memory follows the memberships.
fn bucket_sparse(spans: &[Span], ny: usize, total: usize) -> Result<Buckets> {
    let mut pairs: Vec<u128> = memory::try_with_capacity(total, || format!("{total} block memberships"))?;
    for (point, &span) in spans.iter().enumerate() {
        pairs.extend(span_cells(span, ny).map(|cell| (cell as u128) << 32 | point as u128));
    }
    parallel::install(|| pairs.par_sort_unstable())?;
    let members: Vec<u32> = pairs.iter().map(|&pair| pair as u32).collect();
    let mut blocks = Vec::new();
    let mut at = 0;
    while at < pairs.len() {
        let cell = pairs[at] >> 32;
        let n = pairs[at..].partition_point(|&pair| pair >> 32 == cell);
        blocks.push((cell as usize, at, n));
        at += n;
    }
    Ok((members, blocks))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(block_size: f64, stride: f64, num_point: usize) -> CoverOptions {
        CoverOptions { block_size, stride, num_point, seed: 3 }
    }

    /// Members of every non-empty block by testing every point against every
    /// block's closed square (the rule itself), blocks in (i, j) order.
    fn by_scan(xy: &[[f64; 2]], maxima: [f64; 2], block: f64, stride: f64) -> Vec<([i64; 2], Vec<i64>)> {
        let nx = blocks_per_axis(maxima[0], block, stride).unwrap();
        let ny = blocks_per_axis(maxima[1], block, stride).unwrap();
        let mut out = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                let (x0, y0) = (i as f64 * stride, j as f64 * stride);
                let members: Vec<i64> = (0..xy.len())
                    .filter(|&p| x0 <= xy[p][0] && xy[p][0] <= x0 + block && y0 <= xy[p][1] && xy[p][1] <= y0 + block)
                    .map(|p| p as i64)
                    .collect();
                if !members.is_empty() {
                    out.push(([i as i64, j as i64], members));
                }
            }
        }
        out
    }

    fn lattice(n: usize, step: f64) -> Vec<[f64; 2]> {
        (0..n * n).map(|k| [(k / n) as f64 * step, (k % n) as f64 * step]).collect()
    }

    #[test]
    fn blocks_are_the_grid_rule_and_the_passes_see_every_member_once() {
        let xy = lattice(43, 0.1);
        let maxima = [4.2, 4.2];
        let cover = cover_scene(&xy, maxima, None, &options(1.0, 0.5, 16)).unwrap();
        let expected = by_scan(&xy, maxima, 1.0, 0.5);
        assert_eq!(cover.grid, expected.iter().map(|(g, _)| *g).collect::<Vec<_>>());
        for (b, (_, members)) in expected.iter().enumerate() {
            assert_eq!(cover.counts[b], members.len() as i64);
            let rows: Vec<i64> = (0..cover.num_passes())
                .filter(|&q| cover.pass_block[q] == b as i64)
                .flat_map(|q| cover.pass_points[q * 16..(q + 1) * 16].to_vec())
                .collect();
            assert_eq!(rows.len(), members.len().div_ceil(16) * 16);
            let mut first: Vec<i64> = rows[..members.len()].to_vec();
            first.sort_unstable();
            assert_eq!(&first, members);
        }
    }

    #[test]
    fn dense_and_sparse_bucketing_agree() {
        let xy = lattice(20, 0.13);
        let spans = point_spans(&xy, &options(1.0, 0.5, 8), [6, 6]).unwrap();
        let total = spans.iter().map(|s| ((s[1] - s[0] + 1) * (s[3] - s[2] + 1)) as usize).sum();
        assert_eq!(bucket_dense(&spans, 36, 6, total).unwrap(), bucket_sparse(&spans, 6, total).unwrap());
    }

    #[test]
    fn a_small_block_repeats_its_points_and_each_counts_once() {
        let xy = [[0.1, 0.1], [0.2, 0.3], [0.4, 0.2]];
        let cover = cover_scene(&xy, [0.4, 0.3], None, &options(1.0, 1.0, 8)).unwrap();
        assert_eq!(cover.num_passes(), 1);
        for p in 0..3 {
            let weight: f32 = (0..8).filter(|&t| cover.pass_points[t] == p).map(|t| cover.pass_weights[t]).sum();
            assert!((weight - 1.0).abs() < 1e-6, "point {p} weighs {weight}");
        }
    }

    #[test]
    fn a_point_in_no_closed_square_joins_its_half_open_cell() {
        // Seams of stride = block leave no double uncovered (the gaps found
        // are one ulp wide), but the last block's end is rounded like any
        // other: a point past it must still be labelled. Here the grid's
        // extent is smaller than the point's x, so no square holds it.
        let xy = [[0.2, 0.2], [1.7, 0.2]];
        let cover = cover_scene(&xy, [1.0, 0.2], None, &options(0.5, 0.5, 4)).unwrap();
        assert_eq!(cover.grid, vec![[0, 0], [1, 0]]);
        assert_eq!(cover.counts, vec![1, 1]);
        assert_eq!(&cover.pass_points[4..8], &[1, 1, 1, 1]);
    }

    #[test]
    fn a_tile_holding_a_blocks_members_gets_its_passes() {
        let xy = lattice(30, 0.1);
        let whole = cover_scene(&xy, [2.9, 2.9], None, &options(1.0, 0.5, 32)).unwrap();
        // The tile: the points with x <= 1.6 (blocks i = 0..=1 entirely), core x < 0.5.
        let tile: Vec<usize> = (0..xy.len()).filter(|&p| xy[p][0] <= 1.6).collect();
        let tile_xy: Vec<[f64; 2]> = tile.iter().map(|&p| xy[p]).collect();
        let core: Vec<bool> = tile_xy.iter().map(|p| p[0] < 0.5).collect();
        let part = cover_scene(&tile_xy, [2.9, 2.9], Some(&core), &options(1.0, 0.5, 32)).unwrap();
        assert!(part.grid.iter().all(|g| g[0] == 0));
        for (b, g) in part.grid.iter().enumerate() {
            let w = whole.grid.iter().position(|h| h == g).unwrap();
            let rows = |c: &Cover, b: usize, map: &dyn Fn(i64) -> i64| -> Vec<i64> {
                (0..c.num_passes()).filter(|&q| c.pass_block[q] == b as i64).flat_map(|q| c.pass_points[q * 32..(q + 1) * 32].iter().map(|&p| map(p)).collect::<Vec<_>>()).collect()
            };
            assert_eq!(rows(&part, b, &|p| tile[p as usize] as i64), rows(&whole, w, &|p| p));
        }
    }

    #[test]
    fn bad_input_is_refused() {
        assert!(cover_scene(&[[f64::NAN, 0.0]], [1.0, 1.0], None, &options(1.0, 0.5, 4)).is_err());
        assert!(cover_scene(&[[-1.0, 0.0]], [1.0, 1.0], None, &options(1.0, 0.5, 4)).is_err());
        assert!(cover_scene(&[[0.0, 0.0]], [1.0, 1.0], None, &options(1.0, 1.5, 4)).is_err());
        assert!(cover_scene(&[[0.0, 0.0]], [1.0, 1.0], Some(&[true, false]), &options(1.0, 0.5, 4)).is_err());
    }
}
