//! Fixed-size binary point records — uncompressed LAS, binary PLY without
//! list properties — read from the file in blocks and decoded into a scene's
//! columns in parallel.
//!
//! Both formats store a point as a record of the same length at fixed byte
//! offsets, so a block of records decodes in parallel with no per-point
//! state. A whole scene is written straight into its final columns (see
//! `two_pass.rs`), never through a float64 copy of the points: fresh memory
//! is paid for in page faults at every read of a scan. LAS: the minimum
//! corner from one pass over the file ([`block_extent`]), then
//! [`fill_shifted`] on a second; PLY: [`read_unshifted_at`] on one pass
//! (positional reads in parallel parts), then [`shift_in_place`] in memory.

use std::io::Read;

use rayon::prelude::*;

use super::SceneChunk;

/// Bytes of records read per block.
const BLOCK_BYTES: usize = 4 << 20;

/// How one record gives a point's coordinates, colour and label.
pub(crate) trait RecordLayout: Sync {
    /// Bytes per record.
    fn record_len(&self) -> usize;
    /// x, y, z in the scan's own float64 coordinates.
    fn xyz(&self, record: &[u8]) -> [f64; 3];
    fn has_rgb(&self) -> bool;
    /// The colour, 0-255 (called only where `has_rgb`).
    fn rgb(&self, record: &[u8]) -> [u8; 3];
    fn has_labels(&self) -> bool;
    /// The label (called only where `has_labels`).
    fn label(&self, record: &[u8]) -> u8;
}

/// A 16-bit colour value as 8 bits: v / 257 rounded to the nearest (65535
/// becomes 255), in integers: v / 257 is never a half (257 is odd), so
/// rounding it is flooring (2v + 257) / 514.
#[inline(always)]
pub(crate) fn sixteen_to_eight(v: u16) -> u8 {
    ((2 * u32::from(v) + 257) / 514) as u8
}

/// Reads `count` records of `record_len` bytes from `reader` in blocks of
/// about 4 MiB, calling `visit` on each block in order; the next block is
/// read while `visit` works on the last. `buffers` are kept by the caller so
/// a stream reuses them. Returns the bytes read: fewer than
/// `count * record_len` when the reader ends first (the caller reports the
/// truncation; the whole records read so far have been visited).
pub(crate) fn read_blocks<R: Read + Send>(
    reader: &mut R,
    count: usize,
    record_len: usize,
    buffers: &mut [Vec<u8>; 2],
    mut visit: impl FnMut(&[u8]) + Send,
) -> std::io::Result<u64> {
    let block_records = (BLOCK_BYTES / record_len).max(1);
    let [current, next] = buffers;
    let mut n = block_records.min(count);
    let mut total = fill(reader, current, n * record_len)?;
    let mut done = 0;
    loop {
        let whole = current.len() - current.len() % record_len;
        if whole < n * record_len {
            visit(&current[..whole]);
            return Ok(total as u64);
        }
        let rest = block_records.min(count - done - n);
        let (got, ()) = rayon::join(|| if rest > 0 { fill(reader, next, rest * record_len) } else { Ok(0) }, || visit(current));
        done += n;
        if rest == 0 {
            return Ok(total as u64);
        }
        total += got?;
        std::mem::swap(current, next);
        n = rest;
    }
}

