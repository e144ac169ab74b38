//! LAS and LAZ scenes (versions 1.0-1.4, every point format). The `las`
//! crate parses the header and decodes LAZ with its LASzip codec; the point
//! records of uncompressed LAS are read straight from the file and decoded
//! in parallel by their layout (`LasLayout`, see `records.rs`): the
//! crate's readers go point by point or column by column on one thread,
//! slower than laspy.
//!
//! Coordinates come scaled and offset to float64 as the header defines;
//! RGB, where the point format has it, is 16-bit in LAS: it is divided by
//! 257 (65535 becomes 255) when any value of the first chunk exceeds 255,
//! and kept as it is otherwise (writers that store 8-bit values). The
//! classification is the label, unless every point of the first chunk is
//! class 0 ("created, never classified"): then the scene has no labels.
//! Points are read a chunk at a time ([`LasStream`]), so a scan larger than
//! memory streams.

use std::fs::File;
use std::io::{Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::mpsc;

use rayon::prelude::*;

use super::{byte_error, records, Extent, SceneChunk};
use crate::error::{Error, Result};
use crate::memory;
use crate::s3dis::store;

/// Points decoded per read when reading a whole file.
pub const CHUNK_POINTS: usize = 1 << 20;

fn las_error(path: &Path, error: las::Error) -> Error {
    match error {
        las::Error::Io(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Error::Format {
            path: path.to_path_buf(),
            line: None,
            message: "the file ends early (inside its header, VLRs or points): it is truncated".into(),
        },
        las::Error::Io(e) => Error::io(path, e),
        other => Error::Format { path: path.to_path_buf(), line: None, message: format!("not a readable LAS/LAZ file: {other}") },
    }
}

/// The first chunk's decisions, kept for the rest of the file so every
/// chunk of one scan is read alike.
#[derive(Debug, Clone, Copy)]
struct Decisions {
    divide_colour: bool,
    labelled: bool,
}

/// The `las` crate's reader is not `Send` (its point reader is a boxed trait
/// object without the bound), so it lives on a thread of its own that decodes
/// the chunks asked for; the stream itself can then move between threads (a
/// Python object must be able to), and decoding the next chunk never blocks
/// on anything but the file.
struct DecodeThread {
    requests: Option<mpsc::Sender<u64>>,
    replies: mpsc::Receiver<las::Result<las::PointData>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl DecodeThread {
    fn start(path: &Path) -> Result<(DecodeThread, las::Header)> {
        let (request_tx, request_rx) = mpsc::channel::<u64>();
        let (reply_tx, reply_rx) = mpsc::channel();
        let (header_tx, header_rx) = mpsc::channel();
        let owned = path.to_path_buf();
        let thread = std::thread::Builder::new()
            .name("las-reader".into())
            .spawn(move || {
                let mut reader = match las::Reader::from_path(&owned) {
                    Ok(reader) => reader,
                    Err(e) => {
                        let _ = header_tx.send(Err(e));
                        return;
                    }
                };
                if header_tx.send(Ok(reader.header().clone())).is_err() {
                    return;
                }
                while let Ok(n) = request_rx.recv() {
                    if reply_tx.send(reader.read_points(n)).is_err() {
                        return;
                    }
                }
            })
            .map_err(|e| Error::io(path, e))?;
        let header = header_rx
            .recv()
            .map_err(|_| Error::invalid(format!("{}: the LAS reader's thread stopped before reading the header", path.display())))?
            .map_err(|e| las_error(path, e))?;
        Ok((DecodeThread { requests: Some(request_tx), replies: reply_rx, thread: Some(thread) }, header))
    }

    fn read_points(&self, path: &Path, n: u64) -> Result<las::Result<las::PointData>> {
        let stopped = || Error::invalid(format!("{}: the LAS reader's thread stopped", path.display()));
        self.requests.as_ref().ok_or_else(stopped)?.send(n).map_err(|_| stopped())?;
        self.replies.recv().map_err(|_| stopped())
    }
}

impl Drop for DecodeThread {
    fn drop(&mut self) {
        // Closing the request channel ends the thread's loop.
        self.requests.take();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Where a point record's fields lie, and the first chunk's decisions:
/// the [`records::RecordLayout`] of LAS point formats 0-10.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LasLayout {
    record_len: usize,
    scale: [f64; 3],
    offset: [f64; 3],
    /// Byte offset of red, green, blue (u16 each), where the format has colour.
    rgb_at: Option<usize>,
    /// The classification's byte, and the bits of it that are the class.
    class_at: usize,
    class_mask: u8,
    decisions: Decisions,
}

impl LasLayout {
    fn new(header: &las::Header) -> LasLayout {
        let format = header.point_format();
        let t = header.transforms();
        // X Y Z, intensity, flags (2 bytes, or 3 extended), scan angle and
        // user data (2, or 3 extended), point source ID: 20 or 22 bytes;
        // then GPS time (8) where present, then colour (LAS 1.4 R15, 2.6).
        let base = if format.is_extended { 22 } else { 20 };
        let rgb_at = format.has_color.then_some(base + if format.has_gps_time { 8 } else { 0 });
        let (class_at, class_mask) = if format.is_extended { (16, 0xff) } else { (15, 0b0001_1111) };
        LasLayout {
            record_len: usize::from(format.len()),
            scale: [t.x.scale, t.y.scale, t.z.scale],
            offset: [t.x.offset, t.y.offset, t.z.offset],
            rgb_at,
            class_at,
            class_mask,
            decisions: Decisions { divide_colour: false, labelled: false },
        }
    }

    /// The decisions the records of `block` call for: colour above 255
    /// (16-bit, divided by 257), a class other than 0 (labelled).
    fn decide(&self, block: &[u8]) -> Decisions {
        let rgb_at = self.rgb_at;
        block
            .par_chunks_exact(self.record_len)
            .fold(
                || Decisions { divide_colour: false, labelled: false },
                |mut d, r| {
                    if let Some(at) = rgb_at {
                        let high = r[at + 1] | r[at + 3] | r[at + 5];
                        d.divide_colour |= high != 0;
                    }
                    d.labelled |= r[self.class_at] & self.class_mask != 0;
                    d
                },
            )
            .reduce(|| Decisions { divide_colour: false, labelled: false }, Decisions::or)
    }
}

impl records::RecordLayout for LasLayout {
    fn record_len(&self) -> usize {
        self.record_len
    }

    /// The header's transform of each coordinate (`las::Transform::direct`).
    #[inline(always)]
    fn xyz(&self, r: &[u8]) -> [f64; 3] {
        let raw = |at: usize| f64::from(i32::from_le_bytes([r[at], r[at + 1], r[at + 2], r[at + 3]]));
        [self.scale[0] * raw(0) + self.offset[0], self.scale[1] * raw(4) + self.offset[1], self.scale[2] * raw(8) + self.offset[2]]
    }

    fn has_rgb(&self) -> bool {
        self.rgb_at.is_some()
    }

    #[inline(always)]
    fn rgb(&self, r: &[u8]) -> [u8; 3] {
        let Some(at) = self.rgb_at else { return [0; 3] };
        let divide = self.decisions.divide_colour;
        let eight = |at: usize| {
            let v = u16::from_le_bytes([r[at], r[at + 1]]);
            if divide { records::sixteen_to_eight(v) } else { v.min(255) as u8 }
        };
        [eight(at), eight(at + 2), eight(at + 4)]
    }

    fn has_labels(&self) -> bool {
        self.decisions.labelled
    }

    #[inline(always)]
    fn label(&self, r: &[u8]) -> u8 {
        r[self.class_at] & self.class_mask
    }
}

impl Decisions {
    fn or(a: Decisions, b: Decisions) -> Decisions {
        Decisions { divide_colour: a.divide_colour || b.divide_colour, labelled: a.labelled || b.labelled }
    }
}

/// Where the point records come from.
enum Points {
    /// Uncompressed LAS: the records read straight from the file, in blocks
    /// (the two buffers: one read while one is decoded).
    Raw { file: File, start: u64, buffers: [Vec<u8>; 2] },
    /// LAZ: decompressed by the las crate's codec on its thread.
    Laz(DecodeThread),
}

/// A LAS/LAZ file's points, read a chunk at a time.
pub struct LasStream {
    path: PathBuf,
    points: Points,
    header: las::Header,
    layout: LasLayout,
    total: u64,
    read: u64,
    decided: bool,
}

impl LasStream {
    /// Opens `path` and reads its header; a header announcing more points
    /// than an uncompressed file holds is a truncated file, refused here.
    pub fn open(path: &Path) -> Result<LasStream> {
        let header = las::Reader::from_path(path).map_err(|e| las_error(path, e))?.header().clone();
        let total = header.number_of_points();
        let format = *header.point_format();
        let points = if format.is_compressed {
            Points::Laz(DecodeThread::start(path)?.0)
        } else {
            let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
            let raw = las::raw::Header::read_from(&mut file).map_err(|e| las_error(path, e))?;
            let start = u64::from(raw.offset_to_point_data);
            let needed = u128::from(start) + u128::from(total) * u128::from(format.len());
            let size = file.metadata().map_err(|e| Error::io(path, e))?.len();
            if u128::from(size) < needed {
                let whole = (u128::from(size).saturating_sub(u128::from(start))) / u128::from(format.len().max(1));
                return Err(byte_error(
                    path,
                    size,
                    format!(
                        "the file ends early: the header announces {total} points of {} bytes from byte {start}, {needed} bytes in all, but the file has {size} (only {whole} whole points); it is truncated",
                        format.len(),
                    ),
                ));
            }
            file.seek(SeekFrom::Start(start)).map_err(|e| Error::io(path, e))?;
            Points::Raw { file, start, buffers: Default::default() }
        };
        let layout = LasLayout::new(&header);
        Ok(LasStream { path: path.to_path_buf(), points, header, layout, total, read: 0, decided: false })
    }

    /// Points in the file, as the header says.
    pub fn len(&self) -> u64 {
        self.total
    }

    pub fn is_empty(&self) -> bool {
        self.total == 0
    }

    pub fn header(&self) -> &las::Header {
        &self.header
    }

    /// The header's bounds: (minimum, maximum) corners in float64.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let b = self.header.bounds();
        ([b.min.x, b.min.y, b.min.z], [b.max.x, b.max.y, b.max.z])
    }

    fn truncated(&self, after: u64) -> Error {
        Error::Format {
            path: self.path.clone(),
            line: None,
            message: format!("the file ends after point {after} of the {} its header announces: it is truncated", self.total),
        }
    }

    /// The next `max_points` points (fewer at the end), or `None` once all
    /// have been read.
    pub fn read_chunk(&mut self, max_points: usize) -> Result<Option<SceneChunk>> {
        if self.read >= self.total {
            return Ok(None);
        }
        let n = (self.total - self.read).min(max_points.max(1) as u64);
        let record = u64::from(self.header.point_format().len());
        memory::check_request::<u8>(usize::try_from(n * record).unwrap_or(usize::MAX), || {
            format!("{n} points of {}", self.path.display())
        })?;
        let first = self.read;
        let count = n as usize;
        let what = || format!("{n} points of {}", self.path.display());
        let chunk = match &mut self.points {
            Points::Raw { file, buffers, .. } => {
                Self::decide_first_chunk(&self.path, file, buffers, &mut self.layout, &mut self.decided, count)?;
                let layout = self.layout;
                let mut chunk = records::empty_chunk(&layout, count, what)?;
                let got = records::read_blocks(file, count, layout.record_len, buffers, |block| records::append_chunk(&layout, block, &mut chunk))
                    .map_err(|e| Error::io(&self.path, e))?;
                if got < n * record {
                    return Err(self.truncated(first + got / record));
                }
                chunk
            }
            Points::Laz(decoder) => {
                let data = decoder.read_points(&self.path, n)?.map_err(|e| match las_error(&self.path, e) {
                    Error::Format { path, line, message } => Error::Format {
                        path,
                        line,
                        message: format!("{message} (reading points {first}-{} of the {} the header announces)", first + n - 1, self.total),
                    },
                    other => other,
                })?;
                if (data.len() as u64) < n {
                    return Err(self.truncated(first + data.len() as u64));
                }
                if !self.decided {
                    self.layout.decisions = self.layout.decide(data.raw_bytes());
                    self.decided = true;
                }
                let mut chunk = records::empty_chunk(&self.layout, count, what)?;
                records::append_chunk(&self.layout, data.raw_bytes(), &mut chunk);
                chunk
            }
        };
        self.read += n;
        Ok(Some(chunk))
    }

    /// The first chunk's decisions for an uncompressed file, made before its
    /// colours and labels are decoded: one more reading of its records.
    fn decide_first_chunk(path: &Path, file: &mut File, buffers: &mut [Vec<u8>; 2], layout: &mut LasLayout, decided: &mut bool, count: usize) -> Result<()> {
        if *decided {
            return Ok(());
        }
        let mut decisions = Decisions { divide_colour: false, labelled: false };
        let here = file.stream_position().map_err(|e| Error::io(path, e))?;
        records::read_blocks(file, count, layout.record_len, buffers, |block| decisions = Decisions::or(decisions, layout.decide(block))).map_err(|e| Error::io(path, e))?;
        file.seek(SeekFrom::Start(here)).map_err(|e| Error::io(path, e))?;
        layout.decisions = decisions;
        *decided = true;
        Ok(())
    }

    /// The next chunk of at most `max_points`, for a caller that allocates
    /// its columns: uncompressed files are read that way, LAZ is not.
    pub(crate) fn next_chunk(&mut self, max_points: usize) -> Result<super::NextChunk> {
        let Points::Raw { file, buffers, .. } = &mut self.points else { return Ok(super::NextChunk::Built) };
        if self.read >= self.total {
            return Ok(super::NextChunk::End);
        }
        let count = usize::try_from(self.total - self.read).unwrap_or(usize::MAX).min(max_points.max(1));
        Self::decide_first_chunk(&self.path, file, buffers, &mut self.layout, &mut self.decided, count)?;
        use records::RecordLayout;
        Ok(super::NextChunk::Fill(super::SceneShape { count, rgb: self.layout.has_rgb(), labels: self.layout.has_labels() }))
    }

    /// Reads the next chunk (of [`LasStream::next_chunk`]'s shape) into `out`.
    pub(crate) fn read_chunk_into(&mut self, out: &mut super::ChunkColumnsMut<'_>) -> Result<()> {
        let super::NextChunk::Fill(shape) = self.next_chunk(out.xyz.len())? else {
            return Err(Error::invalid(format!("{}: these points are not read into given columns", self.path.display())));
        };
        out.check(shape, &self.path)?;
        let Points::Raw { file, buffers, .. } = &mut self.points else { unreachable!("next_chunk said Fill") };
        let (layout, first) = (self.layout, self.read);
        let mut filled = 0;
        let got = records::read_blocks(file, shape.count, layout.record_len, buffers, |block| records::fill_chunk(&layout, block, out, &mut filled)).map_err(|e| Error::io(&self.path, e))?;
        let record = layout.record_len as u64;
        if got < shape.count as u64 * record {
            return Err(self.truncated(first + got / record));
        }
        self.read += shape.count as u64;
        Ok(())
    }

    /// The first of a scene's two passes, for an uncompressed file: the
    /// minimum corner and the first chunk's decisions, the stream left at
    /// the first point again. `None` for LAZ, or where a point is bad (the
    /// general path names it).
    pub(crate) fn first_pass(&mut self) -> Result<Option<(LasLayout, [f64; 3])>> {
        let Points::Raw { file, start, buffers } = &mut self.points else { return Ok(None) };
        let (Ok(count), 0) = (usize::try_from(self.total), self.read) else { return Ok(None) };
        let start = *start;
        let mut layout = self.layout;
        let record = layout.record_len;
        let mut extent = Extent::EMPTY;
        let mut decisions = Decisions { divide_colour: false, labelled: false };
        let mut seen = 0usize;
        let got = records::read_blocks(file, count, record, buffers, |block| {
            // Decisions from the first chunk, as a stream of chunks of
            // CHUNK_POINTS would make them.
            let first = block.len().min(CHUNK_POINTS.saturating_sub(seen) * record);
            let (part, ()) = rayon::join(|| layout.decide(&block[..first]), || extent = Extent::merge(std::mem::replace(&mut extent, Extent::EMPTY), records::block_extent(&layout, block)));
            decisions = Decisions::or(decisions, part);
            seen += block.len() / record;
        })
        .map_err(|e| Error::io(&self.path, e))?;
        file.seek(SeekFrom::Start(start)).map_err(|e| Error::io(&self.path, e))?;
        if got < (count * record) as u64 {
            return Err(self.truncated(got / record as u64));
        }
        layout.decisions = decisions;
        Ok(extent.offset().map(|offset| (layout, offset)))
    }

    /// The second pass: every point, shifted by `offset`, into `out`.
    pub(crate) fn second_pass(&mut self, layout: &LasLayout, offset: [f64; 3], out: &mut super::ColumnsMut<'_>) -> Result<()> {
        let Points::Raw { file, buffers, .. } = &mut self.points else {
            return Err(Error::invalid(format!("{}: a LAZ file is read in one pass", self.path.display())));
        };
        let count = out.xyz.len();
        let record = layout.record_len;
        let mut filled = 0;
        let got = records::read_blocks(file, count, record, buffers, |block| records::fill_shifted(layout, block, offset, out, &mut filled)).map_err(|e| Error::io(&self.path, e))?;
        if got < (count * record) as u64 {
            return Err(self.truncated(got / record as u64));
        }
        self.read = self.total;
        Ok(())
    }
}

/// Reads every point of a LAS/LAZ file.
pub fn read_points(path: &Path) -> Result<SceneChunk> {
    let mut stream = LasStream::open(path)?;
    let total = usize::try_from(stream.len()).unwrap_or(usize::MAX);
    let mut whole = SceneChunk { xyz: memory::try_with_capacity(total, || format!("the points of {} ({total})", path.display()))?, ..SceneChunk::default() };
    while let Some(chunk) = stream.read_chunk(CHUNK_POINTS)? {
        whole.xyz.extend_from_slice(&chunk.xyz);
        if let Some(rgb) = chunk.rgb {
            whole.rgb.get_or_insert_with(|| Vec::with_capacity(total)).extend_from_slice(&rgb);
        }
        if let Some(labels) = chunk.labels {
            whole.labels.get_or_insert_with(|| Vec::with_capacity(total)).extend_from_slice(&labels);
        }
    }
    Ok(whole)
}

/// Copies the LAS/LAZ file `input` to `output`, point by point, with only
/// the classification replaced by `labels` (one per point, in file order):
/// the header (version, point format, scales, offsets, GUID, software
/// fields), the VLRs and EVLRs and every other attribute of every point are
/// kept. LAZ stays LAZ. Streams `chunk_points` points at a time; the output
/// is written to a temporary file and renamed into place. Point formats 0-5
/// hold classes 0-31 (their other 3 bits, synthetic / key-point / withheld,
/// are kept); formats 6-10 hold 0-255.
pub fn write_las_with_labels(input: &Path, output: &Path, labels: &[u8], chunk_points: usize) -> Result<()> {
    if output.exists() && same_file(input, output) {
        return Err(Error::invalid(format!(
            "write_las_with_labels: the output {} is the input; write the labelled copy to another path (the input is never modified)",
            output.display()
        )));
    }
    let mut reader = las::Reader::from_path(input).map_err(|e| las_error(input, e))?;
    let header = reader.header().clone();
    let total = header.number_of_points();
    if labels.len() as u64 != total {
        return Err(Error::invalid(format!("write_las_with_labels: {} labels for the {total} points of {}", labels.len(), input.display())));
    }
    let format = *header.point_format();
    if !format.is_extended {
        if let Some(index) = labels.iter().position(|&l| l > 31) {
            return Err(Error::invalid(format!(
                "write_las_with_labels: label {} (point {index}) does not fit point format {} of {}, which holds classes 0-31; write a PLY, or convert the input to point format 6 or later",
                labels[index],
                format.to_u8().unwrap_or(0),
                input.display()
            )));
        }
    }
    let (class_byte, keep_mask) = if format.is_extended { (16, 0u8) } else { (15, 0b1110_0000u8) };
    store::write_via_temporary(output, |temporary| {
        let file = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(temporary)?);
        let to_io = |e: las::Error| match e {
            las::Error::Io(e) => e,
            other => std::io::Error::other(other.to_string()),
        };
        // The writer's Drop closes it and panics if that fails, which it does
        // after any error (the header's counts refuse the points): it is only
        // dropped once closed, and leaked on an error path (its temporary
        // file is removed by write_via_temporary).
        let mut writer = std::mem::ManuallyDrop::new(las::Writer::new(file, without_laszip_vlr(header.clone()).map_err(to_io)?).map_err(to_io)?);
        let mut copy = || -> std::io::Result<()> {
        let mut done = 0usize;
        while (done as u64) < total {
            let n = (total - done as u64).min(chunk_points.max(1) as u64);
            let data = reader.read_points(n).map_err(to_io)?;
            if data.is_empty() {
                return Err(std::io::Error::new(std::io::ErrorKind::UnexpectedEof, format!("{} ends after {done} of its {total} points", input.display())));
            }
            let record = data.record_len();
            let mut bytes = data.raw_bytes().to_vec();
            for (k, rec) in bytes.chunks_exact_mut(record).enumerate() {
                rec[class_byte] = (rec[class_byte] & keep_mask) | labels[done + k];
            }
            let relabelled = las::PointDataBuilder::new()
                .with_format(*data.format())
                .with_transforms(*data.transforms())
                .build_from_bytes(bytes)
                .map_err(to_io)?;
            writer.write_points(&relabelled).map_err(to_io)?;
            done += data.len();
        }
        writer.close().map_err(to_io)
        };
        copy()?;
        let mut file = std::mem::ManuallyDrop::into_inner(writer).into_inner().map_err(to_io)?;
        std::io::Write::flush(&mut file)?;
        drop(file);
        keep_header_fields(input, temporary)
    })
}

/// The header without its laszip VLR: the `las` writer adds its own for a
/// compressed output (its `add_laz_vlr` does not drop an existing one), and a
/// LAZ copy held two of them, which laspy lists as a foreign VLR. Headers
/// without one (LAS) are returned as they are.
fn without_laszip_vlr(header: las::Header) -> las::Result<las::Header> {
    if !header.vlrs().iter().any(las::laz::is_laszip_vlr) {
        return Ok(header);
    }
    let mut builder = las::Builder::from(header);
    builder.vlrs.retain(|vlr| !las::laz::is_laszip_vlr(vlr));
    builder.into_header()
}

/// Header fields the `las` writer rewrites that a copy keeps from its input,
/// as (byte offset, length), the same in every LAS version: the global
/// encoding (the writer sets the WKT bit for point formats 6-10, which some
/// writers leave clear) and the six bounds, float64 max x, min x, max y,
/// min y, max z, min z (recomputed from the points on closing and widened by
/// a scale step: 500012.001 became 500012.0 in a test). The points are the
/// input's, so its fields are theirs. The header is uncompressed in LAZ too.
const KEPT_FIELDS: [(u64, usize); 2] = [(6, 2), (179, 48)];

/// Puts the input's [`KEPT_FIELDS`] back into the copy.
fn keep_header_fields(input: &Path, copy: &Path) -> std::io::Result<()> {
    use std::io::{Read, Seek, SeekFrom, Write};
    let mut source = std::fs::File::open(input)?;
    let mut target = std::fs::OpenOptions::new().write(true).open(copy)?;
    for (at, len) in KEPT_FIELDS {
        let mut bytes = vec![0u8; len];
        source.seek(SeekFrom::Start(at))?;
        source.read_exact(&mut bytes)?;
        target.seek(SeekFrom::Start(at))?;
        target.write_all(&bytes)?;
    }
    Ok(())
}

/// Whether two existing paths name one file.
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}
