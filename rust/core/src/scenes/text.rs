//! Plain text scenes (`.txt`, `.xyz`): one point a line, `x y z`,
//! `x y z r g b` or `x y z r g b label`, fields separated by spaces, tabs or
//! commas; every line has as many fields as the first. Blank lines and lines
//! starting with `#` or `//` (CloudCompare's header) are skipped. Numbers go
//! through the S3DIS reader's parser (correctly rounded float64); colours
//! are integers 0-255 (also written `106.000`), labels whole numbers 0-255.

use std::path::Path;

use super::{checked_label, SceneChunk};
use crate::error::{Error, Result};
use crate::memory;
use crate::s3dis::parse;

/// Bytes sampled from the start of a text file to estimate its point count.
const SAMPLE_BYTES: u64 = 64 << 10;

/// About how many points a text file holds: its size over the mean length of
/// the point lines of its first 64 KiB (exact for a file that short). Lines
/// of one file are of much the same length, so this is within a few percent.
pub fn estimated_point_count(path: &Path) -> Result<u64> {
    let size = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
    let head = super::read_head(path, SAMPLE_BYTES)?;
    // Only whole lines: the sample's last line may be cut.
    let whole = if (head.len() as u64) < size { memchr::memrchr(b'\n', &head).map_or(0, |k| k + 1) } else { head.len() };
    let sample = &head[..whole];
    let points = sample
        .split(|&b| b == b'\n')
        .filter(|line| {
            let trimmed = line.trim_ascii();
            !parse::is_empty_line(line) && !trimmed.starts_with(b"#") && !trimmed.starts_with(b"//")
        })
        .count() as u64;
    if whole as u64 == size || points == 0 {
        return Ok(points);
    }
    Ok((size as f64 * points as f64 / whole as f64).round() as u64)
}

/// Reads every point of a text file.
pub fn read_points(path: &Path) -> Result<SceneChunk> {
    let size = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
    memory::check_request::<u8>(usize::try_from(size).unwrap_or(usize::MAX), || format!("reading {}", path.display()))?;
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let fault = |line: usize, message: String| Error::Format { path: path.to_path_buf(), line: Some(line as u64 + 1).filter(|&l| l != 0), message };
    let mut columns = None;
    let mut chunk = SceneChunk::default();
    let mut tokens: Vec<&[u8]> = Vec::with_capacity(8);
    for (number, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let trimmed = line.trim_ascii();
        if parse::is_empty_line(line) || trimmed.starts_with(b"#") || trimmed.starts_with(b"//") {
            continue;
        }
        tokens.clear();
        tokens.extend(trimmed.split(|&b| b == b' ' || b == b'\t' || b == b',' || b == b'\r').filter(|t| !t.is_empty()));
        let expected = *columns.get_or_insert(tokens.len());
        if ![3, 6, 7].contains(&expected) {
            return Err(fault(number, format!("{expected} fields; a text scene has x y z, x y z r g b or x y z r g b label on each line")));
        }
        if tokens.len() != expected {
            return Err(fault(number, format!("{} fields, but the first point's line has {expected}", tokens.len())));
        }
        let mut xyz = [0.0; 3];
        for (axis, value) in xyz.iter_mut().enumerate() {
            *value = parse::parse_number(tokens[axis])
                .ok_or_else(|| fault(number, format!("field {} ({:?}) is not a finite number", axis + 1, String::from_utf8_lossy(tokens[axis]))))?;
        }
        chunk.xyz.push(xyz);
        if expected >= 6 {
            let mut colour = [0u8; 3];
            for (k, channel) in colour.iter_mut().enumerate() {
                *channel = parse::parse_channel(tokens[3 + k]).ok_or_else(|| {
                    fault(number, format!("field {} ({:?}) is not a colour value (an integer 0-255)", 4 + k, String::from_utf8_lossy(tokens[3 + k])))
                })?;
            }
            chunk.rgb.get_or_insert_with(Vec::new).push(colour);
        }
        if expected == 7 {
            let value = parse::parse_number(tokens[6]).ok_or_else(|| fault(number, format!("field 7 ({:?}) is not a number", String::from_utf8_lossy(tokens[6]))))?;
            let label = checked_label(path, chunk.xyz.len() - 1, value).map_err(|e| match e {
                Error::Format { message, .. } => fault(number, message),
                other => other,
            })?;
            chunk.labels.get_or_insert_with(Vec::new).push(label);
        }
    }
    Ok(chunk)
}
