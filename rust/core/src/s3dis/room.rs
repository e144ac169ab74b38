//! Reading one raw S3DIS room: `Area_N/<room>/Annotations/<class>_<k>.txt`.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use rayon::prelude::*;

use crate::blocks::{BlockOptions, BlockPlan, Blocks};
use super::parse::{self, Point, Repair};
use super::{CLASSES, CLUTTER};
use crate::error::{Error, Result};
use crate::parallel;

/// What to do with a line that has no valid reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BadLinePolicy {
    /// Stop with [`Error::Format`] naming the file and line (the default).
    #[default]
    Error,
    /// Drop the line and record it in the room's report.
    Skip,
}

impl FromStr for BadLinePolicy {
    type Err = Error;

    fn from_str(text: &str) -> Result<Self> {
        match text {
            "error" => Ok(BadLinePolicy::Error),
            "skip" => Ok(BadLinePolicy::Skip),
            other => Err(Error::invalid(format!(
                "unknown on_bad_line {other:?}; use \"error\" or \"skip\""
            ))),
        }
    }
}

/// What happened to a line that did not parse as it stood.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// A control byte was deleted or read as a space; the point is kept.
    Repaired,
    /// The line (or an empty file) was dropped under [`BadLinePolicy::Skip`].
    Skipped,
}

impl Action {
    pub fn as_str(self) -> &'static str {
        match self {
            Action::Repaired => "repaired",
            Action::Skipped => "skipped",
        }
    }
}

/// One repaired or skipped line. `line` is 1-based (0 for a whole file);
/// `text` is the raw line with non-printable bytes written `\xNN`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportEntry {
    pub file: PathBuf,
    pub line: u64,
    pub action: Action,
    pub text: String,
    pub detail: String,
}

/// The annotation file a run of a room's points came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SourceFile {
    pub path: PathBuf,
    /// The room index of the file's first point (points keep file order).
    pub first: usize,
}

/// One room: points shifted so the minimum corner is the origin.
#[derive(Debug, Clone, Default)]
pub struct Room {
    /// `Area_N`, the name of the room folder's parent.
    pub area: String,
    /// The room folder's name, e.g. `conferenceRoom_1`.
    pub name: String,
    /// Coordinates minus `offset`, in float32.
    pub xyz: Vec<[f32; 3]>,
    /// The raw minimum corner: raw = xyz + offset (float64).
    pub offset: [f64; 3],
    pub rgb: Vec<[u8; 3]>,
    /// Index into [`CLASSES`].
    pub label: Vec<u8>,
    pub report: Vec<ReportEntry>,
    /// x and y minus `offset` in float64, as PointNet computes them: block
    /// membership and the grid's extent are decided on these (see
    /// [`Room::blocks`]). Empty where unknown (a room made from float32
    /// arrays), and then the float32 `xyz` decides.
    pub xy64: Vec<[f64; 2]>,
    /// The files of the points, in order, to name a point's file and line in
    /// an error (empty where unknown).
    pub sources: Vec<SourceFile>,
}

impl Room {
    pub fn len(&self) -> usize {
        self.xyz.len()
    }

    pub fn is_empty(&self) -> bool {
        self.xyz.is_empty()
    }

    /// The file and 1-based line of point `index`, found by reading its file
    /// again (only errors need it, so points carry no line numbers); `None`
    /// where the room has no files or the file changed since.
    pub fn locate(&self, index: usize) -> Option<(PathBuf, u64)> {
        locate_point(&self.sources, index)
    }

    /// Plans the room's blocks (see [`BlockPlan`]): membership and the grid's
    /// extent decided on [`Room::xy64`] where the room has it (PointNet's
    /// float64 rule), else on the float32 `xyz`; an error about one point
    /// names its file and line.
    pub fn block_plan(&self, options: &BlockOptions) -> Result<BlockPlan<'_>> {
        let locate = |index: usize| self.locate(index);
        if self.xy64.len() == self.xyz.len() {
            BlockPlan::with_coordinates(&self.xyz, &self.xy64, &self.rgb, &self.label, options, &locate)
        } else {
            BlockPlan::with_coordinates(&self.xyz, &self.xyz, &self.rgb, &self.label, options, &locate)
        }
    }

    /// Cuts the room into blocks, as [`Room::block_plan`] decides them.
    pub fn blocks(&self, options: &BlockOptions) -> Result<Blocks> {
        self.block_plan(options)?.into_blocks()
    }
}

