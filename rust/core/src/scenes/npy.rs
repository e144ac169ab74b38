//! `.npy` scenes: one float32 or float64 array of shape (N, 3) (x y z),
//! (N, 6) (x y z r g b) or (N, 7) (x y z r g b label).
//!
//! The header is a Python dict literal of three keys (`descr`,
//! `fortran_order`, `shape`) that numpy writes in one fixed form; it is read
//! here directly (the npy crates parse it with a general Python-literal
//! grammar, a parser generator's worth of dependencies for three keys).
//! Colours are 0-255, or 0-1 when no colour value exceeds 1 (then scaled by
//! 255 and rounded); labels whole numbers 0-255.

use std::path::Path;

use super::{byte_error, checked_label, point_error, SceneChunk};
use crate::error::{Error, Result};
use crate::memory;

const MAGIC: &[u8] = b"\x93NUMPY";

/// What the header says.
#[derive(Debug, Clone, PartialEq)]
struct Header {
    /// 4 or 8 (float32 or float64).
    width: usize,
    little_endian: bool,
    fortran_order: bool,
    rows: usize,
    columns: usize,
    /// Where the data starts.
    data_start: usize,
}

fn header(path: &Path, bytes: &[u8]) -> Result<Header> {
    let fault = |offset: usize, what: &str| byte_error(path, offset as u64, what);
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(fault(0, "not a .npy file (it must start with \\x93NUMPY; write it with numpy.save)"));
    }
    let (length, start) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10usize),
        2 | 3 if bytes.len() >= 12 => (u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes")) as usize, 12),
        version => return Err(fault(6, &format!("npy format version {version} is not one numpy writes (1, 2 or 3)"))),
    };
    let end = start.checked_add(length).filter(|&end| end <= bytes.len()).ok_or_else(|| {
        fault(bytes.len(), &format!("the file ends inside its header ({length} header bytes announced from byte {start})"))
    })?;
    let text = std::str::from_utf8(&bytes[start..end]).map_err(|_| fault(start, "the header is not text"))?;
    let value_of = |key: &str| -> Result<&str> {
        let quoted = format!("'{key}':");
        let at = text.find(&quoted).ok_or_else(|| fault(start, &format!("the header {text:?} has no {key:?}")))?;
        Ok(text[at + quoted.len()..].trim_start())
    };
    let descr = value_of("descr")?;
    let descr = descr.strip_prefix('\'').and_then(|d| d.split('\'').next()).unwrap_or_default();
    let (little_endian, width) = match descr {
        "<f4" | "=f4" => (cfg!(target_endian = "little") || descr.starts_with('<'), 4),
        "<f8" | "=f8" => (cfg!(target_endian = "little") || descr.starts_with('<'), 8),
        ">f4" => (false, 4),
        ">f8" => (false, 8),
        other => {
            return Err(fault(start, &format!("dtype {other:?} is not float32 or float64; save the points as float32 or float64")))
        }
    };
    let fortran_order = value_of("fortran_order")?.starts_with("True");
    let shape = value_of("shape")?;
    let inside = shape.strip_prefix('(').and_then(|s| s.split(')').next()).unwrap_or_default();
    let dims: Vec<usize> = inside
        .split(',')
        .map(str::trim)
        .filter(|d| !d.is_empty())
        .map(|d| d.parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| fault(start, &format!("the shape ({inside}) is not a tuple of whole numbers")))?;
    let [rows, columns] = dims[..] else {
        return Err(fault(start, &format!("the array has shape ({inside}); a scene is (N, 3), (N, 6) or (N, 7)")));
    };
    if ![3, 6, 7].contains(&columns) {
        return Err(fault(
            start,
            &format!("the array has shape ({rows}, {columns}); a scene is (N, 3) x y z, (N, 6) x y z r g b or (N, 7) x y z r g b label"),
        ));
    }
    Ok(Header { width, little_endian, fortran_order, rows, columns, data_start: end })
}

/// The points (rows) the header announces, from the file's first bytes.
pub fn point_count(path: &Path) -> Result<u64> {
    // Version 1 headers are at most 65535 bytes after the 10-byte preamble;
    // longer (version 2-3) ones are for arrays with thousands of fields.
    let head = super::read_head(path, 10 + 65_535)?;
    Ok(header(path, &head)?.rows as u64)
}

/// Reads the whole array as points in file order.
pub fn read_points(path: &Path) -> Result<SceneChunk> {
    let size = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
    memory::check_request::<u8>(usize::try_from(size).unwrap_or(usize::MAX), || format!("reading {}", path.display()))?;
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let header = header(path, &bytes)?;
    let Header { width, little_endian, fortran_order, rows, columns, data_start } = header;
    let needed = (rows as u128) * (columns as u128) * (width as u128);
    let present = (bytes.len() - data_start) as u128;
    if present < needed {
        return Err(byte_error(
            path,
            bytes.len() as u64,
            format!("the file ends early: shape ({rows}, {columns}) needs {needed} bytes of data from byte {data_start}, it has {present}"),
        ));
    }
    let data = &bytes[data_start..];
    let value = |row: usize, column: usize| -> f64 {
        let flat = if fortran_order { column * rows + row } else { row * columns + column };
        let at = flat * width;
        let raw = &data[at..at + width];
        match (width, little_endian) {
            (4, true) => f64::from(f32::from_le_bytes(raw.try_into().expect("4 bytes"))),
            (4, false) => f64::from(f32::from_be_bytes(raw.try_into().expect("4 bytes"))),
            (_, true) => f64::from_le_bytes(raw.try_into().expect("8 bytes")),
            (_, false) => f64::from_be_bytes(raw.try_into().expect("8 bytes")),
        }
    };
    let what = |part: &str| format!("the {part} of {} ({rows} points)", path.display());
    let mut xyz = memory::try_with_capacity::<[f64; 3]>(rows, || what("points"))?;
    xyz.extend((0..rows).map(|r| [value(r, 0), value(r, 1), value(r, 2)]));
    let rgb = if columns >= 6 {
        let unit = (0..rows).all(|r| (3..6).all(|c| value(r, c) <= 1.0));
        let scale = if unit { 255.0 } else { 1.0 };
        let mut rgb = memory::try_with_capacity::<[u8; 3]>(rows, || what("colours"))?;
        for r in 0..rows {
            let mut colour = [0u8; 3];
            for (k, channel) in colour.iter_mut().enumerate() {
                let scaled = (value(r, 3 + k) * scale).round();
                if !(0.0..=255.0).contains(&scaled) {
                    return Err(point_error(
                        path,
                        r,
                        format!("has colour value {} in column {}; colours are 0-255 (or all 0-1)", value(r, 3 + k), 3 + k),
                    ));
                }
                *channel = scaled as u8;
            }
            rgb.push(colour);
        }
        Some(rgb)
    } else {
        None
    };
    let labels = if columns == 7 {
        let mut labels = memory::try_with_capacity::<u8>(rows, || what("labels"))?;
        for r in 0..rows {
            labels.push(checked_label(path, r, value(r, 6))?);
        }
        Some(labels)
    } else {
        None
    };
    Ok(SceneChunk { xyz, rgb, labels })
}
