//! Balanced k-d tree ordering of point clouds (3DContextNet, section 3.1).
//!
//! A cloud of N = 2^D points is permuted so that every aligned run of 2^k
//! points is one node of a balanced k-d tree: the network then reads a level
//! of the tree as a reshape. The rule is exact so that every run and machine
//! gives the same order:
//!
//! * the split axis of a node is the axis of largest extent (max - min, in
//!   f32) over its points, the lowest axis on ties;
//! * its points are ordered by (coordinate on that axis, original index) and
//!   the first half is the left child;
//! * recursion goes down to single points.
//!
//! Duplicated points still split into exact halves because the original index
//! breaks every tie.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::parallel;

/// Maps an f32 to a u32 whose unsigned order is the float's numeric order.
/// -0.0 is folded onto +0.0 first: the two are equal coordinates, so the
/// original index must decide between them, as for any other tie.
#[inline]
fn sortable_bits(x: f32) -> u32 {
    let bits = (x + 0.0).to_bits();
    if bits & 0x8000_0000 != 0 {
        !bits
    } else {
        bits | 0x8000_0000
    }
}

/// Axis of largest extent over `node`, lowest axis on ties.
#[inline]
fn split_axis(points: &[[f32; 3]], node: &[u32]) -> usize {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for &i in node {
        let p = points[i as usize];
        for axis in 0..3 {
            lo[axis] = lo[axis].min(p[axis]);
            hi[axis] = hi[axis].max(p[axis]);
        }
    }
    let extent = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let mut axis = 0;
    for candidate in 1..3 {
        if extent[candidate] > extent[axis] {
            axis = candidate;
        }
    }
    axis
}

/// Orders one node in place; `keys` is scratch of the node's length.
fn order_node(points: &[[f32; 3]], node: &mut [u32], keys: &mut [u64]) {
    let n = node.len();
    if n < 2 {
        return;
    }
    let axis = split_axis(points, node);
    // (coordinate, index) packed into one u64: the index makes keys unique,
    // so a selection at the middle yields exactly the lower half, and a plain
    // integer compare is all the selection needs.
    for (key, &i) in keys.iter_mut().zip(node.iter()) {
        *key = (u64::from(sortable_bits(points[i as usize][axis])) << 32) | u64::from(i);
    }
    let half = n / 2;
    if n == 2 {
        if keys[0] > keys[1] {
            keys.swap(0, 1);
        }
    } else {
        keys.select_nth_unstable(half);
    }
    for (slot, &key) in node.iter_mut().zip(keys.iter()) {
        *slot = key as u32;
    }
    let (left, right) = node.split_at_mut(half);
    let (left_keys, right_keys) = keys.split_at_mut(half);
    order_node(points, left, left_keys);
    order_node(points, right, right_keys);
}

fn check_cloud_size(n: usize) -> Result<()> {
    if n == 0 {
        return Err(Error::invalid("kd_order needs at least one point, got 0"));
    }
    if !n.is_power_of_two() {
        return Err(Error::invalid(format!(
            "kd_order needs a power-of-two number of points, got {n}; \
             resample the cloud first, e.g. contextnet3d.resample({n}, {}, seed=0)",
            n.next_power_of_two()
        )));
    }
    if n > u32::MAX as usize {
        return Err(Error::invalid(format!(
            "kd_order handles at most 2^31 points per cloud, got {n}"
        )));
    }
    Ok(())
}

/// Orders one cloud into `order` (its length is the cloud's), reusing `keys`.
fn order_cloud_into(points: &[[f32; 3]], order: &mut [u32], keys: &mut Vec<u64>) {
    for (slot, i) in order.iter_mut().zip(0u32..) {
        *slot = i;
    }
    keys.resize(points.len(), 0);
    order_node(points, order, keys);
}