/// [`Room::locate`] over a room's source files.
pub fn locate_point(sources: &[SourceFile], index: usize) -> Option<(PathBuf, u64)> {
    let file = sources.partition_point(|s| s.first <= index).checked_sub(1)?;
    let source = &sources[file];
    let mut buffer = Vec::new();
    read_file(&source.path, &mut buffer).ok()?;
    let line = line_of_point(&buffer, index - source.first)?;
    Some((source.path.clone(), line))
}

/// The 1-based line of a file's `k`-th point (0-based), by the reader's own
/// rule of which lines give points (a bad line skipped gives none).
pub(super) fn line_of_point(bytes: &[u8], k: usize) -> Option<u64> {
    let mut seen = 0usize;
    for (number, line) in bytes.split(|&b| b == b'\n').enumerate() {
        if point_of_line(line).is_some() {
            if seen == k {
                return Some(number as u64 + 1);
            }
            seen += 1;
        }
    }
    None
}

/// The point a line (without its `\n`) gives, by the slow path of
/// `parse_chunk` (which the fast paths equal): parsed, else repaired.
pub(super) fn point_of_line(line: &[u8]) -> Option<Point> {
    match parse::parse_line(line) {
        Ok(point) if !line.iter().any(|&b| parse::is_control(b)) => Some(point),
        _ if parse::is_empty_line(line) => None,
        _ => match parse::repair_line(line) {
            Repair::Repaired { point, .. } => Some(point),
            Repair::Failed { .. } => None,
        },
    }
}

/// Chunks of a file are parsed in parallel; this size keeps the pool busy
/// while the per-chunk bookkeeping stays negligible.
const CHUNK_BYTES: usize = 1 << 20;

/// Class names S3DIS uses besides the 13, read as clutter (the reference
/// doc's rule; S3DIS has `stairs`).
pub const CLUTTER_ALIASES: [&str; 1] = ["stairs"];

/// The label of an annotation file's class name (its name before the first
/// `_`): one of the 13, or clutter for [`CLUTTER_ALIASES`]; `None` for any
/// other name (a misspelling such as `wal` must not become clutter unseen).
pub fn class_label(class: &str) -> Option<u8> {
    if CLUTTER_ALIASES.contains(&class) {
        return Some(CLUTTER);
    }
    CLASSES.iter().position(|&c| c == class).map(|i| i as u8)
}

/// What kind of thing a path is, when it is not a regular file (after
/// following symlinks), or why it cannot be followed. Only the type is
/// looked at: a FIFO or a device is never opened.
fn not_a_regular_file(path: &Path) -> Result<Option<String>> {
    let own = std::fs::symlink_metadata(path).map_err(|e| Error::io(path, e))?;
    let kind = if own.file_type().is_symlink() {
        match std::fs::metadata(path) {
            Ok(target) => target.file_type(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Ok(Some("a dangling symlink (its target does not exist)".into()))
            }
            Err(e) => return Ok(Some(format!("a symlink that cannot be followed ({e})"))),
        }
    } else {
        own.file_type()
    };
    if kind.is_file() {
        return Ok(None);
    }
    let what = if kind.is_dir() { "a folder" } else { special_kind(kind) };
    let through = if own.file_type().is_symlink() { "a symlink to " } else { "" };
    Ok(Some(format!("{through}{what}, not a regular file")))
}

#[cfg(unix)]
fn special_kind(kind: std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if kind.is_fifo() {
        "a FIFO (named pipe)"
    } else if kind.is_char_device() {
        "a character device"
    } else if kind.is_block_device() {
        "a block device"
    } else if kind.is_socket() {
        "a socket"
    } else {
        "a special file"
    }
}

#[cfg(not(unix))]
fn special_kind(_: std::fs::FileType) -> &'static str {
    "a special file"
}

