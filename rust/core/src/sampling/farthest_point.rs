//! Farthest point sampling: greedily pick the point farthest (in squared
//! Euclidean distance, f32) from those already picked, the lowest index not
//! yet picked on ties. Picks are distinct for any n up to the cloud's size,
//! also when points repeat (all remaining distances are then 0, and a
//! picked point, at distance 0 from itself, must not win that tie).

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::{memory, parallel};

fn check(n_points: usize, n: usize, start: usize) -> Result<()> {
    if n_points == 0 {
        return Err(Error::invalid("farthest_point_sample needs at least one point, got 0"));
    }
    if n > n_points {
        return Err(Error::invalid(format!(
            "cannot pick {n} distinct points from a cloud of {n_points}; \
             use resample to draw with duplicates"
        )));
    }
    if start >= n_points {
        return Err(Error::invalid(format!(
            "start = {start} is not a point index: the cloud has {n_points} points"
        )));
    }
    Ok(())
}

/// Per-cloud buffers: coordinates split by axis (so the distance update runs
/// on SIMD lanes) and each point's squared distance to the nearest pick.
#[derive(Default)]
struct Scratch {
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    nearest: Vec<f32>,
}

fn sample_into(points: &[[f32; 3]], start: usize, out: &mut [i64], scratch: &mut Scratch) -> Result<()> {
    if out.is_empty() {
        return Ok(());
    }
    let Scratch { xs, ys, zs, nearest } = scratch;
    let what = || format!("farthest_point_sample's working memory for a cloud of {} points", points.len());
    for (axis, column) in [&mut *xs, &mut *ys, &mut *zs].into_iter().enumerate() {
        memory::try_resize(column, points.len(), 0.0, what)?;
        for (c, p) in column.iter_mut().zip(points) {
            *c = p[axis];
        }
    }
    memory::try_resize(nearest, 0, 0.0, what)?;
    memory::try_resize(nearest, points.len(), f32::INFINITY, what)?;
    let mut current = start;
    for slot in out.iter_mut() {
        *slot = current as i64;
        // A picked point's distance is -inf: the min below keeps it there, so
        // it can never be the farthest, not even when every distance left is 0.
        nearest[current] = f32::NEG_INFINITY;
        let [cx, cy, cz] = points[current];
        // Three simple passes instead of one: each is a straight loop the
        // compiler vectorises, where a fused loop with a running argmax is not.
        for (((d, &x), &y), &z) in nearest.iter_mut().zip(xs.iter()).zip(ys.iter()).zip(zs.iter()) {
            let (dx, dy, dz) = (x - cx, y - cy, z - cz);
            *d = d.min(dx * dx + dy * dy + dz * dz);
        }
        let farthest = max_value(nearest);
        // The first point at the maximum: the lowest unpicked index wins a tie.
        // (After the last pick of n == N every point is picked; the index
        // found then is not used.)
        current = nearest.iter().position(|&d| d == farthest).unwrap_or(0);
    }
    Ok(())
}

/// The largest value, over 16 independent lanes so that it vectorises (a
/// single running maximum is one long dependency chain). No NaN reaches here:
/// inputs are checked finite.
fn max_value(values: &[f32]) -> f32 {
    let mut lanes = [f32::NEG_INFINITY; 16];
    let chunks = values.chunks_exact(16);
    let tail = chunks.remainder();
    for chunk in chunks {
        for (lane, &v) in lanes.iter_mut().zip(chunk) {
            *lane = if v > *lane { v } else { *lane };
        }
    }
    tail.iter().chain(lanes.iter()).copied().fold(f32::NEG_INFINITY, f32::max)
}

/// `n` indices of one cloud, starting with `start`.
pub fn farthest_point_sample(points: &[[f32; 3]], n: usize, start: usize) -> Result<Vec<i64>> {
    check(points.len(), n, start)?;
    let mut out = memory::try_vec(n, 0i64, || format!("farthest_point_sample: n = {n} int64 indices"))?;
    sample_into(points, start, &mut out, &mut Scratch::default())?;
    Ok(out)
}

