//! The binary files of prepared data: cached rooms (`.room`) and block
//! shards (`.blocks`), both [safetensors](https://github.com/huggingface/safetensors).
//!
//! safetensors is a well-kept format that Rust and numpy both read and that
//! keeps every array whole and contiguous, so numpy memory-maps each one
//! (`np.memmap(path, dtype, offset=..., shape=...)`), and its library checks a
//! header against the file before anything trusts it (offsets contiguous,
//! sizes equal to dtype × shape with overflow checked, the data ending where
//! the file ends). The header is read here without the data
//! ([`read_header`]), so opening a shard costs one small read.
//!
//! ```text
//! 0      u64 n, the length of the JSON header
//! 8      JSON: {"__metadata__": {"contextnet3d": TEXT}, NAME: {"dtype", "shape", "data_offsets"}, ...}
//! 8 + n  the arrays, little-endian, one after the other
//! ```
//!
//! TEXT is our metadata as `key=value` lines, in order (a key such as
//! `report` may repeat): `format`, `kind` (`room` or `blocks`), what the file
//! was made from, one `checksum.NAME=xxh3 DTYPE SHAPE HEX` line per array
//! (xxh3-64 of its bytes) and, last, `meta_xxh3`, the checksum of the lines
//! before it. One text under one key, because the library keeps metadata in
//! a hash map, whose order would differ from run to run: with one key, the
//! same room gives the same bytes.
//!
//! Files are written under a temporary name in the same folder, synced and
//! renamed into place, so a killed run never leaves a half file under the
//! final name.

use std::collections::HashMap;
use std::fs;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use safetensors::tensor::{Metadata, TensorView};
use safetensors::Dtype;
use xxhash_rust::xxh3::{xxh3_64, Xxh3};

use crate::error::{Error, Result};

/// The value of the `format` line: bumped when the layout of the metadata changes.
pub const FORMAT: &str = "contextnet3d-prepared-1";
/// The one key of the safetensors `__metadata__` map.
const META_KEY: &str = "contextnet3d";
/// The checksum line of each array: `checksum.<name>`.
const CHECKSUM_PREFIX: &str = "checksum.";
const META_CHECKSUM: &str = "meta_xxh3";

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
    /// numpy's dtype string: `<f4`, `|u1`, `<i8` or `<f8`.
    pub dtype: String,
    pub shape: Vec<usize>,
    /// Byte offset of the first element in the file.
    pub offset: usize,
    /// Length in bytes (dtype size × elements; checked against the file).
    pub len: usize,
    /// The xxh3-64 of the bytes recorded at writing.
    pub checksum: u64,
}

impl ArrayInfo {
    pub fn len_bytes(&self) -> usize {
        self.len
    }
}

/// The header of a prepared file, checked against the file's length.
#[derive(Debug, Clone)]
pub struct Header {
    pub kind: String,
    pub arrays: Vec<ArrayInfo>,
    /// `key=value` lines, in order (a key such as `report` may repeat),
    /// without the format, kind and checksum lines.
    pub meta: Vec<(String, String)>,
    pub total_len: usize,
}

impl Header {
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.meta.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// Every value of a key that may repeat, in order.
    pub fn meta_all<'a>(&'a self, key: &'a str) -> impl Iterator<Item = &'a str> + 'a {
        self.meta.iter().filter(move |(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    pub fn array(&self, name: &str) -> Option<&ArrayInfo> {
        self.arrays.iter().find(|a| a.name == name)
    }
}

fn safetensors_dtype(numpy: &str) -> Option<Dtype> {
    Some(match numpy {
        "<f4" => Dtype::F32,
        "<f8" => Dtype::F64,
        "<i8" => Dtype::I64,
        "|u1" => Dtype::U8,
        _ => return None,
    })
}

fn numpy_dtype(dtype: Dtype) -> Option<&'static str> {
    Some(match dtype {
        Dtype::F32 => "<f4",
        Dtype::F64 => "<f8",
        Dtype::I64 => "<i8",
        Dtype::U8 => "|u1",
        _ => return None,
    })
}

fn shape_text(shape: &[usize]) -> String {
    shape.iter().map(usize::to_string).collect::<Vec<_>>().join("x")
}

/// The temporary name a file is written under before the rename:
/// `.<name>.tmp-<pid>` in the same folder (so the rename stays on one disk).
/// The Python side (`contextnet3d.io.write_atomically`) uses the same names.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Whether process `pid` is running. Where that cannot be told (no
/// `/proc`), it is taken as gone: the output folder's lock
/// ([`super::output_lock`]) already keeps a live run's folder from others.
fn process_alive(pid: u32) -> bool {
    pid == std::process::id() || (Path::new("/proc/self").exists() && Path::new("/proc").join(pid.to_string()).exists())
}

/// Removes the temporary files that runs which are no longer alive left for
/// `path`. A temporary of a live process is never touched (ours included:
/// one file is written at a time per path, so ours is never stale here).
pub fn remove_stale_temporaries(path: &Path) -> Result<()> {
    let (Some(dir), Some(name)) = (path.parent(), path.file_name()) else { return Ok(()) };
    let prefix = format!(".{}.tmp-", name.to_string_lossy());
    let Ok(entries) = fs::read_dir(dir) else { return Ok(()) };
    for entry in entries.flatten() {
        let file_name = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = file_name.strip_prefix(&prefix) else { continue };
        let alive = pid.parse::<u32>().is_ok_and(|pid| pid != std::process::id() && process_alive(pid));
        if !alive {
            match fs::remove_file(entry.path()) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(Error::io(entry.path(), e)),
            }
        }
    }
    Ok(())
}