/// An annotation file and the label of its class.
pub type LabelledFile = (PathBuf, u8);

/// The annotation files of a room folder, in file-name order, with labels,
/// and report entries for the folder's other entries.
///
/// Every entry is accounted for: `<class>_<k>.txt` with a known class (or
/// `stairs`) that is a regular file is read; one that looks like an
/// annotation file but cannot be read as one (a misspelled class, `.TXT`, a
/// dangling symlink or loop, a FIFO, a device, a folder) is an error under
/// [`BadLinePolicy::Error`] and a skipped entry of the report under
/// [`BadLinePolicy::Skip`]; anything else (hidden files such as macOS `._`
/// copies, other names) is reported as not read. Nothing but regular files
/// is ever opened, so nothing can hang on a FIFO or an endless device.
pub fn annotation_files(room_dir: &Path, policy: BadLinePolicy) -> Result<(Vec<LabelledFile>, Vec<ReportEntry>)> {
    let annotations = room_dir.join("Annotations");
    let entries = std::fs::read_dir(&annotations).map_err(|e| {
        let hint = if e.kind() == std::io::ErrorKind::NotFound {
            std::io::Error::new(
                e.kind(),
                "no Annotations folder; a room folder of S3DIS holds Annotations/<class>_<k>.txt",
            )
        } else {
            e
        };
        Error::io(&annotations, hint)
    })?;
    let mut files = Vec::new();
    let mut report = Vec::new();
    let passed_over = |path: &Path, detail: String| ReportEntry {
        file: path.to_path_buf(),
        line: 0,
        action: Action::Skipped,
        text: String::new(),
        detail,
    };
    let mut entries: Vec<_> = entries.map(|entry| entry.map(|e| e.path()).map_err(|e| Error::io(&annotations, e))).collect::<Result<_>>()?;
    entries.sort();
    for path in entries {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let stem = name.strip_suffix(".txt");
        let looks_like_annotation = stem.is_some() || name.to_ascii_lowercase().ends_with(".txt");
        if name.starts_with('.') || !looks_like_annotation {
            let why = if name.starts_with('.') { "a hidden file" } else { "not an annotation file (<class>_<k>.txt)" };
            report.push(passed_over(&path, format!("{why}; not read")));
            continue;
        }
        let fault = match stem {
            None => Some(format!(
                "{name:?} ends in {:?}; annotation files end in lower-case .txt (rename it to read it)",
                &name[name.len() - 4..]
            )),
            Some(stem) => {
                let class = stem.split('_').next().unwrap_or_default();
                match (class_label(class), not_a_regular_file(&path)?) {
                    (_, Some(kind)) => Some(format!("{kind}; annotation files must be regular files")),
                    (None, None) => Some(format!(
                        "class {class:?} is not one of the 13 S3DIS classes ({}) nor {} (read as clutter); rename the file",
                        CLASSES.join(", "),
                        CLUTTER_ALIASES.join(", ")
                    )),
                    (Some(label), None) => {
                        files.push((path.clone(), label));
                        None
                    }
                }
            }
        };
        if let Some(fault) = fault {
            if policy == BadLinePolicy::Error {
                return Err(Error::in_file(
                    path,
                    format!(
                        "{fault}; to leave such files out and list them in the report, pass on_bad_line=\"skip\" (CLI: --on-bad-line skip)"
                    ),
                ));
            }
            report.push(passed_over(&path, format!("{fault}; not read")));
        }
    }
    if files.is_empty() {
        return Err(Error::in_file(annotations, "no annotation files (<class>_<k>.txt) in this folder"));
    }
    Ok((files, report))
}

/// Byte ranges of `bytes` of about `CHUNK_BYTES`, each ending after a `\n`
/// (the last one at the end of the data).
fn chunk_ranges(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut ranges = Vec::new();
    let mut start = 0;
    while start < bytes.len() {
        let mut end = (start + CHUNK_BYTES).min(bytes.len());
        if end < bytes.len() {
            end = match memchr::memchr(b'\n', &bytes[end..]) {
                Some(k) => end + k + 1,
                None => bytes.len(),
            };
        }
        ranges.push((start, end));
        start = end;
    }
    ranges
}