/// Fills `block` with up to `bytes` from `reader`; `block` is cut to what
/// was read.
fn fill(reader: &mut impl Read, block: &mut Vec<u8>, bytes: usize) -> std::io::Result<usize> {
    block.resize(bytes, 0);
    let mut got = 0;
    while got < bytes {
        match reader.read(&mut block[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    block.truncate(got);
    Ok(got)
}

fn records<'a>(layout: &impl RecordLayout, block: &'a [u8]) -> rayon::slice::ChunksExact<'a, u8> {
    block.par_chunks_exact(layout.record_len())
}

/// Appends a block's points, in their own float64 coordinates, to `chunk`.
pub(crate) fn append_chunk(layout: &impl RecordLayout, block: &[u8], chunk: &mut SceneChunk) {
    chunk.xyz.par_extend(records(layout, block).map(|r| layout.xyz(r)));
    if let Some(rgb) = chunk.rgb.as_mut() {
        rgb.par_extend(records(layout, block).map(|r| layout.rgb(r)));
    }
    if let Some(labels) = chunk.labels.as_mut() {
        labels.par_extend(records(layout, block).map(|r| layout.label(r)));
    }
}

/// An empty chunk with room for `count` points and the columns `layout` has.
pub(crate) fn empty_chunk(layout: &impl RecordLayout, count: usize, what: impl Fn() -> String) -> crate::error::Result<SceneChunk> {
    use crate::memory::try_with_capacity;
    Ok(SceneChunk {
        xyz: try_with_capacity(count, &what)?,
        rgb: if layout.has_rgb() { Some(try_with_capacity(count, &what)?) } else { None },
        labels: if layout.has_labels() { Some(try_with_capacity(count, &what)?) } else { None },
    })
}

/// The extent of a block's points (see [`super::Extent`]).
pub(crate) fn block_extent(layout: &impl RecordLayout, block: &[u8]) -> super::Extent {
    block
        .par_chunks(layout.record_len() * (1 << 14))
        .map(|part| {
            let mut extent = super::Extent::EMPTY;
            for record in part.chunks_exact(layout.record_len()) {
                extent.add(layout.xyz(record));
            }
            extent
        })
        .reduce(|| super::Extent::EMPTY, super::Extent::merge)
}

/// Points a parallel task decodes at a time.
const TASK_POINTS: usize = 1 << 13;

/// A column's part `range` cut into the runs of [`TASK_POINTS`] the parallel
/// tasks write, one a task; an absent column gives empty runs, so every task
/// still has one of each.
fn task_runs<T>(column: Option<&mut [T]>, range: std::ops::Range<usize>, tasks: usize) -> Vec<&mut [T]> {
    runs(column, range, TASK_POINTS, tasks)
}

/// A column's part `range` cut into runs of `points`, one a task (see
/// [`task_runs`]).
fn runs<T>(column: Option<&mut [T]>, range: std::ops::Range<usize>, points: usize, tasks: usize) -> Vec<&mut [T]> {
    let mut runs: Vec<&mut [T]> = match column {
        Some(column) => column[range].chunks_mut(points).collect(),
        None => Vec::new(),
    };
    runs.resize_with(tasks, Default::default);
    runs
}

/// Writes a block's points into `out` after the `filled` already there,
/// shifted by `offset` in float64 (then cast to float32 for `xyz`), with
/// their colours and labels: one decode per point, in parallel over runs of
/// points. Records beyond `out`'s length are ignored.
pub(crate) fn fill_shifted(layout: &impl RecordLayout, block: &[u8], offset: [f64; 3], out: &mut super::ColumnsMut<'_>, filled: &mut usize) {
    let stride = layout.record_len();
    let n = (block.len() / stride).min(out.xyz.len() - *filled);
    let range = *filled..*filled + n;
    *filled += n;
    let block = &block[..n * stride];
    let tasks = n.div_ceil(TASK_POINTS);
    let mut rgb = task_runs(out.rgb.as_deref_mut(), range.clone(), tasks);
    let mut labels = task_runs(out.labels.as_deref_mut(), range.clone(), tasks);
    block
        .par_chunks(stride * TASK_POINTS)
        .zip(out.xyz[range.clone()].par_chunks_mut(TASK_POINTS))
        .zip(out.xy64[range].par_chunks_mut(TASK_POINTS))
        .zip(rgb.par_iter_mut().zip(labels.par_iter_mut()))
        .for_each(|(((records, xyz), xy64), (rgb, labels))| {
            for (k, record) in records.chunks_exact(stride).enumerate() {
                let p = layout.xyz(record);
                let shifted = [p[0] - offset[0], p[1] - offset[1], p[2] - offset[2]];
                xyz[k] = shifted.map(|v| v as f32);
                xy64[k] = [shifted[0], shifted[1]];
            }
            for (out, record) in rgb.iter_mut().zip(records.chunks_exact(stride)) {
                *out = layout.rgb(record);
            }
            for (out, record) in labels.iter_mut().zip(records.chunks_exact(stride)) {
                *out = layout.label(record);
            }
        });
}

/// Bytes of records one task of [`read_unshifted_at`] reads and decodes at
/// a time: small enough to stay in a core's L2 cache between the read and
/// the decode, large enough that the reads are few.
const PART_BYTES: usize = 512 << 10;

/// What [`read_unshifted_at`] found.
pub(crate) enum RecordsRead {
    /// Every record, and the extent of their points.
    Whole(super::Extent),
    /// The file ends this many bytes after the first record, before the last.
    Short(u64),
}

impl RecordsRead {
    /// Two parts' results as one: a short file is short where it first ends.
    fn merge(a: std::io::Result<RecordsRead>, b: std::io::Result<RecordsRead>) -> std::io::Result<RecordsRead> {
        Ok(match (a?, b?) {
            (RecordsRead::Whole(a), RecordsRead::Whole(b)) => RecordsRead::Whole(super::Extent::merge(a, b)),
            (RecordsRead::Short(a), RecordsRead::Short(b)) => RecordsRead::Short(a.min(b)),
            (short @ RecordsRead::Short(_), _) | (_, short @ RecordsRead::Short(_)) => short,
        })
    }
}

/// The first of a one-file-pass scene's two passes: the `out.xyz.len()`
/// records starting at byte `start` of `file`, written into `out`
/// unshifted (the minimum is not known before the last point), and their
/// extent. The records are cut into parts of about [`PART_BYTES`]; each
/// parallel task reads its part with a positional read into a buffer of its
/// own and decodes it straight into its slice of the columns, so the copy
/// out of the page cache runs on every core, not in one reader thread.
/// x and y go to `xy64` as they are; z, a float64 too, is parked in the 8
/// bytes of `xyz`'s first two float32 as its raw bits (integers: no float32
/// value is made of them). [`shift_in_place`] then finishes.
///
/// A file shorter than the records is found from its length before any
/// read (and, should it shrink meanwhile, from a short read):
/// [`RecordsRead::Short`], for the caller to report.
pub(crate) fn read_unshifted_at(file: &std::fs::File, start: u64, layout: &(impl RecordLayout + Copy), out: &mut super::ColumnsMut<'_>) -> std::io::Result<RecordsRead> {
    use std::os::unix::fs::FileExt;
    let stride = layout.record_len();
    let count = out.xyz.len();
    let available = file.metadata()?.len().saturating_sub(start);
    if available < (count as u64).saturating_mul(stride as u64) {
        return Ok(RecordsRead::Short(available));
    }
    let part_rows = (PART_BYTES / stride).max(1);
    let parts = count.div_ceil(part_rows);
    let rgb = runs(out.rgb.as_deref_mut(), 0..count, part_rows, parts);
    let labels = runs(out.labels.as_deref_mut(), 0..count, part_rows, parts);
    let bits: &mut [[u32; 3]] = bytemuck::cast_slice_mut(&mut *out.xyz);
    bits.par_chunks_mut(part_rows)
        .zip(out.xy64.par_chunks_mut(part_rows))
        .zip(rgb.into_par_iter().zip(labels.into_par_iter()))
        .enumerate()
        .map_init(Vec::new, |buffer: &mut Vec<u8>, (part, ((bits, xy64), (rgb, labels)))| {
            let from = (part * part_rows * stride) as u64;
            buffer.resize(bits.len() * stride, 0);
            match file.read_exact_at(buffer, start + from) {
                Ok(()) => {}
                // The file shrank after the length check: what it holds now.
                Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                    return Ok(RecordsRead::Short(file.metadata()?.len().saturating_sub(start)));
                }
                Err(e) => return Err(e),
            }
            Ok(RecordsRead::Whole(decode_unshifted(layout, buffer, bits, xy64, rgb, labels)))
        })
        .reduce(|| Ok(RecordsRead::Whole(super::Extent::EMPTY)), RecordsRead::merge)
}

