//! The binary files of prepared data: cached rooms (`.room`) and block
//! shards (`.blocks`).
//!
//! One small container format for both, so that numpy can memory-map every
//! array (`np.memmap(path, dtype, offset=..., shape=...)`) and a truncated or
//! foreign file is recognised:
//!
//! ```text
//! 0    magic "C3DBIN01"
//! 8    kind, 8 bytes NUL-padded ("room", "blocks")
//! 16   u32 number of arrays, u32 length of the metadata text
//! 24   u64 total file length (including the trailer)
//! 32   one 64-byte record per array: name [16] NUL-padded, dtype [8] numpy
//!      style ("<f4", "|u1", "<i8", "<f8"), u32 ndim, u32 0, u64 byte offset,
//!      [u64; 3] shape
//! ...  metadata: UTF-8 `key=value` lines
//! ...  the arrays, each at a 64-byte aligned offset, little-endian
//! end  trailer "C3DEND01"
//! ```
//!
//! Files are written under a temporary name in the same folder and renamed
//! into place, so a killed run never leaves a half file under the final name.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

const MAGIC: &[u8; 8] = b"C3DBIN01";
const TRAILER: &[u8; 8] = b"C3DEND01";
const RECORD: usize = 64;
const ALIGN: usize = 64;

/// An array to write: name, numpy dtype string, shape, raw little-endian bytes.
pub struct ArrayOut<'a> {
    pub name: &'a str,
    pub dtype: &'a str,
    pub shape: Vec<usize>,
    pub bytes: Vec<u8>,
}

/// One array of a file read back: where it lies and what it is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArrayInfo {
    pub name: String,
    pub dtype: String,
    pub shape: Vec<usize>,
    pub offset: usize,
}

impl ArrayInfo {
    pub fn len_bytes(&self) -> usize {
        let item = match self.dtype.as_str() {
            "<f8" | "<i8" => 8,
            "<f4" => 4,
            _ => 1,
        };
        self.shape.iter().product::<usize>() * item
    }
}

/// The header of a container file.
#[derive(Debug, Clone)]
pub struct Header {
    pub kind: String,
    pub arrays: Vec<ArrayInfo>,
    /// `key=value` lines, in order (a key such as `report` may repeat).
    pub meta: Vec<(String, String)>,
    pub total_len: usize,
}

impl Header {
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.meta.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    pub fn array(&self, name: &str) -> Option<&ArrayInfo> {
        self.arrays.iter().find(|a| a.name == name)
    }
}

fn aligned(n: usize) -> usize {
    n.div_ceil(ALIGN) * ALIGN
}

fn padded<const N: usize>(text: &str) -> [u8; N] {
    let mut out = [0u8; N];
    let bytes = text.as_bytes();
    out[..bytes.len().min(N)].copy_from_slice(&bytes[..bytes.len().min(N)]);
    out
}

/// The temporary name a file is written under before the rename:
/// `.<name>.tmp-<pid>` in the same folder (so the rename stays on one disk).
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Removes temporary files left by killed runs for `path` (any process id).
pub fn remove_stale_temporaries(path: &Path) -> Result<()> {
    let (Some(dir), Some(name)) = (path.parent(), path.file_name()) else { return Ok(()) };
    let prefix = format!(".{}.tmp-", name.to_string_lossy());
    let Ok(entries) = fs::read_dir(dir) else { return Ok(()) };
    for entry in entries.flatten() {
        if entry.file_name().to_string_lossy().starts_with(&prefix) {
            fs::remove_file(entry.path()).map_err(|e| Error::io(entry.path(), e))?;
        }
    }
    Ok(())
}

