//! A block's points brought to `num_point` and written as the 9 feature
//! channels: the part every way of choosing blocks (the grid of
//! [`grid_blocks`](super::grid::grid_blocks), random crops) shares.

use std::str::FromStr;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::parallel;
use crate::sampling::resample_into;

/// How a block of `count` points is brought to `num_point`: the rules of
/// [`resample`](crate::sampling::resample) (`NoReplacement`, or PointNet's `sample_data`).
pub use crate::sampling::ResampleMode as Sampling;

/// The 9 channels of a block point. Both layouts are
/// `[cx, cy, z, r, g, b, x/max_x, y/max_y, z/max_z]` with colour in [0, 1] and
/// the scene's maxima; they differ in the centre of `cx, cy`.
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

/// How every block is sampled and written: its size (for the centre of
/// `cx, cy`), the sampling rule and the feature layout (the number of points
/// is the length of the rows written).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BlockSampling {
    pub block_size: f64,
    pub sampling: Sampling,
    pub features: Features,
}

/// Channels per point of a block's features.
pub const CHANNELS: usize = 9;

/// A point as sampling reads it: xyz, then colour and class. Sampled points
/// are read in random order, and one 16-byte record per point costs one cache
/// miss where three separate arrays would cost three.
pub(crate) type Record = ([f32; 3], [u8; 4]);

/// One block's rows of the output: `num_point` x 9 features, `num_point`
/// labels and scene indices.
pub(crate) struct BlockRows<'a> {
    pub features: &'a mut [f32],
    pub labels: &'a mut [u8],
    pub indices: &'a mut [i64],
}

/// Checks that a scene's arrays agree in length, fit u32 indices and its
/// points are finite, and returns its maxima (zero for a scene without points): the grid and the last
/// three feature channels depend on them.
pub(crate) fn scene_extent(xyz: &[[f32; 3]], rgb: &[[u8; 3]], label: &[u8]) -> Result<[f64; 3]> {
    if rgb.len() != xyz.len() || label.len() != xyz.len() {
        return Err(Error::invalid(format!(
            "xyz, rgb and label must hold the same number of points, got {}, {} and {}",
            xyz.len(),
            rgb.len(),
            label.len()
        )));
    }
    if xyz.is_empty() {
        return Ok([0.0; 3]);
    }
    // Members are kept as u32 point indices.
    if xyz.len() > u32::MAX as usize {
        return Err(Error::invalid(format!(
            "a scene of {} points is too large to cut into blocks (at most {}); split it first",
            xyz.len(),
            u32::MAX
        )));
    }
    // Finiteness, sign and maxima in one parallel pass: per chunk, its first
    // non-finite point, its first negative one (the grid starts at the
    // origin) and the maxima (plain comparisons, exact in float32).
    let scanned: Vec<(Option<usize>, Option<usize>, [f32; 3])> = parallel::install(|| {
        xyz.par_chunks(1 << 16)
            .enumerate()
            .map(|(k, chunk)| {
                let mut maxima = [f32::NEG_INFINITY; 3];
                let (mut finite, mut minimum) = (true, f32::INFINITY);
                for p in chunk {
                    for axis in 0..3 {
                        let v = p[axis];
                        finite &= v.is_finite();
                        minimum = minimum.min(v);
                        if v > maxima[axis] {
                            maxima[axis] = v;
                        }
                    }
                }
                // Positions are searched only in a chunk that has such a point.
                let first = |bad: fn(f32) -> bool| chunk.iter().position(|p| p.iter().any(|&v| bad(v))).map(|i| (k << 16) + i);
                let nonfinite = if finite { None } else { first(|v| !v.is_finite()) };
                let negative = if minimum < 0.0 { first(|v| v < 0.0) } else { None };
                (nonfinite, negative, maxima)
            })
            .collect()
    })?;
    // Worded as the extension words its own input checks.
    if let Some(bad) = scanned.iter().find_map(|&(nonfinite, _, _)| nonfinite) {
        let axis = xyz[bad].iter().position(|v| !v.is_finite()).unwrap_or(0);
        return Err(Error::invalid(format!(
            "xyz holds a non-finite value ({}) at index [{bad}, {axis}]; drop or repair such points first",
            xyz[bad][axis]
        )));
    }
    if let Some(bad) = scanned.iter().find_map(|&(_, negative, _)| negative) {
        let axis = xyz[bad].iter().position(|&v| v < 0.0).unwrap_or(0);
        return Err(Error::invalid(format!(
            "xyz holds a negative coordinate ({}) at index [{bad}, {axis}]: blocks are cut on a grid \
             from the origin, so a scene must be shifted to its minimum corner first \
             (xyz - xyz.min(axis=0), as load_room and read_scene do)",
            xyz[bad][axis]
        )));
    }
    let mut maxima = [f64::NEG_INFINITY; 3];
    for (_, _, chunk_maxima) in &scanned {
        for axis in 0..3 {
            // In chunk order, as a serial scan would take them.
            let v = f64::from(chunk_maxima[axis]);
            if v > maxima[axis] {
                maxima[axis] = v;
            }
        }
    }
    Ok(maxima)
}