/// Decodes `records` into the columns' slices of the same length, unshifted
/// (see [`read_unshifted_at`]): their extent. A file with colour and labels
/// (the usual one) is decoded in one loop over its records.
#[inline(always)]
fn decode_unshifted(layout: &(impl RecordLayout + Copy), records: &[u8], bits: &mut [[u32; 3]], xy64: &mut [[f64; 2]], rgb: &mut [[u8; 3]], labels: &mut [u8]) -> super::Extent {
    // A copy of its own: the compiler then keeps the layout's offsets in
    // registers instead of reloading them at every point (through the
    // reference it cannot tell that the column stores leave them alone).
    let layout = *layout;
    let stride = layout.record_len();
    let mut extent = super::Extent::EMPTY;
    // v * 0 is 0 for a finite v and NaN otherwise, and NaN stays in a sum:
    // one check at the end instead of three a point.
    let mut probe = 0.0f64;
    let mut point = |record: &[u8], bits: &mut [u32; 3], xy64: &mut [f64; 2]| {
        let p = layout.xyz(record);
        extent.widen(p);
        probe += p[0] * 0.0 + p[1] * 0.0 + p[2] * 0.0;
        let z = p[2].to_bits();
        *bits = [z as u32, (z >> 32) as u32, 0];
        *xy64 = [p[0], p[1]];
    };
    let whole = rgb.len() == xy64.len() && labels.len() == xy64.len();
    let points = records.chunks_exact(stride).zip(bits.iter_mut()).zip(xy64.iter_mut());
    if whole {
        for (((record, bits), xy64), (rgb, label)) in points.zip(rgb.iter_mut().zip(labels.iter_mut())) {
            point(record, bits, xy64);
            *rgb = layout.rgb(record);
            *label = layout.label(record);
        }
    } else {
        for ((record, bits), xy64) in points {
            point(record, bits, xy64);
        }
        for (out, record) in rgb.iter_mut().zip(records.chunks_exact(stride)) {
            *out = layout.rgb(record);
        }
        for (out, record) in labels.iter_mut().zip(records.chunks_exact(stride)) {
            *out = layout.label(record);
        }
    }
    extent.finite = probe == 0.0;
    extent
}