/// `n` indices per cloud for clouds of `cloud_size` stored one after another,
/// in parallel.
pub fn farthest_point_sample_batch(
    points: &[[f32; 3]],
    cloud_size: usize,
    n: usize,
    start: usize,
) -> Result<Vec<i64>> {
    check(cloud_size, n, start)?;
    let clouds = points.len() / cloud_size;
    // n <= cloud_size, so clouds * n <= points.len(): no overflow.
    let mut out = memory::try_vec(clouds * n, 0i64, || {
        format!("farthest_point_sample: n = {n} int64 indices for each of {clouds} clouds")
    })?;
    if n == 0 {
        return Ok(out);
    }
    parallel::install(|| {
        out.par_chunks_mut(n)
            .zip(points.par_chunks(cloud_size))
            .try_for_each_init(Scratch::default, |scratch, (picked, cloud)| {
                sample_into(cloud, start, picked, scratch)
            })
    })??;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_the_extremes_of_a_line_first() {
        let points: Vec<[f32; 3]> = (0..11).map(|i| [i as f32, 0.0, 0.0]).collect();
        assert_eq!(farthest_point_sample(&points, 3, 0).unwrap(), vec![0, 10, 5]);
        assert_eq!(farthest_point_sample(&points, 2, 4).unwrap(), vec![4, 10]);
    }

    #[test]
    fn ties_go_to_the_lowest_index() {
        // From the centre, the four corners are equally far: the first one wins.
        let points = [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [-1.0, -1.0, 0.0f32]];
        assert_eq!(farthest_point_sample(&points, 2, 0).unwrap(), vec![0, 1]);
    }

    #[test]
    fn picks_are_distinct_until_the_cloud_is_exhausted() {
        let points: Vec<[f32; 3]> = (0..64).map(|i| [(i * 7 % 13) as f32, (i % 5) as f32, i as f32 * 0.1]).collect();
        let mut picked = farthest_point_sample(&points, 64, 3).unwrap();
        picked.sort_unstable();
        assert!(picked.iter().copied().eq(0..64));
    }

    #[test]
    fn batch_equals_one_cloud_at_a_time() {
        let points: Vec<[f32; 3]> = (0..4 * 50).map(|i| [((i * 37) % 101) as f32, (i % 7) as f32, 0.0]).collect();
        let batch = farthest_point_sample_batch(&points, 50, 10, 0).unwrap();
        for c in 0..4 {
            assert_eq!(&batch[c * 10..(c + 1) * 10], &farthest_point_sample(&points[c * 50..(c + 1) * 50], 10, 0).unwrap()[..]);
        }
    }

    #[test]
    fn repeated_points_still_give_distinct_picks_lowest_unused_index_first() {
        let points = [[1.5f32, -2.0, 0.25]; 8];
        assert_eq!(farthest_point_sample(&points, 4, 0).unwrap(), vec![0, 1, 2, 3]);
        assert_eq!(farthest_point_sample(&points, 8, 5).unwrap(), vec![5, 0, 1, 2, 3, 4, 6, 7]);
        // Two places, four copies each: after one pick per place every
        // distance left is 0, and the unused copies follow in index order.
        let (a, b) = ([0.0f32, 0.0, 0.0], [1.0f32, 0.0, 0.0]);
        let points = [a, b, a, b, a, b, a, b];
        assert_eq!(farthest_point_sample(&points, 6, 0).unwrap(), vec![0, 1, 2, 3, 4, 5]);
    }

    #[test]
    fn bad_requests_are_refused() {
        let points = [[0.0f32; 3]; 4];
        assert!(farthest_point_sample(&points, 5, 0).is_err());
        assert!(farthest_point_sample(&points, 2, 4).is_err());
        assert!(farthest_point_sample(&[], 0, 0).is_err());
    }
}