/// Checks that an output holds `blocks` blocks of `num_point` rows each.
pub(crate) fn check_output(blocks: usize, num_point: usize, features: &[f32], labels: &[u8], indices: &[i64]) -> Result<()> {
    let rows = blocks * num_point;
    if features.len() != rows * CHANNELS || labels.len() != rows || indices.len() != rows {
        return Err(Error::invalid(format!(
            "{blocks} blocks of {num_point} points need {} feature values, {rows} labels and {rows} indices; got {}, {} and {}",
            rows * CHANNELS,
            features.len(),
            labels.len(),
            indices.len()
        )));
    }
    Ok(())
}

/// The output cut into each block's rows, as a parallel iterator.
pub(crate) fn par_block_rows<'a>(
    num_point: usize,
    features: &'a mut [f32],
    labels: &'a mut [u8],
    indices: &'a mut [i64],
) -> impl IndexedParallelIterator<Item = BlockRows<'a>> {
    features
        .par_chunks_mut(num_point * CHANNELS)
        .zip(labels.par_chunks_mut(num_point))
        .zip(indices.par_chunks_mut(num_point))
        .map(|((features, labels), indices)| BlockRows { features, labels, indices })
}

/// Samples blocks of one scene and writes their rows.
pub(crate) struct BlockWriter {
    records: Vec<Record>,
    /// Colour channels by table: the same float32 values as `(v / 255.0) as
    /// f32` in float64, without three divisions per point.
    colour: [f32; 256],
    scales: [Quotient; 3],
    block_size: f64,
    sampling: Sampling,
    features: Features,
}

impl BlockWriter {
    /// `maxima`: the scene's maxima, by which the last three channels are
    /// normalised.
    pub fn new(xyz: &[[f32; 3]], rgb: &[[u8; 3]], label: &[u8], maxima: [f64; 3], options: BlockSampling) -> Result<Self> {
        let records = parallel::install(|| {
            xyz.par_iter()
                .zip(rgb.par_iter())
                .zip(label.par_iter())
                .map(|((p, c), &l)| (*p, [c[0], c[1], c[2], l]))
                .collect()
        })?;
        Ok(BlockWriter {
            records,
            colour: std::array::from_fn(|v| (v as f64 / 255.0) as f32),
            scales: maxima.map(Quotient::new),
            block_size: options.block_size,
            sampling: options.sampling,
            features: options.features,
        })
    }

    /// Point `i`'s float32 coordinates.
    #[inline]
    pub fn point(&self, i: usize) -> [f32; 3] {
        self.records[i].0
    }

