//! Balanced k-d tree ordering of point clouds (3DContextNet, section 3.1).
//!
//! A cloud of N = 2^D points is permuted so that every aligned run of 2^k
//! points is one node of a balanced k-d tree: the network then reads a level
//! of the tree as a reshape. The rule (reference-semantics.md, "k-d
//! ordering") is exact so that every run and machine gives the same order:
//!
//! * the split axis of a node is the axis of largest extent (max - min, in
//!   f32) over its points, the lowest axis on ties;
//! * its points are ordered by (coordinate on that axis, then the other two
//!   coordinates in axis order, then original index) and the first half is
//!   the left child;
//! * recursion goes down to single points.
//!
//! Breaking ties by the other coordinates before the index makes the order a
//! function of the point set: a shuffled copy of a cloud gets the same point
//! sequence, except among exactly repeated points (which are interchangeable).
//! S3DIS's millimetre coordinates tie on one axis all the time, so this is
//! what makes the network's output independent of the input order. Duplicated
//! points still split into exact halves because the original index breaks
//! every remaining tie.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::{memory, parallel};

/// Maps an f32 to a u32 whose unsigned order is the float's numeric order.
/// -0.0 is folded onto +0.0 first: the two are equal coordinates, so the
/// next key (another coordinate, or the original index) must decide between
/// them, as for any other tie.
#[inline]
fn sortable_bits(x: f32) -> u32 {
    let bits = (x + 0.0).to_bits();
    if bits & 0x8000_0000 != 0 {
        !bits
    } else {
        bits | 0x8000_0000
    }
}

/// The two axes that break ties on `axis`, in axis order.
#[inline]
const fn other_axes(axis: usize) -> [usize; 2] {
    match axis {
        0 => [1, 2],
        1 => [0, 2],
        _ => [0, 1],
    }
}

/// Reusable buffers for ordering one cloud (37 bytes a point, 45 with long
/// runs of ties).
///
/// The algorithm presorts the points once per axis and then, level by level,
/// splits every node with stable partitions of those sorted lists, so no
/// comparison is made after the presort:
///
/// * each node's range of `sorted[a]` holds its points ordered by the rule's
///   key for axis a, (coordinate a, the other two coordinates in axis order,
///   original index); hence min and max of every axis (the extents) are the
///   range's first and last entries;
/// * the left child of a node split on axis A is the first half of its
///   `sorted[A]` range, exactly the rule's order;
/// * a stable partition of the two other lists by that membership keeps them
///   sorted within each child.
///
/// The presort carries the composite key without comparing it: a stable LSD
/// radix sort per axis over order-preserving integer keys gives each axis's
/// order by (coordinate, index) and, in one scan, each point's dense rank on
/// that axis (equal coordinates, equal rank). An axis without ties is then
/// in the rule's order already; on one with short runs of ties (millimetre
/// data), each run is sorted where it lies by (rank o1, rank o2, index)
/// packed into one u64; one with long runs (a floor) takes two stable
/// counting sorts by rank, LSD style: the (o2, index) order sorted by rank
/// o1, then by rank a. Clouds of distinct coordinates pay only the rank scans.
#[derive(Default)]
struct Scratch {
    /// Per axis: the sortable bits of each point's coordinate, then (after
    /// the radix sort) its dense rank on that axis.
    ranks: [Vec<u32>; 3],
    sorted: [Vec<u32>; 3],
    next: [Vec<u32>; 3],
    /// The (o1, o2, index) order of the axis being presorted.
    by_others: Vec<u32>,
    /// Counting-sort buckets, one per distinct rank.
    counts: Vec<u32>,
    /// 0 where the point goes to the left child of its node, 1 to the right.
    side: Vec<u8>,
}

impl Scratch {
    /// Sizes the buffers of the counting sorts, which clouds without long
    /// runs of ties never touch (so they are not allocated for them).
    fn reserve_counting(&mut self, n: usize) -> Result<()> {
        let what = || format!("kd_order's working memory for a cloud of {n} points");
        memory::try_resize(&mut self.by_others, n, 0, what)?;
        memory::try_resize(&mut self.counts, n, 0, what)
    }