/// The second pass of a one-file-pass scene, in memory: every point that
/// [`read_unshifted_at`] wrote is shifted by `offset` in float64, then cast to
/// float32 for `xyz` (the same values [`fill_shifted`] gives).
pub(crate) fn shift_in_place(out: &mut super::ColumnsMut<'_>, offset: [f64; 3]) {
    let bits: &mut [[u32; 3]] = bytemuck::cast_slice_mut(&mut *out.xyz);
    bits.par_chunks_mut(TASK_POINTS).zip(out.xy64.par_chunks_mut(TASK_POINTS)).for_each(|(bits, xy64)| {
        for (b, xy) in bits.iter_mut().zip(xy64.iter_mut()) {
            let z = f64::from_bits(u64::from(b[0]) | (u64::from(b[1]) << 32));
            let shifted = [xy[0] - offset[0], xy[1] - offset[1], z - offset[2]];
            *b = shifted.map(|v| (v as f32).to_bits());
            *xy = [shifted[0], shifted[1]];
        }
    });
}

/// Writes a block's points, in their own float64 coordinates, into `out`
/// after the `filled` already there (see [`fill_shifted`]).
pub(crate) fn fill_chunk(layout: &impl RecordLayout, block: &[u8], out: &mut super::ChunkColumnsMut<'_>, filled: &mut usize) {
    let stride = layout.record_len();
    let n = (block.len() / stride).min(out.xyz.len() - *filled);
    let range = *filled..*filled + n;
    *filled += n;
    let block = &block[..n * stride];
    let tasks = n.div_ceil(TASK_POINTS);
    let mut rgb = task_runs(out.rgb.as_deref_mut(), range.clone(), tasks);
    let mut labels = task_runs(out.labels.as_deref_mut(), range.clone(), tasks);
    block
        .par_chunks(stride * TASK_POINTS)
        .zip(out.xyz[range].par_chunks_mut(TASK_POINTS))
        .zip(rgb.par_iter_mut().zip(labels.par_iter_mut()))
        .for_each(|((records, xyz), (rgb, labels))| {
            for (out, record) in xyz.iter_mut().zip(records.chunks_exact(stride)) {
                *out = layout.xyz(record);
            }
            for (out, record) in rgb.iter_mut().zip(records.chunks_exact(stride)) {
                *out = layout.rgb(record);
            }
            for (out, record) in labels.iter_mut().zip(records.chunks_exact(stride)) {
                *out = layout.label(record);
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sixteen_bit_colour_rounds_as_float64_division_does() {
        for v in 0..=u16::MAX {
            assert_eq!(sixteen_to_eight(v), (f64::from(v) / 257.0).round() as u8, "{v}");
            assert_eq!(sixteen_to_eight(v), (f64::from(v) * (1.0 / 257.0)).round() as u8, "{v}");
        }
    }
}