    /// Samples the block whose members (scene indices, increasing) are
    /// `inside` and whose origin is `origin`, drawing from `seed`; `scratch`
    /// is a buffer kept between blocks.
    pub fn write(&self, inside: &[u32], seed: u64, origin: [f64; 2], scratch: &mut Vec<Record>, rows: BlockRows<'_>) -> Result<()> {
        let BlockRows { features, labels, indices } = rows;
        // The picks are drawn into the block's index rows, then mapped from
        // positions among the members to scene indices in place.
        resample_into(inside.len(), seed, self.sampling, indices)?;
        for slot in indices.iter_mut() {
            *slot = i64::from(inside[*slot as usize]);
        }
        // One random pass gathers the sampled records, in a loop that does
        // nothing else, so that many reads are in flight at once; the
        // features are then written from this block-sized buffer.
        scratch.clear();
        scratch.extend(indices.iter().map(|&at| self.records[at as usize]));
        // The minimum in float32 is the float64 minimum: the conversion is
        // exact and order-preserving.
        let (mut min_x, mut min_y) = (f32::INFINITY, f32::INFINITY);
        for (point, _) in scratch.iter() {
            min_x = min_x.min(point[0]);
            min_y = min_y.min(point[1]);
        }
        let half = self.block_size / 2.0;
        let (centre_x, centre_y) = match self.features {
            Features::Centered => (origin[0] + half, origin[1] + half),
            Features::PointNet => (f64::from(min_x) + half, f64::from(min_y) + half),
        };
        let (colour, scales) = (&self.colour, &self.scales);
        for ((row, &(point, [r, g, b, class])), label_slot) in
            features.chunks_exact_mut(CHANNELS).zip(scratch.iter()).zip(labels.iter_mut())
        {
            let [x, y, z] = point;
            row[0] = (f64::from(x) - centre_x) as f32;
            row[1] = (f64::from(y) - centre_y) as f32;
            row[2] = z;
            row[3] = colour[r as usize];
            row[4] = colour[g as usize];
            row[5] = colour[b as usize];
            row[6] = scales[0].of(x);
            row[7] = scales[1].of(y);
            row[8] = scales[2].of(z);
            *label_slot = class;
        }
        Ok(())
    }
}

/// `(v / max) as f32` in float64 (0 where `max <= 0`), mostly by a
/// multiplication: `v * (1 / max)` is within a few float64 ulps of the
/// rounded quotient, so both round to the same float32 unless they lie next
/// to a float32 rounding boundary (a midpoint between two float32 values),
/// which the low bits of the product tell; there, and for results in
/// float32's subnormal range, the quotient is computed by division.
#[derive(Clone, Copy)]
pub(crate) struct Quotient {
    max: f64,
    /// `max > 0`; otherwise every quotient is 0.
    positive: bool,
    reciprocal: f64,
}

impl Quotient {
    pub(crate) fn new(max: f64) -> Self {
        Quotient { max, positive: max > 0.0, reciprocal: 1.0 / max }
    }

    #[inline]
    pub(crate) fn of(self, v: f32) -> f32 {
        if !self.positive {
            return 0.0;
        }
        let v = f64::from(v);
        let product = v * self.reciprocal;
        // Bits of the float64 mantissa below float32's last bit; the midpoint
        // between two float32 values has them at 1 << 28.
        let dropped = product.to_bits() & ((1 << 29) - 1);
        let near_midpoint = dropped.wrapping_sub((1 << 28) - 16) <= 32;
        if near_midpoint || product.abs() < f64::from(f32::MIN_POSITIVE) {
            return (v / self.max) as f32;
        }
        product as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quotient_equals_the_float64_division_rounded() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for max in [12.0f32, 9.0, 3.0, 2.999, 0.1, 1e-30, 7.123_457, 0.0, -1.0] {
            let q = Quotient::new(f64::from(max));
            let expected = |v: f32| if max > 0.0 { (f64::from(v) / f64::from(max)) as f32 } else { 0.0 };
            for _ in 0..200_000 {
                let v = if rng.random_bool(0.5) { rng.random_range(-1.0..13.0f32) } else { f32::from_bits(rng.random()) };
                if v.is_finite() {
                    assert_eq!(q.of(v).to_bits(), expected(v).to_bits(), "{v} / {max}");
                }
            }
            // Quotients at or next to float32 midpoints: v = (m ± ulp) * max.
            for _ in 0..20_000 {
                let m = rng.random_range(0.0..1.0f32);
                let mid = (f64::from(m) + f64::from(f32::from_bits(m.to_bits() + 1))) / 2.0;
                for d in -2i32..=2 {
                    let v = (mid * f64::from(max)) as f32;
                    let v = f32::from_bits((v.to_bits() as i32 + d) as u32);
                    if v.is_finite() {
                        assert_eq!(q.of(v).to_bits(), expected(v).to_bits(), "{v} / {max}");
                    }
                }
            }
        }
    }
}
