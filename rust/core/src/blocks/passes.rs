//! The network input of inference passes: for each pass of a covering
//! ([`super::cover`]), its points' 9 channels written as the training blocks
//! write them (the same float64 rules, rounded once, so a pass holding a
//! training block's points gets that block's features bit for bit), the
//! first `channels` of them kept, in the k-d order of channels 0-2 (as
//! training's `KDOrder`); with each slot's scene index and weight permuted
//! alike, for the averaging.
//!
//! One pass is gathered, written, ordered and permuted by one thread in
//! pass-sized buffers, so a batch costs its points once.

use rayon::prelude::*;

use super::features::{Features, Quotient, CHANNELS};
use crate::error::{Error, Result};
use crate::kd_order::KdWorkspace;
use crate::{memory, parallel};

/// What every pass of one scene shares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassLayout {
    /// Block side (the centre of `cx, cy` is `min + block_size / 2`).
    pub block_size: f64,
    pub features: Features,
    /// The scene's maxima of `xyz`, by which the last three channels are
    /// normalised (0 where a maximum is not positive).
    pub maxima: [f64; 3],
    /// Channels kept: 3 (`xyz`), 6 (`xyzrgb`) or 9 (`pointnet9`).
    pub channels: usize,
}

/// `P` passes of `num_point` slots each, row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PassInputs {
    /// (P, num_point, channels) float32 in k-d order.
    pub points: Vec<f32>,
    /// (P, num_point) the scene index of each slot, in the same order.
    pub index: Vec<i64>,
    /// (P, num_point) the weight of each slot, in the same order.
    pub weight: Vec<f32>,
}

/// The network input of passes.
///
/// `xyz`: the scene's float32 points shifted to its minimum corner; `rgb`:
/// their colours, or `None` (colour channels 0, for a network that reads
/// none); `pass_points`, `pass_weights`: (P, num_point) from the covering;
/// `origins`: (P,) each pass's block origin.
pub fn pass_inputs(
    xyz: &[[f32; 3]],
    rgb: Option<&[[u8; 3]]>,
    pass_points: &[i64],
    pass_weights: &[f32],
    origins: &[[f64; 2]],
    num_point: usize,
    layout: &PassLayout,
) -> Result<PassInputs> {
    let passes = origins.len();
    if num_point == 0 || pass_points.len() != passes * num_point || pass_weights.len() != passes * num_point {
        return Err(Error::invalid(format!(
            "{passes} passes of {num_point} points need {} indices and weights; got {} and {}",
            passes * num_point,
            pass_points.len(),
            pass_weights.len()
        )));
    }
    if !matches!(layout.channels, 3 | 6 | 9) {
        return Err(Error::invalid(format!("channels must be 3, 6 or 9, got {}", layout.channels)));
    }
    if let Some(rgb) = rgb {
        if rgb.len() != xyz.len() {
            return Err(Error::invalid(format!("{} colours for {} points", rgb.len(), xyz.len())));
        }
    }
    if let Some(bad) = pass_points.iter().position(|&p| p < 0 || p as u64 >= xyz.len() as u64) {
        return Err(Error::invalid(format!(
            "pass slot {bad} names point {} of a scene of {} points",
            pass_points[bad],
            xyz.len()
        )));
    }
    let channels = layout.channels;
    let mut out = PassInputs {
        points: memory::try_vec(passes * num_point * channels, 0.0f32, || format!("the input of {passes} passes"))?,
        index: memory::try_vec(passes * num_point, 0i64, || format!("the indices of {passes} passes"))?,
        weight: memory::try_vec(passes * num_point, 0.0f32, || format!("the weights of {passes} passes"))?,
    };
    let colour: [f32; 256] = std::array::from_fn(|v| (v as f64 / 255.0) as f32);
    let scales = layout.maxima.map(Quotient::new);
    let half = layout.block_size / 2.0;
    parallel::install(|| {
        out.points
            .par_chunks_mut(num_point * channels)
            .zip(out.index.par_chunks_mut(num_point))
            .zip(out.weight.par_chunks_mut(num_point))
            .enumerate()
            .try_for_each_init(
                || (Vec::<[f32; CHANNELS]>::new(), Vec::<[f32; 3]>::new(), KdWorkspace::default()),
                |(rows, heads, kd), (q, ((points, index), weight))| -> Result<()> {
                    let slots = &pass_points[q * num_point..(q + 1) * num_point];
                    let (mut min_x, mut min_y) = (f32::INFINITY, f32::INFINITY);
                    for &p in slots {
                        let [x, y, _] = xyz[p as usize];
                        min_x = min_x.min(x);
                        min_y = min_y.min(y);
                    }
                    // The float32 minimum is the float64 one (exact, monotone conversion).
                    let (centre_x, centre_y) = match layout.features {
                        Features::PointNet => (f64::from(min_x) + half, f64::from(min_y) + half),
                        Features::Centered => (origins[q][0] + half, origins[q][1] + half),
                    };
                    rows.clear();
                    heads.clear();
                    for &p in slots {
                        let [x, y, z] = xyz[p as usize];
                        let (r, g, b) = match rgb {
                            Some(rgb) => {
                                let [r, g, b] = rgb[p as usize];
                                (colour[r as usize], colour[g as usize], colour[b as usize])
                            }
                            None => (0.0, 0.0, 0.0),
                        };
                        let row = [
                            (f64::from(x) - centre_x) as f32,
                            (f64::from(y) - centre_y) as f32,
                            z,
                            r,
                            g,
                            b,
                            scales[0].of(x),
                            scales[1].of(y),
                            scales[2].of(z),
                        ];
                        heads.push([row[0], row[1], row[2]]);
                        rows.push(row);
                    }
                    let order = kd.order(heads)?;
                    for (slot, &at) in order.iter().enumerate() {
                        let at = at as usize;
                        points[slot * channels..(slot + 1) * channels].copy_from_slice(&rows[at][..channels]);
                        index[slot] = slots[at];
                        weight[slot] = pass_weights[q * num_point + at];
                    }
                    Ok(())
                },
            )
    })??;
    Ok(out)
}

