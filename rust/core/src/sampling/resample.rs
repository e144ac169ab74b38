//! Resampling a cloud of `n` points to exactly `num_point` indices.

use std::str::FromStr;

use rand::seq::index;
use rand::{Rng, RngCore};

use crate::error::{Error, Result};
use crate::{memory, random};

/// How [`resample`] draws indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResampleMode {
    /// `n >= num_point`: `num_point` distinct indices in random order.
    /// `n < num_point`: every index, then extra copies spread as evenly as
    /// possible (each index appears ⌊num_point/n⌋ or ⌈num_point/n⌉ times),
    /// the indices that get one copy more chosen at random.
    NoReplacement,
    /// PointNet's `sample_data`: `n == num_point` keeps `0..n` in order;
    /// `n > num_point` draws `num_point` indices *with* replacement;
    /// `n < num_point` keeps `0..n` and appends `num_point - n` indices drawn
    /// with replacement.
    PointNet,
}

impl ResampleMode {
    /// The name users pass (`"no-replacement"`, `"pointnet"`).
    pub fn as_str(self) -> &'static str {
        match self {
            ResampleMode::NoReplacement => "no-replacement",
            ResampleMode::PointNet => "pointnet",
        }
    }
}

impl FromStr for ResampleMode {
    type Err = Error;

    fn from_str(text: &str) -> Result<Self> {
        match text {
            "no-replacement" => Ok(ResampleMode::NoReplacement),
            "pointnet" => Ok(ResampleMode::PointNet),
            other => Err(Error::invalid(format!(
                "unknown sampling mode {other:?}; use \"no-replacement\" or \"pointnet\""
            ))),
        }
    }
}

fn check(n: usize, num_point: usize) -> Result<()> {
    if n == 0 {
        return Err(Error::invalid(format!(
            "cannot resample an empty cloud (n = 0) to {num_point} points"
        )));
    }
    if num_point == 0 {
        return Err(Error::invalid("num_point must be at least 1, got 0"));
    }
    Ok(())
}

/// `num_point` indices into `n` points, deterministic for `seed`.
pub fn resample(n: usize, num_point: usize, seed: u64, mode: ResampleMode) -> Result<Vec<i64>> {
    check(n, num_point)?;
    let mut indices = memory::try_vec(num_point, 0, || {
        format!("resample(n = {n}, num_point = {num_point}): {num_point} int64 indices")
    })?;
    resample_into(n, seed, mode, &mut indices)?;
    Ok(indices)
}

/// [`resample`] into `out` (`num_point = out.len()` indices), for callers that
/// draw many samples into buffers they already have (a block's output rows).
pub fn resample_into(n: usize, seed: u64, mode: ResampleMode, out: &mut [i64]) -> Result<()> {
    let num_point = out.len();
    check(n, num_point)?;
    // rand's sampling without replacement keeps up to about twice the drawn
    // count in its own buffers (allocated infallibly): check that it fits.
    let distinct = if n >= num_point { num_point } else { num_point % n };
    if mode == ResampleMode::NoReplacement {
        memory::check_request::<[u64; 2]>(distinct, || {
            format!("resample(n = {n}, num_point = {num_point}): drawing {distinct} distinct indices")
        })?;
    }
    let mut rng = random::generator(seed, 0);
    let identity = |out: &mut [i64]| out.iter_mut().enumerate().for_each(|(i, slot)| *slot = (i % n) as i64);
    match mode {
        ResampleMode::PointNet if n == num_point => identity(out),
        ResampleMode::PointNet if n > num_point => out.iter_mut().for_each(|slot| *slot = below(&mut rng, n) as i64),
        ResampleMode::PointNet => {
            identity(&mut out[..n]);
            out[n..].iter_mut().for_each(|slot| *slot = below(&mut rng, n) as i64);
        }
        ResampleMode::NoReplacement if n >= num_point => {
            out.iter_mut().zip(index::sample(&mut rng, n, num_point)).for_each(|(slot, i)| *slot = i as i64);
        }
        ResampleMode::NoReplacement => {
            // Every point num_point / n times, in order, then distinct extras.
            let whole = num_point - num_point % n;
            identity(&mut out[..whole]);
            out[whole..].iter_mut().zip(index::sample(&mut rng, n, num_point % n)).for_each(|(slot, i)| *slot = i as i64);
        }
    }
    Ok(())
}