/// Writes `write` to a temporary file beside `path`, syncs it and renames it
/// to `path`: readers see the old file or the whole new one, never a part.
pub fn write_atomically(path: &Path, write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    if let Some(dir) = path.parent() {
        fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let temporary = temporary_path(path);
    let result = (|| {
        let file = fs::File::create(&temporary)?;
        let mut out = BufWriter::with_capacity(1 << 20, file);
        write(&mut out)?;
        let file = out.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        fs::rename(&temporary, path)
    })();
    result.map_err(|e| {
        let _ = fs::remove_file(&temporary);
        Error::io(path, e)
    })
}

/// Writes a container file atomically.
pub fn write_file(path: &Path, kind: &str, meta: &[(String, String)], arrays: &[ArrayOut<'_>]) -> Result<()> {
    for array in arrays {
        if array.shape.len() > 3 || array.name.len() > 16 {
            return Err(Error::invalid(format!("array {} cannot be stored (name or rank too large)", array.name)));
        }
    }
    let mut meta_text = String::new();
    for (key, value) in meta {
        debug_assert!(!key.contains('=') && !value.contains('\n'));
        meta_text.push_str(key);
        meta_text.push('=');
        meta_text.push_str(value);
        meta_text.push('\n');
    }
    let mut offset = aligned(32 + RECORD * arrays.len() + meta_text.len());
    let mut offsets = Vec::with_capacity(arrays.len());
    for array in arrays {
        offsets.push(offset);
        offset = aligned(offset + array.bytes.len());
    }
    let total_len = offset + TRAILER.len();
    write_atomically(path, |out| {
        out.write_all(MAGIC)?;
        out.write_all(&padded::<8>(kind))?;
        out.write_all(&(arrays.len() as u32).to_le_bytes())?;
        out.write_all(&(meta_text.len() as u32).to_le_bytes())?;
        out.write_all(&(total_len as u64).to_le_bytes())?;
        for (array, &at) in arrays.iter().zip(&offsets) {
            out.write_all(&padded::<16>(array.name))?;
            out.write_all(&padded::<8>(array.dtype))?;
            out.write_all(&(array.shape.len() as u32).to_le_bytes())?;
            out.write_all(&0u32.to_le_bytes())?;
            out.write_all(&(at as u64).to_le_bytes())?;
            for k in 0..3 {
                out.write_all(&(*array.shape.get(k).unwrap_or(&0) as u64).to_le_bytes())?;
            }
        }
        out.write_all(meta_text.as_bytes())?;
        let mut written = 32 + RECORD * arrays.len() + meta_text.len();
        for (array, &at) in arrays.iter().zip(&offsets) {
            out.write_all(&vec![0u8; at - written])?;
            out.write_all(&array.bytes)?;
            written = at + array.bytes.len();
        }
        out.write_all(&vec![0u8; aligned(written) - written])?;
        out.write_all(TRAILER)
    })
}

/// A prepared file that cannot be read: what is wrong and what to do.
pub(crate) fn damaged(path: &Path, why: &str) -> Error {
    Error::Format { path: path.to_path_buf(), line: 0, message: format!("damaged or foreign file: {why}; delete it and make it again (collect makes .room files, split .blocks files)") }
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes"))
}

fn u64_at(bytes: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"))
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).trim_end_matches('\0').to_string()
}

/// Reads and checks a header: magic, kind, the recorded length against the
/// file's, the trailer, and that every array lies inside the file.
pub fn read_header(path: &Path, kind: &str) -> Result<Header> {
    use std::io::{Read, Seek, SeekFrom};
    let mut file = fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let length = file.metadata().map_err(|e| Error::io(path, e))?.len() as usize;
    let mut fixed = [0u8; 32];
    file.read_exact(&mut fixed).map_err(|_| damaged(path, "shorter than its header"))?;
    if &fixed[..8] != MAGIC {
        return Err(damaged(path, "not a contextnet3d file (bad magic)"));
    }
    let found = text(&fixed[8..16]);
    if found != kind {
        return Err(damaged(path, &format!("holds {found:?}, expected {kind:?}")));
    }
    let (count, meta_len) = (u32_at(&fixed, 16) as usize, u32_at(&fixed, 20) as usize);
    let total_len = u64_at(&fixed, 24) as usize;
    if total_len != length {
        return Err(damaged(path, &format!("{length} bytes, its header says {total_len} (truncated?)")));
    }
    if 32 + count * RECORD + meta_len > length {
        return Err(damaged(path, "header runs past the end"));
    }
    let mut rest = vec![0u8; count * RECORD + meta_len];
    file.read_exact(&mut rest).map_err(|e| Error::io(path, e))?;
    let mut trailer = [0u8; 8];
    file.seek(SeekFrom::Start((length - 8) as u64)).map_err(|e| Error::io(path, e))?;
    file.read_exact(&mut trailer).map_err(|e| Error::io(path, e))?;
    if &trailer != TRAILER {
        return Err(damaged(path, "no trailer (cut short?)"));
    }
    let mut arrays = Vec::with_capacity(count);
    for k in 0..count {
        let r = &rest[k * RECORD..(k + 1) * RECORD];
        let ndim = (u32_at(r, 24) as usize).min(3);
        let info = ArrayInfo {
            name: text(&r[..16]),
            dtype: text(&r[16..24]),
            offset: u64_at(r, 32) as usize,
            shape: (0..ndim).map(|d| u64_at(r, 40 + 8 * d) as usize).collect(),
        };
        if info.offset + info.len_bytes() > length - 8 {
            return Err(damaged(path, &format!("array {} runs past the end", info.name)));
        }
        arrays.push(info);
    }
    let meta_text = String::from_utf8_lossy(&rest[count * RECORD..]);
    let meta = meta_text
        .lines()
        .filter_map(|l| l.split_once('=').map(|(k, v)| (k.to_string(), v.to_string())))
        .collect();
    Ok(Header { kind: found, arrays, meta, total_len })
}

/// The bytes of one array of a checked file.
pub fn read_array(path: &Path, info: &ArrayInfo) -> Result<Vec<u8>> {
    use std::io::{Read, Seek, SeekFrom};
    let mut file = fs::File::open(path).map_err(|e| Error::io(path, e))?;
    file.seek(SeekFrom::Start(info.offset as u64)).map_err(|e| Error::io(path, e))?;
    let mut bytes = vec![0u8; info.len_bytes()];
    file.read_exact(&mut bytes).map_err(|e| Error::io(path, e))?;
    Ok(bytes)
}

pub fn f32_bytes(values: impl IntoIterator<Item = f32>) -> Vec<u8> {
    values.into_iter().flat_map(f32::to_le_bytes).collect()
}

pub fn f64_bytes(values: impl IntoIterator<Item = f64>) -> Vec<u8> {
    values.into_iter().flat_map(f64::to_le_bytes).collect()
}

pub fn i64_bytes(values: impl IntoIterator<Item = i64>) -> Vec<u8> {
    values.into_iter().flat_map(i64::to_le_bytes).collect()
}

pub fn f32_values(bytes: &[u8]) -> Vec<f32> {
    bytes.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().expect("4"))).collect()
}

