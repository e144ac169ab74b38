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
//! [`fill_shifted`] on a second; PLY: [`fill_unshifted`] on one pass, then
//! [`shift_in_place`] in memory.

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
    let mut runs: Vec<&mut [T]> = match column {
        Some(column) => column[range].chunks_mut(TASK_POINTS).collect(),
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

/// The first of a one-file-pass scene's two passes: writes a block's points
/// into `out` after the `filled` already there, not shifted yet (the
/// minimum is not known before the last point), and widens `extent` by
/// them. x and y go to `xy64` as they are; z, a float64 too, is parked in
/// the 8 bytes of `xyz`'s first two float32 as its raw bits (integers: no
/// float32 value is made of them). [`shift_in_place`] then finishes.
pub(crate) fn fill_unshifted(layout: &impl RecordLayout, block: &[u8], out: &mut super::ColumnsMut<'_>, filled: &mut usize, extent: &mut super::Extent) {
    let stride = layout.record_len();
    let n = (block.len() / stride).min(out.xyz.len() - *filled);
    let range = *filled..*filled + n;
    *filled += n;
    let block = &block[..n * stride];
    let tasks = n.div_ceil(TASK_POINTS);
    let mut rgb = task_runs(out.rgb.as_deref_mut(), range.clone(), tasks);
    let mut labels = task_runs(out.labels.as_deref_mut(), range.clone(), tasks);
    let bits: &mut [[u32; 3]] = bytemuck::cast_slice_mut(&mut out.xyz[range.clone()]);
    let block_extent = block
        .par_chunks(stride * TASK_POINTS)
        .zip(bits.par_chunks_mut(TASK_POINTS))
        .zip(out.xy64[range].par_chunks_mut(TASK_POINTS))
        .zip(rgb.par_iter_mut().zip(labels.par_iter_mut()))
        .map(|(((records, bits), xy64), (rgb, labels))| {
            let mut extent = super::Extent::EMPTY;
            for (k, record) in records.chunks_exact(stride).enumerate() {
                let p = layout.xyz(record);
                extent.add(p);
                let z = p[2].to_bits();
                bits[k] = [z as u32, (z >> 32) as u32, 0];
                xy64[k] = [p[0], p[1]];
            }
            for (out, record) in rgb.iter_mut().zip(records.chunks_exact(stride)) {
                *out = layout.rgb(record);
            }
            for (out, record) in labels.iter_mut().zip(records.chunks_exact(stride)) {
                *out = layout.label(record);
            }
            extent
        })
        .reduce(|| super::Extent::EMPTY, super::Extent::merge);
    *extent = super::Extent::merge(std::mem::replace(extent, super::Extent::EMPTY), block_extent);
}

/// The second pass of a one-file-pass scene, in memory: every point that
/// [`fill_unshifted`] wrote is shifted by `offset` in float64, then cast to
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