    /// Sizes every other buffer for a cloud of `n` points.
    fn reserve(&mut self, n: usize) -> Result<()> {
        let what = || format!("kd_order's working memory for a cloud of {n} points");
        for axis in 0..3 {
            memory::try_resize(&mut self.ranks[axis], n, 0, what)?;
            memory::try_resize(&mut self.sorted[axis], n, 0, what)?;
            memory::try_resize(&mut self.next[axis], n, 0, what)?;
        }
        memory::try_resize(&mut self.side, n, 0, what)
    }
}

const RADIX_BITS: u32 = 11;
const RADIX_BUCKETS: usize = 1 << RADIX_BITS;

/// Stable LSD radix sort of `0..keys.len()` by `keys`, into `out`; `out` and
/// `spare` have `keys.len()` entries.
fn radix_sort_indices(keys: &[u32], out: &mut Vec<u32>, spare: &mut Vec<u32>) {
    let n = keys.len();
    debug_assert!(out.len() == n && spare.len() == n);
    for (slot, i) in out.iter_mut().zip(0u32..) {
        *slot = i;
    }
    let mut counts = [0u32; RADIX_BUCKETS];
    for shift in (0..32).step_by(RADIX_BITS as usize) {
        counts.fill(0);
        for &k in keys {
            counts[((k >> shift) as usize) & (RADIX_BUCKETS - 1)] += 1;
        }
        // A digit every key shares moves nothing: skip the pass (common for
        // the high bits, since coordinates of one cloud share sign and scale).
        if counts.iter().any(|&c| c as usize == n) {
            continue;
        }
        let mut start = 0u32;
        for c in counts.iter_mut() {
            let count = *c;
            *c = start;
            start += count;
        }
        for &i in out.iter() {
            let digit = ((keys[i as usize] >> shift) as usize) & (RADIX_BUCKETS - 1);
            spare[counts[digit] as usize] = i;
            counts[digit] += 1;
        }
        std::mem::swap(out, spare);
    }
}

/// Replaces each point's sortable key by its dense rank, walking `sorted`
/// (the points in key order); returns the number of distinct keys and the
/// longest run of equal keys.
fn keys_to_dense_ranks(keys: &mut [u32], sorted: &[u32]) -> (usize, usize) {
    let (mut rank, mut run, mut longest) = (0u32, 0usize, 0usize);
    let mut previous = keys[sorted[0] as usize];
    for &i in sorted {
        let key = keys[i as usize];
        let new_value = key != previous;
        rank += u32::from(new_value);
        run = if new_value { 1 } else { run + 1 };
        longest = longest.max(run);
        previous = key;
        keys[i as usize] = rank;
    }
    (rank as usize + 1, longest)
}

/// Stable counting sort of the indices in `src` by `ranks` (values below
/// `distinct`) into `dst`.
fn counting_sort_by_rank(src: &[u32], ranks: &[u32], distinct: usize, counts: &mut [u32], dst: &mut [u32]) {
    let counts = &mut counts[..distinct];
    counts.fill(0);
    for &i in src {
        counts[ranks[i as usize] as usize] += 1;
    }
    let mut start = 0u32;
    for c in counts.iter_mut() {
        let count = *c;
        *c = start;
        start += count;
    }
    for &i in src {
        let slot = &mut counts[ranks[i as usize] as usize];
        dst[*slot as usize] = i;
        *slot += 1;
    }
}

/// Ranks and indices of clouds up to 2^21 points fit 21 bits each, so a
/// point's (rank o1, rank o2, index) packs into one u64.
const PACK_BITS: u32 = 21;

/// Runs of ties up to this long can be sorted where they lie; longer ones (a
/// floor: one z for every point) go through the counting sorts instead.
const LONGEST_RUN_SORTED_IN_PLACE: usize = 256;

/// Ties are rare (runs sorted where they lie) when fewer than one point in
/// this many repeats a coordinate of another: 4096 uniform random floats
/// (a tie or two per axis), not millimetre data (most points tie).
const RARE_TIES: usize = 16;

