//! Reading one raw S3DIS room: `Area_N/<room>/Annotations/<class>_<k>.txt`.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use rayon::prelude::*;

use super::parse::{self, Point, Repair};
use super::{class_label, CLASSES};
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
}

impl Room {
    pub fn len(&self) -> usize {
        self.xyz.len()
    }

    pub fn is_empty(&self) -> bool {
        self.xyz.is_empty()
    }
}

/// Chunks of a file are parsed in parallel; this size keeps the pool busy
/// while the per-chunk bookkeeping stays negligible.
const CHUNK_BYTES: usize = 1 << 20;

/// The annotation files of a room folder, in file-name order, with labels.
pub fn annotation_files(room_dir: &Path) -> Result<Vec<(PathBuf, u8)>> {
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
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(&annotations, e))?;
        let path = entry.path();
        let name = entry.file_name();
        let name = name.to_string_lossy();
        // Skip hidden files (macOS `._ceiling_1.txt` copies) and non-text files.
        if name.starts_with('.') || !name.ends_with(".txt") || !path.is_file() {
            continue;
        }
        let class = name.trim_end_matches(".txt").split('_').next().unwrap_or_default();
        files.push((path, class_label(class)));
    }
    files.sort_by(|a, b| a.0.file_name().cmp(&b.0.file_name()));
    if files.is_empty() {
        return Err(Error::Format {
            path: annotations,
            line: 0,
            message: "no annotation files (<class>_<k>.txt) in this folder".into(),
        });
    }
    Ok(files)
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
struct Issue {
    local_line: u64,
    text: String,
    outcome: Repair,
}

struct ChunkResult {
    points: Vec<Point>,
    /// Lines in the chunk (its `\n` count, plus a final unterminated line).
    lines: u64,
    /// Under [`BadLinePolicy::Error`] parsing stops at the first failed line,
    /// which is then the last issue.
    issues: Vec<Issue>,
}

fn parse_chunk(bytes: &[u8], policy: BadLinePolicy) -> ChunkResult {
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
    file.read_to_end(buffer).map_err(|e| Error::io(path, e))?;
    Ok(())
}

/// Reads a room folder: every `Annotations/*.txt` in file-name order, chunks
/// of all files parsed in parallel, shifted to the minimum corner.
pub fn load_room(room_dir: &Path, policy: BadLinePolicy) -> Result<Room> {
    let files = annotation_files(room_dir)?;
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
        return Err(Error::Format {
            path: room_dir.join("Annotations"),
            line: 0,
            message: "the room holds no points".into(),
        });
    }
    // Every chunk's slice of the final arrays, so they fill in parallel.
    let pieces: Vec<(&[Point], u8)> = per_file
        .iter()
        .zip(&files)
        .flat_map(|(file, (_, label))| file.chunks.iter().map(move |c| (c.as_slice(), *label)))
        .collect();
    let offset = parallel::install(|| {
        pieces
            .par_iter()
            .map(|(points, _)| {
                points.iter().fold([f64::INFINITY; 3], |m, p| {
                    [m[0].min(p.xyz[0]), m[1].min(p.xyz[1]), m[2].min(p.xyz[2])]
                })
            })
            .reduce(|| [f64::INFINITY; 3], |a, b| [a[0].min(b[0]), a[1].min(b[1]), a[2].min(b[2])])
    })?;
    let mut xyz = vec![[0f32; 3]; total];
    let mut rgb = vec![[0u8; 3]; total];
    let mut label = vec![0u8; total];
    {
        let mut jobs = Vec::with_capacity(pieces.len());
        let (mut xyz_rest, mut rgb_rest, mut label_rest) = (&mut xyz[..], &mut rgb[..], &mut label[..]);
        for &(points, class) in &pieces {
            let n = points.len();
            let (x, xr) = std::mem::take(&mut xyz_rest).split_at_mut(n);
            let (c, cr) = std::mem::take(&mut rgb_rest).split_at_mut(n);
            let (l, lr) = std::mem::take(&mut label_rest).split_at_mut(n);
            (xyz_rest, rgb_rest, label_rest) = (xr, cr, lr);
            jobs.push((points, class, x, c, l));
        }
        parallel::install(|| {
            jobs.into_par_iter().for_each(|(points, class, x, c, l)| {
                for ((p, xo), co) in points.iter().zip(x.iter_mut()).zip(c.iter_mut()) {
                    *xo = [
                        (p.xyz[0] - offset[0]) as f32,
                        (p.xyz[1] - offset[1]) as f32,
                        (p.xyz[2] - offset[2]) as f32,
                    ];
                    *co = p.rgb;
                }
                l.fill(class);
            })
        })?;
    }
    let report = per_file.into_iter().flat_map(|f| f.report).collect();
    let room = Room { area, name, offset, xyz, rgb, label, report };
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
                        return Err(Error::Format {
                            path: path.to_path_buf(),
                            line,
                            message: format!(
                                "{detail}: {:?}; to drop such lines and list them in the report, pass on_bad_line=\"skip\" (CLI: --on-bad-line skip)",
                                issue.text
                            ),
                        });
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
            return Err(Error::Format { path: path.to_path_buf(), line: 0, message });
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
