//! LAS and LAZ scenes (versions 1.0-1.4, every point format), through the
//! `las` crate and its LASzip codec.
//!
//! Coordinates come scaled and offset to float64 as the header defines;
//! RGB, where the point format has it, is 16-bit in LAS: it is divided by
//! 257 (65535 becomes 255) when any value of the first chunk exceeds 255,
//! and kept as it is otherwise (writers that store 8-bit values). The
//! classification is the label, unless every point of the first chunk is
//! class 0 ("created, never classified"): then the scene has no labels.
//! Points are read a chunk at a time ([`LasStream`]), so a scan larger than
//! memory streams.

use std::path::{Path, PathBuf};
use std::sync::mpsc;

use super::{byte_error, SceneChunk};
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

/// A LAS/LAZ file's points, read a chunk at a time.
pub struct LasStream {
    path: PathBuf,
    decoder: DecodeThread,
    header: las::Header,
    total: u64,
    read: u64,
    decisions: Option<Decisions>,
}

impl LasStream {
    /// Opens `path` and reads its header; a header announcing more points
    /// than an uncompressed file holds is a truncated file, refused here.
    pub fn open(path: &Path) -> Result<LasStream> {
        let (decoder, header) = DecodeThread::start(path)?;
        let total = header.number_of_points();
        let format = header.point_format();
        if !format.is_compressed {
            let raw = header.clone().into_raw().map_err(|e| las_error(path, e))?;
            let needed = u128::from(raw.offset_to_point_data) + u128::from(total) * u128::from(format.len());
            let size = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
            if u128::from(size) < needed {
                let whole = (u128::from(size).saturating_sub(u128::from(raw.offset_to_point_data))) / u128::from(format.len().max(1));
                return Err(byte_error(
                    path,
                    size,
                    format!(
                        "the file ends early: the header announces {total} points of {} bytes from byte {}, {needed} bytes in all, but the file has {size} (only {whole} whole points); it is truncated",
                        format.len(),
                        raw.offset_to_point_data
                    ),
                ));
            }
        }
        Ok(LasStream { path: path.to_path_buf(), decoder, header, total, read: 0, decisions: None })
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
        let data = self.decoder.read_points(&self.path, n)?.map_err(|e| match las_error(&self.path, e) {
            Error::Format { path, line, message } => Error::Format {
                path,
                line,
                message: format!("{message} (reading points {first}-{} of the {} the header announces)", first + n - 1, self.total),
            },
            other => other,
        })?;
        if (data.len() as u64) < n {
            return Err(Error::Format {
                path: self.path.clone(),
                line: None,
                message: format!("the file ends after point {} of the {} its header announces: it is truncated", first + data.len() as u64, self.total),
            });
        }
        self.read += n;
        let xyz: Vec<[f64; 3]> = data.x().zip(data.y()).zip(data.z()).map(|((x, y), z)| [x, y, z]).collect();
        let decisions = *self.decisions.get_or_insert_with(|| Decisions {
            divide_colour: data.rgb().is_some_and(|mut rgb| rgb.any(|(r, g, b)| r.max(g).max(b) > 255)),
            labelled: data.classification().any(|c| c != 0),
        });
        let rgb = data.rgb().map(|rgb| {
            rgb.map(|(r, g, b)| {
                let eight = |v: u16| if decisions.divide_colour { ((f64::from(v) / 257.0).round()) as u8 } else { v.min(255) as u8 };
                [eight(r), eight(g), eight(b)]
            })
            .collect()
        });
        let labels = decisions.labelled.then(|| data.classification().collect());
        Ok(Some(SceneChunk { xyz, rgb, labels }))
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
        let mut writer = std::mem::ManuallyDrop::new(las::Writer::new(file, header.clone()).map_err(to_io)?);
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
        std::io::Write::flush(&mut file)
    })
}

/// Whether two existing paths name one file.
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}