/// Sorts each run of equal `ranks[axis]` in `sorted` (a list in (axis,
/// index) order) by (rank o1, rank o2, index): the rule's order.
fn sort_tie_runs(sorted: &mut [u32], ranks: &[Vec<u32>; 3], axis: usize) {
    let [first, second] = other_axes(axis);
    let (primary, first, second) = (&ranks[axis], &ranks[first], &ranks[second]);
    let mut packed = [0u64; LONGEST_RUN_SORTED_IN_PLACE];
    let mut start = 0;
    while start < sorted.len() {
        let rank = primary[sorted[start] as usize];
        let mut end = start + 1;
        while end < sorted.len() && primary[sorted[end] as usize] == rank {
            end += 1;
        }
        if end - start > 1 {
            let run = &mut sorted[start..end];
            let keys = &mut packed[..run.len()];
            for (key, &i) in keys.iter_mut().zip(run.iter()) {
                let i = i as usize;
                *key = (u64::from(first[i]) << (2 * PACK_BITS)) | (u64::from(second[i]) << PACK_BITS) | i as u64;
            }
            keys.sort_unstable();
            for (slot, &key) in run.iter_mut().zip(keys.iter()) {
                *slot = (key & ((1 << PACK_BITS) - 1)) as u32;
            }
        }
        start = end;
    }
}

/// Fills `scratch.sorted[a]`, for every axis, with the points in the rule's
/// order for a node split on a: (coordinate a, the other two in axis order,
/// index). See [`Scratch`] for how.
fn presort(points: &[[f32; 3]], scratch: &mut Scratch) -> Result<()> {
    let n = points.len();
    let mut distinct = [0usize; 3];
    let mut longest_run = [0usize; 3];
    for axis in 0..3 {
        let Scratch { ranks, sorted, next, .. } = &mut *scratch;
        for (key, p) in ranks[axis].iter_mut().zip(points) {
            *key = sortable_bits(p[axis]);
        }
        radix_sort_indices(&ranks[axis], &mut sorted[axis], &mut next[axis]);
        (distinct[axis], longest_run[axis]) = keys_to_dense_ranks(&mut ranks[axis], &sorted[axis]);
    }
    let packs = n <= 1 << PACK_BITS;
    // Sorting runs where they lie costs a scan plus the tied points; the
    // counting sorts two passes over all points: the first wins only when
    // ties are rare.
    let in_place = |axis: usize| {
        packs && longest_run[axis] <= LONGEST_RUN_SORTED_IN_PLACE && (n - distinct[axis]) * RARE_TIES < n
    };
    // First the axes whose runs are long, through two counting sorts by rank
    // (LSD: the (o2, index) order by rank o1, then by rank a) into `next`:
    // they read the other axes' (coordinate, index) lists, so those stay as
    // they are until every such axis is done.
    let mut counted = [false; 3];
    if (0..3).any(|axis| distinct[axis] < n && !in_place(axis)) {
        scratch.reserve_counting(n)?;
    }
    let Scratch { ranks, sorted, next, by_others, counts, .. } = scratch;
    for axis in 0..3 {
        if distinct[axis] == n || in_place(axis) {
            continue;
        }
        let [first, second] = other_axes(axis);
        // (first, second, index): when first has no ties, its own list.
        let others_order: &[u32] = if distinct[first] == n {
            &sorted[first]
        } else {
            counting_sort_by_rank(&sorted[second], &ranks[first], distinct[first], counts, by_others);
            &by_others[..]
        };
        counting_sort_by_rank(others_order, &ranks[axis], distinct[axis], counts, &mut next[axis]);
        counted[axis] = true;
    }
    // Then short runs of ties, sorted where they lie; an axis without ties
    // already is in the rule's order.
    for axis in 0..3 {
        if distinct[axis] < n && !counted[axis] {
            sort_tie_runs(&mut sorted[axis], ranks, axis);
        }
    }
    for axis in 0..3 {
        if counted[axis] {
            std::mem::swap(&mut sorted[axis], &mut next[axis]);
        }
    }
    Ok(())
}