/// The k-d order of one cloud: a permutation of `0..points.len()`.
pub fn kd_order(points: &[[f32; 3]]) -> Result<Vec<u32>> {
    check_cloud_size(points.len())?;
    let mut order = vec![0u32; points.len()];
    order_cloud_into(points, &mut order, &mut Vec::new());
    Ok(order)
}

/// The k-d order of each of `points.len() / cloud_size` clouds stored one
/// after another, written as i64 (numpy's index type) into one flat buffer.
/// Clouds are ordered in parallel on the pool of [`parallel`].
pub fn kd_order_batch(points: &[[f32; 3]], cloud_size: usize) -> Result<Vec<i64>> {
    check_cloud_size(cloud_size)?;
    if points.len() % cloud_size != 0 {
        return Err(Error::invalid(format!(
            "{} points do not split into clouds of {cloud_size}",
            points.len()
        )));
    }
    let mut out = vec![0i64; points.len()];
    parallel::install(|| {
        out.par_chunks_mut(cloud_size)
            .zip(points.par_chunks(cloud_size))
            .for_each_init(
                || (vec![0u32; cloud_size], Vec::with_capacity(cloud_size)),
                |(order, keys), (out_cloud, cloud)| {
                    order_cloud_into(cloud, order, keys);
                    for (o, &i) in out_cloud.iter_mut().zip(order.iter()) {
                        *o = i64::from(i);
                    }
                },
            );
    })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The rule written the slow, obvious way: sort each node fully.
    fn reference(points: &[[f32; 3]]) -> Vec<u32> {
        fn recurse(points: &[[f32; 3]], node: &mut Vec<u32>) {
            if node.len() < 2 {
                return;
            }
            let mut extent = [0f32; 3];
            for (axis, e) in extent.iter_mut().enumerate() {
                let lo = node.iter().map(|&i| points[i as usize][axis]).fold(f32::INFINITY, f32::min);
                let hi = node.iter().map(|&i| points[i as usize][axis]).fold(f32::NEG_INFINITY, f32::max);
                *e = hi - lo;
            }
            let axis = (0..3).fold(0, |best, a| if extent[a] > extent[best] { a } else { best });
            node.sort_by(|&a, &b| {
                let (pa, pb) = (points[a as usize][axis], points[b as usize][axis]);
                pa.partial_cmp(&pb).unwrap().then(a.cmp(&b))
            });
            let mut right = node.split_off(node.len() / 2);
            recurse(points, node);
            recurse(points, &mut right);
            node.append(&mut right);
        }
        let mut node: Vec<u32> = (0..points.len() as u32).collect();
        recurse(points, &mut node);
        node
    }

    /// Checks the rule at every node of every level of an ordering.
    fn assert_rule_holds(points: &[[f32; 3]], order: &[u32]) {
        let mut size = order.len();
        while size >= 2 {
            for node in order.chunks(size) {
                let axis = split_axis(points, node);
                let key = |i: u32| (points[i as usize][axis], i);
                let (left, right) = node.split_at(size / 2);
                let left_max = left.iter().map(|&i| key(i)).fold(None, |m: Option<(f32, u32)>, k| {
                    Some(m.map_or(k, |m| if k.partial_cmp(&m).unwrap().is_gt() { k } else { m }))
                });
                let right_min = right.iter().map(|&i| key(i)).fold(None, |m: Option<(f32, u32)>, k| {
                    Some(m.map_or(k, |m| if k.partial_cmp(&m).unwrap().is_lt() { k } else { m }))
                });
                assert!(left_max.unwrap() < right_min.unwrap(), "split rule broken at size {size}");
            }
            size /= 2;
        }
    }

    fn cloud(depth: u32) -> impl Strategy<Value = Vec<[f32; 3]>> {
        // Coordinates on a coarse grid so ties and duplicates are common.
        prop::collection::vec(prop::array::uniform3((-8i8..8).prop_map(|v| f32::from(v) * 0.25)), 1usize << depth)
    }

    proptest! {
        #[test]
        fn order_is_a_permutation(points in (0u32..9).prop_flat_map(cloud)) {
            let mut order = kd_order(&points).unwrap();
            order.sort_unstable();
            prop_assert!(order.iter().copied().eq(0..points.len() as u32));
        }

        #[test]
        fn order_matches_the_full_sort_reference(points in (0u32..9).prop_flat_map(cloud)) {
            prop_assert_eq!(kd_order(&points).unwrap(), reference(&points));
        }

        #[test]
        fn rule_holds_at_every_level(points in (1u32..9).prop_flat_map(cloud)) {
            let order = kd_order(&points).unwrap();
            assert_rule_holds(&points, &order);
        }

        #[test]
        fn batch_equals_one_cloud_at_a_time(points in prop::collection::vec(prop::array::uniform3(-1f32..1.0), 8 * 64)) {
            let batch = kd_order_batch(&points, 64).unwrap();
            for (c, cloud) in points.chunks(64).enumerate() {
                let single: Vec<i64> = kd_order(cloud).unwrap().into_iter().map(i64::from).collect();
                prop_assert_eq!(&batch[c * 64..(c + 1) * 64], &single[..]);
            }
        }
    }

    #[test]
    fn all_equal_points_give_the_identity() {
        let points = vec![[0.5f32, -1.0, 2.0]; 256];
        assert_eq!(kd_order(&points).unwrap(), (0..256).collect::<Vec<u32>>());
    }

    #[test]
    fn duplicated_points_split_into_exact_halves() {
        // Three distinct points, each repeated: halves still have equal size and
        // ties fall to the lower original index.
        let base = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        let points: Vec<[f32; 3]> = (0..16).map(|i| base[i % 3]).collect();
        let order = kd_order(&points).unwrap();
        assert_rule_holds(&points, &order);
        assert_eq!(order, reference(&points));
        // First half: the six copies of x = 0 (indices 0,3,...,15) and two of x = 1.
        let mut left: Vec<u32> = order[..8].to_vec();
        left.sort_unstable();
        assert_eq!(left, vec![0, 1, 3, 4, 6, 9, 12, 15]);
    }

    #[test]
    fn ties_in_extent_pick_the_lowest_axis() {
        // x and z spread equally, y less: the first split is on x.
        let points = [[0.0f32, 0.0, 1.0], [1.0, 0.5, 0.0], [0.0, 0.0, 0.0], [1.0, 0.5, 1.0]];
        let order = kd_order(&points).unwrap();
        let mut left = order[..2].to_vec();
        left.sort_unstable();
        assert_eq!(left, vec![0, 2]);
    }

    #[test]
    fn negative_zero_ties_with_positive_zero() {
        let points = [[0.0f32, 0.0, 0.0], [-0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        assert_eq!(kd_order(&points).unwrap(), vec![0, 1, 2, 3]);
    }

    #[test]
    fn order_is_deterministic() {
        let points: Vec<[f32; 3]> = (0..1024).map(|i| {
            let t = i as f32 * 0.37;
            [t.sin(), (t * 1.3).cos(), (t * 0.7).sin() * 0.2]
        }).collect();
        assert_eq!(kd_order(&points).unwrap(), kd_order(&points).unwrap());
        assert_eq!(kd_order_batch(&points, 1024).unwrap(), kd_order_batch(&points, 1024).unwrap());
    }

    #[test]
    fn sizes_that_are_not_powers_of_two_are_refused_with_a_hint() {
        let err = kd_order(&[[0.0; 3]; 3]).unwrap_err().to_string();
        assert!(err.contains("power-of-two") && err.contains("resample"), "{err}");
        assert!(kd_order(&[]).is_err());
        assert!(kd_order_batch(&[[0.0; 3]; 12], 4).is_ok());
        assert!(kd_order_batch(&[[0.0; 3]; 10], 4).is_err());
    }
}