pub fn f64_values(bytes: &[u8]) -> Vec<f64> {
    bytes.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().expect("8"))).collect()
}

pub fn i64_values(bytes: &[u8]) -> Vec<i64> {
    bytes.chunks_exact(8).map(|b| i64::from_le_bytes(b.try_into().expect("8"))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_round_trips_and_a_cut_or_foreign_file_is_refused() {
        let dir = std::env::temp_dir().join(format!("c3d-store-{}", std::process::id()));
        let path = dir.join("a.blocks");
        let arrays = [
            ArrayOut { name: "counts", dtype: "<i8", shape: vec![3], bytes: i64_bytes([1, 2, 3]) },
            ArrayOut { name: "xyz", dtype: "<f4", shape: vec![2, 3], bytes: f32_bytes([0.5; 6]) },
        ];
        write_file(&path, "blocks", &[("area".into(), "Area_1".into())], &arrays).unwrap();
        let header = read_header(&path, "blocks").unwrap();
        assert_eq!(header.meta("area"), Some("Area_1"));
        let xyz = header.array("xyz").unwrap();
        assert_eq!((xyz.shape.clone(), xyz.offset % 64), (vec![2, 3], 0));
        assert_eq!(f32_values(&read_array(&path, xyz).unwrap()), vec![0.5; 6]);
        assert!(read_header(&path, "room").is_err());
        let bytes = fs::read(&path).unwrap();
        fs::write(&path, &bytes[..bytes.len() - 5]).unwrap();
        assert!(read_header(&path, "blocks").is_err());
        assert!(!temporary_path(&path).exists());
        fs::remove_dir_all(dir).unwrap();
    }
}