/// Copies `src` into `dst`, the indices with `side == 0` first, each side in
/// its original order. Exactly `half` indices of `src` have side 0.
///
/// This loop is most of the ordering's time, so it is branch-free (each index
/// goes to the next free slot of its side, chosen by a conditional move) and
/// skips bounds checks, which the invariants below make redundant.
#[inline]
#[allow(unsafe_code)]
fn stable_partition(src: &[u32], dst: &mut [u32], side: &[u8], half: usize) {
    assert_eq!(src.len(), dst.len());
    debug_assert_eq!(src.iter().filter(|&&i| side[i as usize] == 0).count(), half);
    let (mut left, mut right) = (0usize, half);
    for &i in src {
        // SAFETY: every index in `src` is a point index < side.len() (the
        // sorted lists are permutations of 0..n and side has n entries).
        // `half` entries have side 0, so `left` stays < half and `right` <
        // src.len() before each write; dst.len() == src.len().
        unsafe {
            debug_assert!((i as usize) < side.len());
            let s = *side.get_unchecked(i as usize) as usize;
            let slot = if s == 0 { left } else { right };
            debug_assert!(slot < dst.len());
            *dst.get_unchecked_mut(slot) = i;
            left += 1 - s;
            right += s;
        }
    }
}

/// Axis of largest extent of the node whose sorted lists are given, lowest
/// axis on ties.
#[inline]
fn split_axis_of_sorted(points: &[[f32; 3]], sorted: &[Vec<u32>; 3], start: usize, end: usize) -> usize {
    let extent = |a: usize| points[sorted[a][end - 1] as usize][a] - points[sorted[a][start] as usize][a];
    let mut axis = 0;
    let mut widest = extent(0);
    for candidate in 1..3 {
        let e = extent(candidate);
        if e > widest {
            widest = e;
            axis = candidate;
        }
    }
    axis
}

/// Writes the k-d order of `points` (a power-of-two count) into `order`.
fn order_cloud_into(points: &[[f32; 3]], order: &mut [u32], scratch: &mut Scratch) -> Result<()> {
    let n = points.len();
    if n == 1 {
        order[0] = 0;
        return Ok(());
    }
    scratch.reserve(n)?;
    presort(points, scratch)?;
    let Scratch { ranks, sorted, next, side, .. } = scratch;

    let mut size = n;
    while size > 2 {
        let half = size / 2;
        for start in (0..n).step_by(size) {
            let end = start + size;
            let axis = split_axis_of_sorted(points, sorted, start, end);
            let (left, right) = sorted[axis][start..end].split_at(half);
            for &i in left {
                side[i as usize] = 0;
            }
            for &i in right {
                side[i as usize] = 1;
            }
            for b in 0..3 {
                let (src, dst) = (&sorted[b][start..end], &mut next[b][start..end]);
                if b == axis {
                    dst.copy_from_slice(src);
                } else {
                    stable_partition(src, dst, side, half);
                }
            }
        }
        std::mem::swap(sorted, next);
        size = half;
    }
    // Nodes of two points: the pair in the order of their own split axis.
    // Both points come straight from one list: for two points the extent is
    // |p - q| per axis, and the rule's key order a single comparison (of
    // ranks, which order and tie exactly as the coordinates do).
    for (pair, out) in sorted[0].chunks_exact(2).zip(order.chunks_exact_mut(2)) {
        let (i, j) = (pair[0], pair[1]);
        let (p, q) = (points[i as usize], points[j as usize]);
        let extent = [(p[0] - q[0]).abs(), (p[1] - q[1]).abs(), (p[2] - q[2]).abs()];
        let mut axis = 0;
        for candidate in 1..3 {
            if extent[candidate] > extent[axis] {
                axis = candidate;
            }
        }
        let [first, second] = other_axes(axis);
        let (i_, j_) = (i as usize, j as usize);
        let i_first = ranks[axis][i_]
            .cmp(&ranks[axis][j_])
            .then_with(|| ranks[first][i_].cmp(&ranks[first][j_]))
            .then_with(|| ranks[second][i_].cmp(&ranks[second][j_]))
            .then(i.cmp(&j))
            .is_le();
        if i_first {
            out.copy_from_slice(&[i, j]);
        } else {
            out.copy_from_slice(&[j, i]);
        }
    }
    Ok(())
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
            "kd_order handles at most 2^31 points per cloud (a power of two that fits u32 indices), got {n}; \
             split the cloud or resample it to 2^31 points or fewer"
        )));
    }
    Ok(())
}