/// A bad or repaired line, numbered within its chunk.
pub(super) struct Issue {
    pub(super) local_line: u64,
    pub(super) text: String,
    pub(super) outcome: Repair,
}

pub(super) struct ChunkResult {
    pub(super) points: Vec<Point>,
    /// Lines in the chunk (its `\n` count, plus a final unterminated line).
    pub(super) lines: u64,
    /// Under [`BadLinePolicy::Error`] parsing stops at the first failed line,
    /// which is then the last issue.
    pub(super) issues: Vec<Issue>,
}

pub(super) fn parse_chunk(bytes: &[u8], policy: BadLinePolicy) -> ChunkResult {
    let mut points = Vec::with_capacity(bytes.len() / 30 + 1);
    let mut issues = Vec::new();
    let mut lines = 0u64;
    let mut start = 0usize;
    while start < bytes.len() {
        if let Some((point, next)) = parse::parse_word_line(bytes, start).or_else(|| parse::parse_plain_line(bytes, start)) {
            points.push(point);
            lines += 1;
            start = next;
            continue;
        }
        let end = memchr::memchr(b'\n', &bytes[start..]).map_or(bytes.len(), |k| start + k);
        let line = &bytes[start..end];
        lines += 1;
        start = end + 1;
        match parse::parse_line(line) {
            // A control byte inside a token fails to parse; one beside a
            // token does not, but it is still reported (bytes vanished).
            Ok(point) if !line.iter().any(|&b| parse::is_control(b)) => points.push(point),
            _ if parse::is_empty_line(line) => {}
            _ => {
                let outcome = parse::repair_line(line);
                let failed = matches!(outcome, Repair::Failed { .. });
                if let Repair::Repaired { point, .. } = &outcome {
                    points.push(*point);
                }
                issues.push(Issue { local_line: lines, text: parse::escape(line), outcome });
                if failed && policy == BadLinePolicy::Error {
                    return ChunkResult { points, lines, issues };
                }
            }
        }
    }
    ChunkResult { points, lines, issues }
}

/// Parses one annotation file into `points`, adding to `report`.
struct FileResult {
    /// The points of each chunk, in file order (not concatenated: the final
    /// arrays are filled from them in parallel).
    chunks: Vec<Vec<Point>>,
    report: Vec<ReportEntry>,
}

impl FileResult {
    fn len(&self) -> usize {
        self.chunks.iter().map(Vec::len).sum()
    }
}