/// Adds each slot's probabilities, times its weight, to its point's sums,
/// and the weight to its count, in float64 and in slot order (a point's
/// passes are summed in the order of the covering, whatever batches or
/// tiles carried them, so a tiled run sums exactly as an untiled one).
///
/// `sums`: (N, K); `counts`: (N,); `index`, `weight`: (M,) slots;
/// `probabilities`: (M, K).
pub fn accumulate(sums: &mut [f64], counts: &mut [f64], index: &[i64], probabilities: &[f32], weight: &[f32]) -> Result<()> {
    let (n, m) = (counts.len(), index.len());
    if n == 0 || sums.len() % n != 0 || weight.len() != m || probabilities.len() != m * (sums.len() / n) {
        return Err(Error::invalid(format!(
            "accumulate: sums of {} values over {n} points, {m} slots with {} weights and {} probabilities do not agree",
            sums.len(),
            weight.len(),
            probabilities.len()
        )));
    }
    let k = sums.len() / n;
    if let Some(bad) = index.iter().position(|&p| p < 0 || p as u64 >= n as u64) {
        return Err(Error::invalid(format!("accumulate: slot {bad} names point {} of {n}", index[bad])));
    }
    for ((&p, &w), row) in index.iter().zip(weight).zip(probabilities.chunks_exact(k)) {
        let (p, w) = (p as usize, f64::from(w));
        for (sum, &v) in sums[p * k..(p + 1) * k].iter_mut().zip(row) {
            *sum += f64::from(v) * w;
        }
        counts[p] += w;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kd_order::kd_order;

    #[test]
    fn a_pass_is_its_points_channels_in_kd_order() {
        let xyz: Vec<[f32; 3]> = (0..40).map(|k| [(k % 7) as f32 * 0.13, (k / 7) as f32 * 0.11, (k % 5) as f32 * 0.3]).collect();
        let rgb: Vec<[u8; 3]> = (0..40).map(|k| [k as u8 * 3, 255 - k as u8, 7]).collect();
        let points: Vec<i64> = (0..16).map(|k| (k * 5 % 40) as i64).chain((0..16).map(|k| (39 - k) as i64)).collect();
        let weights: Vec<f32> = (0..32).map(|k| 1.0 / (1 + k % 3) as f32).collect();
        let layout = PassLayout { block_size: 1.0, features: Features::PointNet, maxima: [0.78, 0.55, 1.2], channels: 9 };
        let out = pass_inputs(&xyz, Some(&rgb), &points, &weights, &[[0.0, 0.0], [0.5, 0.0]], 16, &layout).unwrap();
        for q in 0..2 {
            let slots = &points[q * 16..(q + 1) * 16];
            let min_x = slots.iter().map(|&p| f64::from(xyz[p as usize][0])).fold(f64::INFINITY, f64::min);
            let min_y = slots.iter().map(|&p| f64::from(xyz[p as usize][1])).fold(f64::INFINITY, f64::min);
            let rows: Vec<[f32; 9]> = slots
                .iter()
                .map(|&p| {
                    let ([x, y, z], [r, g, b]) = (xyz[p as usize], rgb[p as usize]);
                    let c = |v: u8| (f64::from(v) / 255.0) as f32;
                    let s = |v: f32, m: f64| (f64::from(v) / m) as f32;
                    [
                        (f64::from(x) - (min_x + 0.5)) as f32,
                        (f64::from(y) - (min_y + 0.5)) as f32,
                        z,
                        c(r),
                        c(g),
                        c(b),
                        s(x, 0.78),
                        s(y, 0.55),
                        s(z, 1.2),
                    ]
                })
                .collect();
            let heads: Vec<[f32; 3]> = rows.iter().map(|r| [r[0], r[1], r[2]]).collect();
            let order = kd_order(&heads).unwrap();
            for (slot, &at) in order.iter().enumerate() {
                let at = at as usize;
                let base = (q * 16 + slot) * 9;
                assert_eq!(&out.points[base..base + 9], &rows[at][..]);
                assert_eq!(out.index[q * 16 + slot], slots[at]);
                assert_eq!(out.weight[q * 16 + slot], weights[q * 16 + at]);
            }
        }
        let three = pass_inputs(&xyz, None, &points, &weights, &[[0.0, 0.0], [0.5, 0.0]], 16, &PassLayout { channels: 3, ..layout }).unwrap();
        assert_eq!(three.points.len(), 32 * 3);
        assert_eq!(three.index, out.index);
    }

    #[test]
    fn bad_passes_are_refused() {
        let xyz = [[0.0f32; 3]; 4];
        let layout = PassLayout { block_size: 1.0, features: Features::PointNet, maxima: [1.0; 3], channels: 9 };
        assert!(pass_inputs(&xyz, None, &[0, 1, 2, 9], &[1.0; 4], &[[0.0, 0.0]], 4, &layout).is_err());
        assert!(pass_inputs(&xyz, None, &[0, 1, 2], &[1.0; 3], &[[0.0, 0.0]], 4, &layout).is_err());
        assert!(pass_inputs(&xyz, None, &[0, 1, 2, 3], &[1.0; 4], &[[0.0, 0.0]], 4, &PassLayout { channels: 4, ..layout }).is_err());
    }
}