/// The k-d order of one cloud: a permutation of `0..points.len()`.
pub fn kd_order(points: &[[f32; 3]]) -> Result<Vec<u32>> {
    check_cloud_size(points.len())?;
    let mut order = memory::try_vec(points.len(), 0u32, || format!("kd_order of {} points: the order", points.len()))?;
    order_cloud_into(points, &mut order, &mut Scratch::default())?;
    Ok(order)
}

/// Working memory for ordering many clouds one after another on one thread
/// (the inference passes order each pass where its features are written).
#[derive(Default)]
pub struct KdWorkspace {
    order: Vec<u32>,
    scratch: Scratch,
}

impl KdWorkspace {
    /// The k-d order of `points` (as [`kd_order`]), in this workspace's buffer.
    pub fn order(&mut self, points: &[[f32; 3]]) -> Result<&[u32]> {
        check_cloud_size(points.len())?;
        memory::try_resize(&mut self.order, points.len(), 0u32, || {
            format!("kd_order's working memory for a cloud of {} points", points.len())
        })?;
        order_cloud_into(points, &mut self.order, &mut self.scratch)?;
        Ok(&self.order)
    }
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
    let mut out = memory::try_vec(points.len(), 0i64, || {
        format!("kd_order of {} clouds of {cloud_size} points: the int64 order", points.len() / cloud_size)
    })?;
    parallel::install(|| {
        out.par_chunks_mut(cloud_size)
            .zip(points.par_chunks(cloud_size))
            .try_for_each_init(
                || (Vec::new(), Scratch::default()),
                |(order, scratch), (out_cloud, cloud)| -> Result<()> {
                    memory::try_resize(order, cloud_size, 0u32, || {
                        format!("kd_order's working memory for a cloud of {cloud_size} points")
                    })?;
                    order_cloud_into(cloud, order, scratch)?;
                    for (o, &i) in out_cloud.iter_mut().zip(order.iter()) {
                        *o = i64::from(i);
                    }
                    Ok(())
                },
            )
    })??;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The rule's order key of point `i` in a node split on `axis`:
    /// (coordinate on the axis, the other two in axis order, index).
    fn rule_key(points: &[[f32; 3]], axis: usize, i: u32) -> (f32, f32, f32, u32) {
        let p = points[i as usize];
        let others: Vec<f32> = (0..3).filter(|&a| a != axis).map(|a| p[a]).collect();
        (p[axis], others[0], others[1], i)
    }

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
            node.sort_by(|&a, &b| rule_key(points, axis, a).partial_cmp(&rule_key(points, axis, b)).unwrap());
            let mut right = node.split_off(node.len() / 2);
            recurse(points, node);
            recurse(points, &mut right);
            node.append(&mut right);
        }
        let mut node: Vec<u32> = (0..points.len() as u32).collect();
        recurse(points, &mut node);
        node
    }

    /// Axis of largest extent over `node`, lowest axis on ties, by a plain scan.
    fn split_axis(points: &[[f32; 3]], node: &[u32]) -> usize {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for &i in node {
            for axis in 0..3 {
                lo[axis] = lo[axis].min(points[i as usize][axis]);
                hi[axis] = hi[axis].max(points[i as usize][axis]);
            }
        }
        (0..3).fold(0, |best, a| if hi[a] - lo[a] > hi[best] - lo[best] { a } else { best })
    }

    /// Checks the rule at every node of every level of an ordering.
    fn assert_rule_holds(points: &[[f32; 3]], order: &[u32]) {
        let mut size = order.len();
        while size >= 2 {
            for node in order.chunks(size) {
                let axis = split_axis(points, node);
                let key = |i: u32| rule_key(points, axis, i);
                type Key = (f32, f32, f32, u32);
                let (left, right) = node.split_at(size / 2);
                let left_max = left.iter().map(|&i| key(i)).fold(None, |m: Option<Key>, k| {
                    Some(m.map_or(k, |m| if k.partial_cmp(&m).unwrap().is_gt() { k } else { m }))
                });
                let right_min = right.iter().map(|&i| key(i)).fold(None, |m: Option<Key>, k| {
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
        fn a_shuffled_cloud_gives_the_same_point_sequence(
            (points, shuffle) in (0u32..9).prop_flat_map(cloud).prop_flat_map(|p| {
                let n = p.len();
                (Just(p), Just((0..n).collect::<Vec<usize>>()).prop_shuffle())
            })
        ) {
            // Ties are common on the coarse grid; only exact repeats may swap,
            // and they are the same point.
            let shuffled: Vec<[f32; 3]> = shuffle.iter().map(|&i| points[i]).collect();
            let sequence = |cloud: &[[f32; 3]]| -> Vec<[u32; 3]> {
                kd_order(cloud).unwrap().iter().map(|&i| cloud[i as usize].map(sortable_bits)).collect()
            };
            prop_assert_eq!(sequence(&points), sequence(&shuffled));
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
    fn ties_on_the_split_axis_fall_to_the_other_coordinates_before_the_index() {
        // Split on x; 0 and 1 tie on x, so y puts 1 first; 2 and 3 tie on x
        // and y, so z puts 3 first (the index alone would keep 0,1 and 2,3).
        let points = [[0.0f32, 0.5, 0.0], [0.0, 0.1, 0.0], [2.0, 0.3, 0.2], [2.0, 0.3, 0.1]];
        assert_eq!(kd_order(&points).unwrap(), vec![1, 0, 3, 2]);
        // Split on y; 0, 1 and 2 tie on y: x decides which two go left.
        let points = [[0.3f32, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0], [0.0, 5.0, 0.0]];
        assert_eq!(kd_order(&points).unwrap(), vec![1, 2, 0, 3]);
        // Split on z; 0, 1 and 2 tie on z: x before y, so 2 (lowest x, highest
        // y) goes left with 1, and 0 (tied with 1 on x, higher y) goes right.
        let points = [[0.1f32, 0.5, 0.0], [0.1, 0.2, 0.0], [0.0, 0.9, 0.0], [0.0, 0.0, 5.0]];
        assert_eq!(kd_order(&points).unwrap(), vec![1, 2, 0, 3]);
    }

    /// Every way the presort can take: no ties; rare ties (runs sorted where
    /// they lie); long runs (counting sorts); and an axis of each kind at once.
    #[test]
    fn every_presort_path_matches_the_reference() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut random = |n: usize| -> Vec<[f32; 3]> {
            (0..n).map(|_| [rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>()]).collect()
        };
        let distinct = random(1024);
        let mut rare = distinct.clone();
        for k in 0..20 {
            rare[k * 7][0] = rare[k * 7 + 1][0]; // a few ties on x
            rare[k * 11 + 3][2] = rare[5][2]; // one run of 20 on z
        }
        rare[100] = rare[200]; // and an exact repeat
        let mut floor = distinct.clone();
        for p in &mut floor {
            p[2] = 0.25; // one run of every point on z
        }
        floor[9][0] = floor[10][0]; // a rare tie on x beside it
        let mut millimetre = random(1024);
        for p in &mut millimetre {
            *p = p.map(|v| (v * 100.0).round() / 100.0);
        }
        for (name, points) in [("distinct", distinct), ("rare", rare), ("floor", floor), ("millimetre", millimetre)] {
            assert_eq!(kd_order(&points).unwrap(), reference(&points), "{name}");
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
        // exact repeats fall to the lower original index.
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
        // The same on a tie-breaking axis: -0.0 and 0.0 in y tie, z decides.
        let points = [[0.0f32, 0.0, 1.0], [0.0, -0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        assert_eq!(kd_order(&points).unwrap(), vec![1, 0, 2, 3]);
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