/// Writes the temporary file beside `path` with `write` (given its path),
/// syncs it and renames it to `path`: readers see the old file or the whole
/// new one, never a part. The temporary is removed if anything fails.
pub fn write_via_temporary(path: &Path, write: impl FnOnce(&Path) -> std::io::Result<()>) -> Result<()> {
    if let Some(dir) = path.parent() {
        fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let temporary = temporary_path(path);
    let result = (|| {
        write(&temporary)?;
        fs::File::open(&temporary)?.sync_all()?;
        fs::rename(&temporary, path)
    })();
    result.map_err(|e| {
        let _ = fs::remove_file(&temporary);
        Error::io(path, e)
    })
}

/// Writes `write` to a temporary file beside `path`, syncs it and renames it
/// to `path`: readers see the old file or the whole new one, never a part.
pub fn write_atomically(path: &Path, write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    write_via_temporary(path, |temporary| {
        let mut out = BufWriter::with_capacity(1 << 20, fs::File::create(temporary)?);
        write(&mut out)?;
        out.flush()
    })
}

/// Free bytes on the disk that holds `path` (or its nearest existing folder;
/// for a relative path none of whose parts exist yet, the current folder).
pub fn available_space(path: &Path) -> Result<u64> {
    let mut at = path;
    while !at.exists() {
        match at.parent() {
            Some(parent) if !parent.as_os_str().is_empty() => at = parent,
            // `out` (a new folder here) has the parent "": the current folder.
            Some(_) => at = Path::new("."),
            None => break,
        }
    }
    fs4::available_space(at).map_err(|e| Error::io(at, e))
}

/// Refuses to start writing `bytes` into `path` when the disk has not that
/// much free: the user learns it before, not from a failed rename after.
pub fn check_free_space(path: &Path, bytes: u64) -> Result<()> {
    let free = available_space(path)?;
    if bytes > free {
        return Err(Error::io(
            path,
            std::io::Error::new(
                std::io::ErrorKind::StorageFull,
                format!("needs {} of disk, {} free; free some space and rerun (finished rooms are kept)", human_bytes(bytes), human_bytes(free)),
            ),
        ));
    }
    Ok(())
}

/// A size for people: `1.5 GB`.
pub fn human_bytes(bytes: u64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1000.0 && unit + 1 < units.len() {
        value /= 1000.0;
        unit += 1;
    }
    if unit == 0 { format!("{bytes} B") } else { format!("{value:.1} {}", units[unit]) }
}

/// Writes a prepared file atomically: `kind`, the `meta` lines (keys without
/// `=`, values without line breaks) and the arrays, each with its checksum.
pub fn write_file(path: &Path, kind: &str, meta: &[(String, String)], arrays: &[ArrayOut<'_>]) -> Result<()> {
    let mut text = format!("format={FORMAT}\nkind={kind}\n");
    for (key, value) in meta {
        if key.contains(['=', '\n']) || value.contains(['\n', '\r']) {
            return Err(Error::invalid(format!("metadata {key:?} cannot be stored (a line break or '=' in it)")));
        }
        text.push_str(&format!("{key}={value}\n"));
    }
    let mut views = Vec::with_capacity(arrays.len());
    for array in arrays {
        let dtype = safetensors_dtype(array.dtype)
            .ok_or_else(|| Error::invalid(format!("array {} has dtype {} that prepared files do not store", array.name, array.dtype)))?;
        text.push_str(&format!(
            "{CHECKSUM_PREFIX}{}=xxh3 {} {} {:016x}\n",
            array.name,
            array.dtype,
            shape_text(&array.shape),
            xxh3_64(&array.bytes)
        ));
        let view = TensorView::new(dtype, array.shape.clone(), &array.bytes)
            .map_err(|e| Error::invalid(format!("array {} cannot be stored: {e}", array.name)))?;
        views.push((array.name, view));
    }
    text.push_str(&format!("{META_CHECKSUM}={:016x}\n", xxh3_64(text.as_bytes())));
    let info = HashMap::from([(META_KEY.to_string(), text)]);
    write_via_temporary(path, |temporary| {
        safetensors::serialize_to_file(views, Some(info), temporary).map_err(std::io::Error::other)
    })
}

/// A prepared file that cannot be read: what is wrong and what to do.
pub(crate) fn damaged(path: &Path, why: &str) -> Error {
    Error::in_file(
        path,
        format!(
            "damaged or foreign prepared file: {why}; delete it and make it again \
             (collect makes .room files, split .blocks files; a rerun of the same command redoes it)"
        ),
    )
}

/// Reads and checks a header without reading the arrays: the header length
/// against the file's, the JSON through the safetensors library (offsets,
/// sizes and that the data ends where the file does), the kind, our metadata
/// and its checksum, and one checksum line per array. Every field is checked
/// against the file before it is used.
pub fn read_header(path: &Path, kind: &str) -> Result<Header> {
    let mut file = fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let length = file.metadata().map_err(|e| Error::io(path, e))?.len();
    read_header_from(path, &mut file, length, kind)
}

/// [`read_header`] from any reader positioned at the start of a file of
/// `length` bytes (`path` names it in messages): the fuzz tests feed it
/// damaged bytes from memory.
pub fn read_header_from(path: &Path, file: &mut impl Read, length: u64, kind: &str) -> Result<Header> {
    let mut size = [0u8; 8];
    file.read_exact(&mut size).map_err(|_| damaged(path, &format!("{length} bytes, shorter than a header")))?;
    let header_len = u64::from_le_bytes(size);
    if header_len > length.saturating_sub(8) {
        return Err(damaged(path, &format!("its header says {header_len} bytes of header, the file has {length} (truncated, or not a prepared file)")));
    }
    let header_len = usize::try_from(header_len).map_err(|_| damaged(path, "header larger than memory"))?;
    let mut json = vec![0u8; header_len];
    file.read_exact(&mut json).map_err(|e| Error::io(path, e))?;
    let json = std::str::from_utf8(&json).map_err(|_| damaged(path, "header is not UTF-8 text"))?;
    let metadata: Metadata = serde_json::from_str(json).map_err(|e| damaged(path, &format!("header unreadable ({e})")))?;
    let data_start = 8 + header_len as u64;
    let total = data_start.checked_add(metadata.data_len() as u64);
    if total != Some(length) {
        return Err(damaged(
            path,
            &format!("{length} bytes, its header describes {} (truncated or extended?)", total.map_or("more than 2^64".into(), |t| t.to_string())),
        ));
    }
    let text = metadata
        .metadata()
        .as_ref()
        .and_then(|m| m.get(META_KEY))
        .ok_or_else(|| damaged(path, "not a contextnet3d file (no contextnet3d metadata)"))?;
    let (body, checksum_line) = text
        .trim_end_matches('\n')
        .rsplit_once('\n')
        .ok_or_else(|| damaged(path, "metadata cut short"))?;
    let recorded = checksum_line.strip_prefix(&format!("{META_CHECKSUM}=")).and_then(|h| u64::from_str_radix(h, 16).ok());
    if recorded != Some(xxh3_64(format!("{body}\n").as_bytes())) {
        return Err(damaged(path, "its metadata does not match its checksum"));
    }
    let mut lines: Vec<(String, String)> =
        body.lines().filter_map(|l| l.split_once('=').map(|(k, v)| (k.to_string(), v.to_string()))).collect();
    let take = |lines: &mut Vec<(String, String)>, key: &str| -> Option<String> {
        let at = lines.iter().position(|(k, _)| k == key)?;
        Some(lines.remove(at).1)
    };
    let format = take(&mut lines, "format").unwrap_or_default();
    if format != FORMAT {
        return Err(damaged(path, &format!("format {format:?}, this version reads {FORMAT:?}")));
    }
    let found = take(&mut lines, "kind").unwrap_or_default();
    if found != kind {
        return Err(damaged(path, &format!("holds {found:?}, expected {kind:?}")));
    }
    let mut checksums: HashMap<String, String> = HashMap::new();
    lines.retain(|(k, v)| match k.strip_prefix(CHECKSUM_PREFIX) {
        Some(name) => {
            checksums.insert(name.to_string(), v.clone());
            false
        }
        None => true,
    });
    let tensors = metadata.tensors();
    if checksums.len() != tensors.len() {
        return Err(damaged(path, "its arrays and their checksums disagree"));
    }
    let mut arrays = Vec::with_capacity(tensors.len());
    for name in metadata.offset_keys() {
        let info = tensors[&name];
        let dtype = numpy_dtype(info.dtype).ok_or_else(|| damaged(path, &format!("array {name} has dtype {:?}", info.dtype)))?;
        let (begin, end) = info.data_offsets;
        let recorded = checksums.get(&name).ok_or_else(|| damaged(path, &format!("array {name} has no checksum")))?;
        let expected = format!("xxh3 {dtype} {} ", shape_text(&info.shape));
        let checksum = recorded
            .strip_prefix(&expected)
            .and_then(|h| u64::from_str_radix(h, 16).ok())
            .ok_or_else(|| damaged(path, &format!("array {name}: dtype or shape differ from its checksum line")))?;
        arrays.push(ArrayInfo {
            name,
            dtype: dtype.to_string(),
            shape: info.shape.clone(),
            offset: data_start as usize + begin,
            len: end - begin,
            checksum,
        });
    }
    Ok(Header { kind: found, arrays, meta: lines, total_len: length as usize })
}

/// Checks one array's bytes against its recorded checksum.
fn check(path: &Path, info: &ArrayInfo, hash: u64) -> Result<()> {
    if hash != info.checksum {
        return Err(damaged(path, &format!("array {} does not match its checksum (changed on disk?)", info.name)));
    }
    Ok(())
}

/// Reads every array of a checked file once and compares it with its
/// checksum (1 MiB at a time: memory stays small whatever the file).
pub fn verify(path: &Path, header: &Header) -> Result<()> {
    let mut file = fs::File::open(path).map_err(|e| Error::io(path, e))?;
    verify_from(path, &mut file, header)
}

/// [`verify`] from any reader of the file `path` names.
pub fn verify_from(path: &Path, file: &mut (impl Read + Seek), header: &Header) -> Result<()> {
    let mut buffer = vec![0u8; 1 << 20];
    for info in &header.arrays {
        file.seek(SeekFrom::Start(info.offset as u64)).map_err(|e| Error::io(path, e))?;
        let mut hasher = Xxh3::new();
        let mut left = info.len;
        while left > 0 {
            let chunk = left.min(buffer.len());
            file.read_exact(&mut buffer[..chunk]).map_err(|_| damaged(path, "cut short while being read"))?;
            hasher.update(&buffer[..chunk]);
            left -= chunk;
        }
        check(path, info, hasher.digest())?;
    }
    Ok(())
}

/// The bytes of one array of a checked file, compared with its checksum.
pub fn read_array(path: &Path, info: &ArrayInfo) -> Result<Vec<u8>> {
    let mut file = fs::File::open(path).map_err(|e| Error::io(path, e))?;
    file.seek(SeekFrom::Start(info.offset as u64)).map_err(|e| Error::io(path, e))?;
    let mut bytes = vec![0u8; info.len];
    file.read_exact(&mut bytes).map_err(|_| damaged(path, "cut short while being read"))?;
    check(path, info, xxh3_64(&bytes))?;
    Ok(bytes)
}

/// What an array must be: name, numpy dtype, number of dimensions.
pub struct Expected {
    pub name: &'static str,
    pub dtype: &'static str,
    pub ndim: usize,
}

/// The arrays of a header, in the order asked, each of the dtype and rank
/// asked; anything else is a damaged file.
pub fn expect_arrays<'h>(path: &Path, header: &'h Header, expected: &[Expected]) -> Result<Vec<&'h ArrayInfo>> {
    expected
        .iter()
        .map(|e| {
            let info = header.array(e.name).ok_or_else(|| damaged(path, &format!("no array {}", e.name)))?;
            if info.dtype != e.dtype || info.shape.len() != e.ndim {
                return Err(damaged(
                    path,
                    &format!("array {} is {} {:?}, expected {} with {} dimensions", e.name, info.dtype, info.shape, e.dtype, e.ndim),
                ));
            }
            Ok(info)
        })
        .collect()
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
    bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
}