fn read_file(path: &Path, buffer: &mut Vec<u8>) -> Result<()> {
    use std::io::Read;
    buffer.clear();
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    // Checked again on the open file: it may have been replaced since.
    let kind = file.metadata().map_err(|e| Error::io(path, e))?.file_type();
    if !kind.is_file() {
        return Err(Error::io(path, std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a regular file")));
    }
    file.read_to_end(buffer).map_err(|e| Error::io(path, e))?;
    Ok(())
}

/// Reads a room folder: every `Annotations/*.txt` in file-name order, chunks
/// of all files parsed in parallel, shifted to the minimum corner.
pub fn load_room(room_dir: &Path, policy: BadLinePolicy) -> Result<Room> {
    let (files, mut report) = annotation_files(room_dir, policy)?;
    let name = room_dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let area = room_dir
        .parent()
        .and_then(Path::file_name)
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();

    // Collected in file order so that the error reported is the first one.
    let per_file: Vec<FileResult> = parallel::install(|| {
        files
            .par_iter()
            // One read buffer per worker, reused across files: fresh buffers
            // for every file cost a page fault per 4 KiB.
            .map_init(Vec::new, |buffer, (path, _)| parse_file(path, policy, buffer))
            .collect::<Vec<Result<_>>>()
    })?
    .into_iter()
    .collect::<Result<_>>()?;

    let total: usize = per_file.iter().map(FileResult::len).sum();
    if total == 0 {
        return Err(Error::in_file(room_dir.join("Annotations"), "the room holds no points"));
    }
    // Every chunk's slice of the final arrays, so they fill in parallel.
    let pieces: Vec<(&[Point], u8)> = per_file
        .iter()
        .zip(&files)
        .flat_map(|(file, (_, label))| file.chunks.iter().map(move |c| (c.as_slice(), *label)))
        .collect();
    let mut sources = Vec::with_capacity(files.len());
    let mut first = 0;
    for (file, (path, _)) in per_file.iter().zip(&files) {
        sources.push(SourceFile { path: path.clone(), first });
        first += file.len();
    }
    // The minimum corner and the maxima, with where each is (piece, point).
    type Extreme = [(f64, (usize, usize)); 3];
    let better = |a: Extreme, b: Extreme, lower: bool| -> Extreme {
        // Ties keep the earlier point, as a serial scan would.
        std::array::from_fn(|k| {
            let take_b = if lower { b[k].0 < a[k].0 || (b[k].0 == a[k].0 && b[k].1 < a[k].1) } else { b[k].0 > a[k].0 || (b[k].0 == a[k].0 && b[k].1 < a[k].1) };
            if take_b { b[k] } else { a[k] }
        })
    };
    let none = |v: f64| [(v, (usize::MAX, usize::MAX)); 3];
    let (lowest, highest) = parallel::install(|| {
        pieces
            .par_iter()
            .enumerate()
            .map(|(k, (points, _))| {
                let (mut low, mut high) = (none(f64::INFINITY), none(f64::NEG_INFINITY));
                for (i, p) in points.iter().enumerate() {
                    for axis in 0..3 {
                        let v = p.xyz[axis];
                        if v < low[axis].0 {
                            low[axis] = (v, (k, i));
                        }
                        if v > high[axis].0 {
                            high[axis] = (v, (k, i));
                        }
                    }
                }
                (low, high)
            })
            .reduce(|| (none(f64::INFINITY), none(f64::NEG_INFINITY)), |a, b| (better(a.0, b.0, true), better(a.1, b.1, false)))
    })?;
    let offset = lowest.map(|(v, _)| v);
    // Shifted coordinates are float32: a room wider than float32's range
    // (each value is within it, checked by the parser) would hold infinities.
    let piece_start: Vec<usize> = pieces.iter().scan(0, |at, (points, _)| Some(std::mem::replace(at, *at + points.len()))).collect();
    for axis in 0..3 {
        let span = highest[axis].0 - offset[axis];
        if (span as f32).is_infinite() {
            let (piece, i) = highest[axis].1;
            let (low_piece, low_i) = lowest[axis].1;
            let at = |piece: usize, i: usize| locate_point(&sources, piece_start[piece] + i);
            let lowest_at = at(low_piece, low_i).map_or_else(String::new, |(path, line)| format!(" (the lowest: {}, line {line})", path.display()));
            let message = format!(
                "this point's {} = {:e} lies {span:e} m from the room's lowest{lowest_at}, beyond float32's range of shifted coordinates; repair or remove the point",
                ["x", "y", "z"][axis],
                highest[axis].0
            );
            return Err(match at(piece, i) {
                Some((path, line)) => Error::at_line(path, line, message),
                None => Error::in_file(room_dir.join("Annotations"), message),
            });
        }
    }
    let mut xyz = vec![[0f32; 3]; total];
    let mut xy64 = vec![[0f64; 2]; total];
    let mut rgb = vec![[0u8; 3]; total];
    let mut label = vec![0u8; total];
    {
        let mut jobs = Vec::with_capacity(pieces.len());
        let (mut xyz_rest, mut xy_rest, mut rgb_rest, mut label_rest) = (&mut xyz[..], &mut xy64[..], &mut rgb[..], &mut label[..]);
        for &(points, class) in &pieces {
            let n = points.len();
            let (x, xr) = std::mem::take(&mut xyz_rest).split_at_mut(n);
            let (w, wr) = std::mem::take(&mut xy_rest).split_at_mut(n);
            let (c, cr) = std::mem::take(&mut rgb_rest).split_at_mut(n);
            let (l, lr) = std::mem::take(&mut label_rest).split_at_mut(n);
            (xyz_rest, xy_rest, rgb_rest, label_rest) = (xr, wr, cr, lr);
            jobs.push((points, class, x, w, c, l));
        }
        parallel::install(|| {
            jobs.into_par_iter().for_each(|(points, class, x, w, c, l)| {
                for (((p, xo), wo), co) in points.iter().zip(x.iter_mut()).zip(w.iter_mut()).zip(c.iter_mut()) {
                    // PointNet's shift, in float64; the float32 values are
                    // these rounded.
                    let shifted = [p.xyz[0] - offset[0], p.xyz[1] - offset[1], p.xyz[2] - offset[2]];
                    *xo = shifted.map(|v| v as f32);
                    *wo = [shifted[0], shifted[1]];
                    *co = p.rgb;
                }
                l.fill(class);
            })
        })?;
    }
    report.extend(per_file.into_iter().flat_map(|f| f.report));
    let room = Room { area, name, offset, xyz, rgb, label, report, xy64, sources };
    debug_assert!(room.label.iter().all(|&l| (l as usize) < CLASSES.len()));
    Ok(room)
}

fn parse_file(path: &Path, policy: BadLinePolicy, buffer: &mut Vec<u8>) -> Result<FileResult> {
    read_file(path, buffer)?;
    let bytes = buffer.as_slice();
    let ranges = chunk_ranges(bytes);
    let chunks: Vec<ChunkResult> = ranges
        .par_iter()
        .map(|&(start, end)| parse_chunk(&bytes[start..end], policy))
        .collect();
    let mut kept = Vec::with_capacity(chunks.len());
    let mut report = Vec::new();
    let mut base = 0u64;
    for chunk in chunks {
        for issue in chunk.issues {
            let line = base + issue.local_line;
            match issue.outcome {
                Repair::Repaired { detail, .. } => report.push(ReportEntry {
                    file: path.to_path_buf(),
                    line,
                    action: Action::Repaired,
                    text: issue.text,
                    detail,
                }),
                Repair::Failed { detail } => {
                    if policy == BadLinePolicy::Error {
                        return Err(Error::at_line(
                            path,
                            line,
                            format!(
                                "{detail}: {:?}; to drop such lines and list them in the report, pass on_bad_line=\"skip\" (CLI: --on-bad-line skip)",
                                issue.text
                            ),
                        ));
                    }
                    report.push(ReportEntry {
                        file: path.to_path_buf(),
                        line,
                        action: Action::Skipped,
                        text: issue.text,
                        detail,
                    });
                }
            }
        }
        kept.push(chunk.points);
        base += chunk.lines;
    }
    if kept.iter().all(Vec::is_empty) && report.iter().all(|r| r.action != Action::Skipped) {
        // A file without a single point is a truncated or broken copy.
        let message = "the file holds no points (empty file)".to_string();
        if policy == BadLinePolicy::Error {
            return Err(Error::in_file(path, message));
        }
        report.push(ReportEntry {
            file: path.to_path_buf(),
            line: 0,
            action: Action::Skipped,
            text: String::new(),
            detail: message,
        });
    }
    Ok(FileResult { chunks: kept, report })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh room folder `<tmp>/<tag>/Area_9/office_1` with these
    /// annotation files (name, contents); removed when dropped.
    struct TempRoom(PathBuf);

    impl TempRoom {
        fn new(tag: &str, files: &[(&str, &[u8])]) -> Self {
            let root = std::env::temp_dir().join(format!("cn3d-room-{}-{tag}", std::process::id()));
            let _ = std::fs::remove_dir_all(&root);
            let annotations = root.join("Area_9/office_1/Annotations");
            std::fs::create_dir_all(&annotations).unwrap();
            for (name, data) in files {
                std::fs::write(annotations.join(name), data).unwrap();
            }
            TempRoom(root)
        }

        fn dir(&self) -> PathBuf {
            self.0.join("Area_9/office_1")
        }

        fn annotation(&self, name: &str) -> PathBuf {
            self.dir().join("Annotations").join(name)
        }
    }

    impl Drop for TempRoom {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn format_error(error: Error) -> (PathBuf, Option<u64>, String) {
        match error {
            Error::Format { path, line, message } => (path, line, message),
            other => panic!("expected a format error, got {other:?}"),
        }
    }

    #[test]
    fn a_value_beyond_float32_is_a_bad_line_with_its_file_and_line() {
        let room = TempRoom::new("f32", &[("wall_1.txt", b"0 0 0 1 1 1\n1e39 1 2 3 4 5\n2 2 2 3 3 3\n")]);
        let (path, line, message) = format_error(load_room(&room.dir(), BadLinePolicy::Error).unwrap_err());
        assert_eq!((path, line), (room.annotation("wall_1.txt"), Some(2)));
        assert!(message.contains("float32") && message.contains("1e39"), "{message}");
        let skipped = load_room(&room.dir(), BadLinePolicy::Skip).unwrap();
        assert_eq!(skipped.len(), 2);
        assert!(skipped.xyz.iter().flatten().all(|v| v.is_finite()));
        let entry = &skipped.report[0];
        assert_eq!((entry.line, entry.action, entry.text.as_str()), (2, Action::Skipped, "1e39 1 2 3 4 5"));
        // Non-finite spellings are bad lines too.
        for bad in ["inf 1 2 3 4 5", "1 nan 2 3 4 5", "1 2 1e400 3 4 5", "-3.5e38 0 0 1 1 1"] {
            let room = TempRoom::new("nonfinite", &[("wall_1.txt", format!("0 0 0 1 1 1\n{bad}\n").as_bytes())]);
            let (_, line, _) = format_error(load_room(&room.dir(), BadLinePolicy::Error).unwrap_err());
            assert_eq!(line, Some(2), "{bad}");
        }
    }

    #[test]
    fn a_room_wider_than_float32_names_its_farthest_point() {
        // Each value within float32's range, their difference beyond it.
        let room = TempRoom::new("wide", &[("chair_1.txt", b"-3e38 0 0 1 1 1\n0 0 0 1 1 1\n"), ("wall_1.txt", b"1 1 1 1 1 1\n3e38 0 0 1 1 1\n")]);
        let (path, line, message) = format_error(load_room(&room.dir(), BadLinePolicy::Skip).unwrap_err());
        assert_eq!((path, line), (room.annotation("wall_1.txt"), Some(2)));
        assert!(message.contains("chair_1.txt, line 1"), "{message}");
    }

    #[test]
    fn an_absurd_extent_is_an_error_naming_the_file_and_line() {
        let room = TempRoom::new("absurd", &[("wall_1.txt", b"0 0 0 1 1 1\n0.5 0.5 0.5 1 1 1\n"), ("table_1.txt", b"\n1 1 1 1 1 1\n1e38 1 2 3 4 5\n")]);
        let loaded = load_room(&room.dir(), BadLinePolicy::Error).unwrap();
        assert_eq!(loaded.locate(3), Some((room.annotation("wall_1.txt"), 2)));
        assert_eq!(loaded.locate(4), None);
        assert_eq!(loaded.locate(1), Some((room.annotation("table_1.txt"), 3)));
        let options = BlockOptions { min_points: 1, ..Default::default() };
        let (path, line, message) = format_error(loaded.blocks(&options).unwrap_err());
        assert_eq!((path, line), (room.annotation("table_1.txt"), Some(3)));
        assert!(message.contains("along x") && message.contains("metres"), "{message}");
        // The raw arrays' split names the point by index instead.
        let error = crate::blocks::grid_blocks(&loaded.xyz, &loaded.rgb, &loaded.label, &options).unwrap_err();
        assert!(matches!(&error, Error::InvalidInput(m) if m.contains("index 1")), "{error}");
    }

    #[test]
    fn xy64_holds_pointnets_float64_shift_and_the_float32_values_round_it() {
        let room = TempRoom::new("xy64", &[("wall_1.txt", b"10.001 -3.337 0.5 1 2 3\n15.609 39.505 2.214 4 5 6\n12.1 1.2 1.0 7 8 9\n")]);
        let loaded = load_room(&room.dir(), BadLinePolicy::Error).unwrap();
        let raw = [[10.001, -3.337, 0.5], [15.609, 39.505, 2.214], [12.1, 1.2, 1.0]];
        assert_eq!(loaded.offset, [10.001, -3.337, 0.5]);
        for (k, p) in raw.iter().enumerate() {
            let shifted = [p[0] - 10.001, p[1] - -3.337];
            assert_eq!(loaded.xy64[k], shifted);
            assert_eq!(loaded.xyz[k][..2], [shifted[0] as f32, shifted[1] as f32]);
        }
        assert_eq!(loaded.sources, vec![SourceFile { path: room.annotation("wall_1.txt"), first: 0 }]);
    }

    #[cfg(unix)]
    #[test]
    fn every_entry_of_annotations_is_read_reported_or_refused() {
        use std::os::unix::fs::symlink;
        let good: &[u8] = b"0 0 0 1 1 1\n";
        // (entry, made by, refused under "error")
        type Case<'a> = (&'a str, Box<dyn Fn(&Path)>, bool);
        let cases: Vec<Case> = vec![
            ("wal_1.txt", Box::new(move |p: &Path| std::fs::write(p, good).unwrap()), true),
            ("wall_2.TXT", Box::new(move |p: &Path| std::fs::write(p, good).unwrap()), true),
            ("door_1.txt", Box::new(|p: &Path| symlink(p.with_file_name("missing.txt"), p).unwrap()), true),
            ("door_2.txt", Box::new(|p: &Path| symlink(p, p).unwrap()), true),
            ("door_3.txt", Box::new(|p: &Path| symlink("/dev/zero", p).unwrap()), true),
            ("door_4.txt", Box::new(|p: &Path| std::fs::create_dir(p).unwrap()), true),
            ("notes.md", Box::new(move |p: &Path| std::fs::write(p, good).unwrap()), false),
            ("._wall_1.txt", Box::new(move |p: &Path| std::fs::write(p, b"\x00\x05\x16\x07").unwrap()), false),
        ];
        for (name, make, refused) in &cases {
            let room = TempRoom::new("entries", &[("wall_1.txt", good), ("stairs_1.txt", b"1 1 1 2 2 2\n")]);
            make(&room.annotation(name));
            let result = load_room(&room.dir(), BadLinePolicy::Error);
            if *refused {
                let error = result.unwrap_err();
                // A fault of the whole file names no line (it said "line 0").
                let text = error.to_string();
                assert!(!text.contains(", line"), "{name}: {text}");
                let (path, line, message) = format_error(error);
                assert_eq!((path, line), (room.annotation(name), None), "{name}: {message}");
                assert!(message.contains("on_bad_line"), "{message}");
            } else {
                let loaded = result.unwrap();
                assert_eq!(loaded.len(), 2, "{name}");
                assert!(loaded.report.iter().any(|r| r.file == room.annotation(name) && r.detail.contains("not read")), "{name}");
            }
            let skipped = load_room(&room.dir(), BadLinePolicy::Skip).unwrap();
            // wall_1 and stairs_1 (clutter, accepted without a word) only.
            assert_eq!((skipped.len(), skipped.label.as_slice()), (2, &[CLUTTER, 2][..]), "{name}");
            let entry = skipped.report.iter().find(|r| r.file == room.annotation(name)).unwrap_or_else(|| panic!("{name} not reported"));
            assert_eq!((entry.line, entry.action), (0, Action::Skipped));
            assert!(!skipped.report.iter().any(|r| r.file.ends_with("stairs_1.txt")));
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_is_never_opened() {
        let room = TempRoom::new("fifo", &[("wall_1.txt", b"0 0 0 1 1 1\n")]);
        let fifo = room.annotation("chair_1.txt");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if !made.is_ok_and(|s| s.success()) {
            return; // no mkfifo here: nothing to test
        }
        // Opening it for reading would block this test for ever.
        let (path, _, message) = format_error(load_room(&room.dir(), BadLinePolicy::Error).unwrap_err());
        assert_eq!(path, fifo);
        assert!(message.contains("FIFO"), "{message}");
        let skipped = load_room(&room.dir(), BadLinePolicy::Skip).unwrap();
        assert!(skipped.report.iter().any(|r| r.file == fifo && r.detail.contains("FIFO")));
    }
}