/// `rng.random_range(0..n)`, inlined: for `n < 2^32` rand 0.9 draws a
/// `u32` and takes the high half of its product with `n`, with one more draw
/// to correct the rare biased case (`UniformInt::<u32>::sample_single`);
/// the same arithmetic here, so the indices are the same (a test checks it in
/// lockstep against rand), without a call and its checks per index.
#[inline]
fn below(rng: &mut random::Generator, n: usize) -> usize {
    if n > u32::MAX as usize {
        return rng.random_range(0..n);
    }
    let range = n as u32;
    let product = u64::from(rng.next_u32()) * u64::from(range);
    let (mut result, low) = ((product >> 32) as u32, product as u32);
    if low > range.wrapping_neg() {
        let correction = ((u64::from(rng.next_u32()) * u64::from(range)) >> 32) as u32;
        result += u32::from(low.checked_add(correction).is_none());
    }
    result as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inlined_draws_equal_rands_random_range() {
        for seed in 0..20u64 {
            for n in [1usize, 2, 3, 7, 100, 4095, 4097, 10_000, 65_537, 1 << 20, 3_000_000_019, u32::MAX as usize, 1 << 40] {
                let (mut ours, mut theirs) = (random::generator(seed, 0), random::generator(seed, 0));
                for _ in 0..2_000 {
                    assert_eq!(below(&mut ours, n), theirs.random_range(0..n), "seed {seed}, n {n}");
                }
            }
        }
    }

    fn counts(indices: &[i64], n: usize) -> Vec<usize> {
        let mut c = vec![0; n];
        for &i in indices {
            c[i as usize] += 1;
        }
        c
    }

    #[test]
    fn no_replacement_draws_distinct_indices() {
        let idx = resample(1000, 300, 7, ResampleMode::NoReplacement).unwrap();
        assert_eq!(idx.len(), 300);
        assert!(counts(&idx, 1000).iter().all(|&c| c <= 1));
    }

    #[test]
    fn oversampling_keeps_every_point_and_spreads_copies() {
        let idx = resample(10, 25, 1, ResampleMode::NoReplacement).unwrap();
        let c = counts(&idx, 10);
        assert!(c.iter().all(|&k| k == 2 || k == 3), "{c:?}");
        assert_eq!(c.iter().sum::<usize>(), 25);
    }

    #[test]
    fn pointnet_mode_matches_pointnet() {
        assert_eq!(resample(5, 5, 3, ResampleMode::PointNet).unwrap(), vec![0, 1, 2, 3, 4]);
        let up = resample(5, 9, 3, ResampleMode::PointNet).unwrap();
        assert_eq!(&up[..5], &[0, 1, 2, 3, 4]);
        assert!(up[5..].iter().all(|&i| (0..5).contains(&i)));
        // Down-sampling with replacement: 200 draws from 256 repeat some index.
        let down = resample(256, 200, 3, ResampleMode::PointNet).unwrap();
        assert!(counts(&down, 256).iter().any(|&c| c > 1));
    }

    #[test]
    fn same_seed_same_indices_other_seed_other_indices() {
        let a = resample(4096, 1024, 11, ResampleMode::NoReplacement).unwrap();
        assert_eq!(a, resample(4096, 1024, 11, ResampleMode::NoReplacement).unwrap());
        assert_ne!(a, resample(4096, 1024, 12, ResampleMode::NoReplacement).unwrap());
    }

    #[test]
    fn sizes_beyond_the_machine_are_an_error_not_an_abort() {
        // 2^40 indices are 8 TiB; 2^62 overflow the byte count.
        for num_point in [1usize << 40, 1 << 62, usize::MAX] {
            for mode in [ResampleMode::NoReplacement, ResampleMode::PointNet] {
                let err = resample(10, num_point, 0, mode).unwrap_err();
                assert!(matches!(err, Error::OutOfMemory { .. }), "{err:?}");
                let text = err.to_string();
                assert!(text.contains(&format!("num_point = {num_point}")), "{text}");
            }
        }
        // A huge cloud drawn down to a few points needs no big buffer.
        assert_eq!(resample(1 << 40, 3, 0, ResampleMode::NoReplacement).unwrap().len(), 3);
    }

    #[test]
    fn empty_input_and_zero_output_are_refused() {
        assert!(resample(0, 4, 0, ResampleMode::NoReplacement).is_err());
        assert!(resample(4, 0, 0, ResampleMode::PointNet).is_err());
        assert!("bogus".parse::<ResampleMode>().is_err());
    }
}