pub fn f64_values(bytes: &[u8]) -> Vec<f64> {
    bytes.chunks_exact(8).map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])).collect()
}

pub fn i64_values(bytes: &[u8]) -> Vec<i64> {
    bytes.chunks_exact(8).map(|b| i64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("c3d-store-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn sample(path: &Path) {
        let arrays = [
            ArrayOut { name: "counts", dtype: "<i8", shape: vec![3], bytes: i64_bytes([1, 2, 3]) },
            ArrayOut { name: "xyz", dtype: "<f4", shape: vec![2, 3], bytes: f32_bytes([0.5; 6]) },
        ];
        write_file(path, "blocks", &[("area".into(), "Area_1".into()), ("report".into(), "a".into()), ("report".into(), "b".into())], &arrays).unwrap();
    }

    #[test]
    fn a_file_round_trips_and_a_cut_or_foreign_file_is_refused() {
        let dir = scratch("round-trip");
        let path = dir.join("a.blocks");
        sample(&path);
        let header = read_header(&path, "blocks").unwrap();
        assert_eq!(header.meta("area"), Some("Area_1"));
        assert_eq!(header.meta_all("report").collect::<Vec<_>>(), ["a", "b"]);
        let xyz = header.array("xyz").unwrap();
        assert_eq!(xyz.shape, vec![2, 3]);
        assert_eq!(f32_values(&read_array(&path, xyz).unwrap()), vec![0.5; 6]);
        verify(&path, &header).unwrap();
        assert!(read_header(&path, "room").unwrap_err().to_string().contains("expected \"room\""));
        let bytes = fs::read(&path).unwrap();
        fs::write(&path, &bytes[..bytes.len() - 5]).unwrap();
        let cut = read_header(&path, "blocks").unwrap_err().to_string();
        assert!(cut.contains("a.blocks") && cut.contains("truncated") && cut.contains("delete it"), "{cut}");
        assert!(!temporary_path(&path).exists());
        fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn the_same_content_gives_the_same_bytes() {
        let dir = scratch("same-bytes");
        sample(&dir.join("a.blocks"));
        sample(&dir.join("b.blocks"));
        assert_eq!(fs::read(dir.join("a.blocks")).unwrap(), fs::read(dir.join("b.blocks")).unwrap());
        fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_flipped_byte_in_an_array_or_the_metadata_is_found() {
        let dir = scratch("flip");
        let path = dir.join("a.blocks");
        sample(&path);
        let good = fs::read(&path).unwrap();
        let header = read_header(&path, "blocks").unwrap();
        let xyz = header.array("xyz").unwrap().clone();
        let mut bytes = good.clone();
        bytes[xyz.offset + 5] ^= 0x10;
        fs::write(&path, &bytes).unwrap();
        let header = read_header(&path, "blocks").unwrap(); // the header is intact
        let error = verify(&path, &header).unwrap_err().to_string();
        assert!(error.contains("array xyz does not match its checksum"), "{error}");
        assert!(read_array(&path, &xyz).is_err());
        // "Area_1" -> "Area_3" in the metadata text.
        let at = good.windows(6).position(|w| w == b"Area_1").unwrap();
        let mut bytes = good.clone();
        bytes[at + 5] = b'3';
        fs::write(&path, &bytes).unwrap();
        assert!(read_header(&path, "blocks").unwrap_err().to_string().contains("metadata does not match"));
        fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_temporary_of_a_live_process_is_kept_and_one_of_a_dead_process_removed() {
        let dir = scratch("temporaries");
        let path = dir.join("a.blocks");
        let mut child = std::process::Command::new("sleep").arg("30").spawn().unwrap();
        let live = dir.join(format!(".a.blocks.tmp-{}", child.id()));
        let dead = dir.join(".a.blocks.tmp-4194999"); // above Linux's largest pid
        fs::write(&live, b"being written").unwrap();
        fs::write(&dead, b"left by a killed run").unwrap();
        remove_stale_temporaries(&path).unwrap();
        assert!(live.exists() && !dead.exists());
        child.kill().unwrap();
        child.wait().unwrap();
        remove_stale_temporaries(&path).unwrap();
        assert!(!live.exists());
        fs::remove_dir_all(dir).unwrap();
    }
}
