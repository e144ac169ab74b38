//! PCD scenes (the Point Cloud Library's format, v0.5-0.7): `DATA ascii`,
//! `binary` (row by row) and `binary_compressed` (LZF, through the `lzf`
//! crate, of the fields stored column by column).
//!
//! Read: `x y z`; colour from `rgb` (a float whose bits are 0x00RRGGBB, as
//! PCL packs it) or `rgba` (a uint 0xAARRGGBB), or from separate `r g b`
//! fields; labels from `label` (any integer type). Other fields are skipped.
//! PCL marks the missing points of organised clouds with NaN coordinates:
//! such a point is refused by name (remove them first, e.g. with PCL's
//! `removeNaNFromPointCloud`), since dropping them would change the point
//! count that labels are returned for.

use std::path::Path;

use super::{byte_error, checked_label, point_error, SceneChunk};
use crate::error::{Error, Result};
use crate::memory;
use crate::s3dis::parse;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Data {
    Ascii,
    Binary,
    BinaryCompressed,
}

#[derive(Debug, Clone)]
struct Field {
    name: String,
    size: usize,
    /// `I`, `U` or `F`.
    kind: u8,
    count: usize,
}

impl Field {
    fn bytes(&self) -> usize {
        self.size * self.count
    }

    /// The first value of this field at the start of `raw` (little-endian,
    /// as PCL writes on every platform it runs on).
    fn decode(&self, raw: &[u8]) -> f64 {
        match (self.kind, self.size) {
            (b'F', 4) => f64::from(f32::from_le_bytes(raw[..4].try_into().expect("4 bytes"))),
            (b'F', _) => f64::from_le_bytes(raw[..8].try_into().expect("8 bytes")),
            (b'U', 1) => f64::from(raw[0]),
            (b'U', 2) => f64::from(u16::from_le_bytes([raw[0], raw[1]])),
            (b'U', 4) => f64::from(u32::from_le_bytes(raw[..4].try_into().expect("4 bytes"))),
            (b'U', _) => u64::from_le_bytes(raw[..8].try_into().expect("8 bytes")) as f64,
            (_, 1) => f64::from(raw[0] as i8),
            (_, 2) => f64::from(i16::from_le_bytes([raw[0], raw[1]])),
            (_, 4) => f64::from(i32::from_le_bytes(raw[..4].try_into().expect("4 bytes"))),
            (_, _) => i64::from_le_bytes(raw[..8].try_into().expect("8 bytes")) as f64,
        }
    }

    /// The 32 bits of a packed colour field.
    fn bits(&self, raw: &[u8]) -> u32 {
        u32::from_le_bytes(raw[..4].try_into().expect("4 bytes"))
    }
}

struct Header {
    fields: Vec<Field>,
    points: usize,
    data: Data,
    /// Bytes up to and including the DATA line; its line number.
    data_start: usize,
    lines: usize,
}

fn parse_header(path: &Path, bytes: &[u8]) -> Result<Header> {
    let fault = |line: usize, message: String| Error::Format { path: path.to_path_buf(), line: Some(line as u64).filter(|&l| l != 0), message };
    let mut names: Vec<String> = Vec::new();
    let (mut sizes, mut kinds, mut counts): (Vec<usize>, Vec<u8>, Vec<usize>) = (Vec::new(), Vec::new(), Vec::new());
    let (mut width, mut height, mut points) = (None, None, None);
    let mut at = 0usize;
    let mut number = 0usize;
    loop {
        if at >= bytes.len() {
            return Err(fault(number, "the file ends inside the PCD header (no DATA line): it is truncated or not PCD".into()));
        }
        let end = memchr::memchr(b'\n', &bytes[at..]).map_or(bytes.len(), |k| at + k);
        let line = String::from_utf8_lossy(&bytes[at..end]).into_owned();
        at = (end + 1).min(bytes.len());
        number += 1;
        let mut words = line.split_ascii_whitespace();
        let Some(key) = words.next() else { continue };
        if key.starts_with('#') {
            continue;
        }
        let values: Vec<&str> = words.collect();
        let whole = |v: &str| v.parse::<usize>().map_err(|_| fault(number, format!("{key} has {v:?}, not a whole number")));
        match key.to_ascii_uppercase().as_str() {
            "VERSION" | "VIEWPOINT" => {}
            "FIELDS" | "COLUMNS" => names = values.iter().map(|v| (*v).to_owned()).collect(),
            "SIZE" => sizes = values.iter().map(|v| whole(v)).collect::<Result<_>>()?,
            "TYPE" => kinds = values.iter().map(|v| v.as_bytes().first().copied().unwrap_or(b'?').to_ascii_uppercase()).collect(),
            "COUNT" => counts = values.iter().map(|v| whole(v)).collect::<Result<_>>()?,
            "WIDTH" => width = Some(whole(values.first().copied().unwrap_or(""))?),
            "HEIGHT" => height = Some(whole(values.first().copied().unwrap_or(""))?),
            "POINTS" => points = Some(whole(values.first().copied().unwrap_or(""))?),
            "DATA" => {
                let data = match values.first().copied() {
                    Some("ascii") => Data::Ascii,
                    Some("binary") => Data::Binary,
                    Some("binary_compressed") => Data::BinaryCompressed,
                    other => return Err(fault(number, format!("DATA {other:?} is not ascii, binary or binary_compressed"))),
                };
                if counts.is_empty() {
                    counts = vec![1; names.len()];
                }
                if sizes.len() != names.len() || kinds.len() != names.len() || counts.len() != names.len() {
                    return Err(fault(number, format!(
                        "FIELDS names {} fields but SIZE gives {}, TYPE {} and COUNT {}; the header is malformed",
                        names.len(), sizes.len(), kinds.len(), counts.len()
                    )));
                }
                let mut fields = Vec::with_capacity(names.len());
                for (k, name) in names.iter().enumerate() {
                    let valid = matches!((kinds[k], sizes[k]), (b'F', 4 | 8) | (b'I' | b'U', 1 | 2 | 4 | 8));
                    if !valid {
                        return Err(fault(number, format!("field {name} has TYPE {} SIZE {}, which PCD does not define", kinds[k] as char, sizes[k])));
                    }
                    fields.push(Field { name: name.clone(), size: sizes[k], kind: kinds[k], count: counts[k] });
                }
                let points = points.or_else(|| Some(width? * height.unwrap_or(1))).ok_or_else(|| fault(number, "the header gives neither POINTS nor WIDTH".into()))?;
                return Ok(Header { fields, points, data, data_start: at, lines: number });
            }
            _ => return Err(fault(number, format!("unknown PCD header line {:?}", line.trim_end()))),
        }
    }
}

/// Where the fields a scene needs are: (field index, byte offset in a row).
struct Picks {
    xyz: [(usize, usize); 3],
    packed: Option<(usize, usize)>,
    rgb: Option<[(usize, usize); 3]>,
    label: Option<(usize, usize)>,
}

fn picks(path: &Path, fields: &[Field]) -> Result<Picks> {
    let mut offsets = Vec::with_capacity(fields.len());
    let mut at = 0;
    for field in fields {
        offsets.push(at);
        at += field.bytes();
    }
    let find = |name: &str| fields.iter().position(|f| f.name == name).map(|k| (k, offsets[k]));
    let mut xyz = [(0, 0); 3];
    for (axis, name) in ["x", "y", "z"].iter().enumerate() {
        xyz[axis] = find(name).ok_or_else(|| Error::Format {
            path: path.to_path_buf(),
            line: None,
            message: format!("no field {name:?} (FIELDS {})", fields.iter().map(|f| f.name.as_str()).collect::<Vec<_>>().join(" ")),
        })?;
    }
    let packed = find("rgb").or_else(|| find("rgba")).filter(|&(k, _)| fields[k].size == 4);
    let rgb = if packed.is_none() { (|| Some([find("r")?, find("g")?, find("b")?]))() } else { None };
    let label = find("label");
    Ok(Picks { xyz, packed, rgb, label })
}

/// The points the header's POINTS line announces, from the file's first 64 KiB
/// (a PCD header is a dozen short lines).
pub fn point_count(path: &Path) -> Result<u64> {
    let head = super::read_head(path, 64 << 10)?;
    Ok(parse_header(path, &head)?.points as u64)
}

/// Reads every point of a PCD file.
pub fn read_points(path: &Path) -> Result<SceneChunk> {
    let size = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
    memory::check_request::<u8>(usize::try_from(size).unwrap_or(usize::MAX), || format!("reading {}", path.display()))?;
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let header = parse_header(path, &bytes)?;
    let picks = picks(path, &header.fields)?;
    let n = header.points;
    let row: usize = header.fields.iter().map(Field::bytes).sum();
    let body = &bytes[header.data_start..];
    // A getter of (point, field index) -> raw bytes of its first value.
    let mut chunk = SceneChunk { xyz: memory::try_with_capacity(n, || format!("the {n} points of {}", path.display()))?, ..SceneChunk::default() };
    let mut colours = Vec::new();
    let mut labels = Vec::new();
    let mut take = |point: usize, get: &dyn Fn(usize, usize) -> (f64, u32)| -> Result<()> {
        let value = |(k, at): (usize, usize)| get(k, at).0;
        chunk.xyz.push([value(picks.xyz[0]), value(picks.xyz[1]), value(picks.xyz[2])]);
        if let Some((k, at)) = picks.packed {
            let bits = get(k, at).1;
            colours.push([(bits >> 16) as u8, (bits >> 8) as u8, bits as u8]);
        } else if let Some(rgb) = picks.rgb {
            let mut colour = [0u8; 3];
            for (c, pick) in colour.iter_mut().zip(rgb) {
                let v = value(pick);
                if !(0.0..=255.0).contains(&v) || v.fract() != 0.0 {
                    return Err(point_error(path, point, format!("has colour value {v}; r, g, b fields are 0-255")));
                }
                *c = v as u8;
            }
            colours.push(colour);
        }
        if let Some(pick) = picks.label {
            labels.push(checked_label(path, point, value(pick))?);
        }
        Ok(())
    };
    match header.data {
        Data::Binary => {
            let needed = n as u128 * row as u128;
            if (body.len() as u128) < needed {
                return Err(byte_error(path, bytes.len() as u64, format!(
                    "the file ends early: {n} points of {row} bytes need {needed} bytes of data from byte {}, it has {} ({} whole points); it is truncated",
                    header.data_start, body.len(), body.len() / row.max(1)
                )));
            }
            for (point, record) in body.chunks_exact(row).take(n).enumerate() {
                take(point, &|k, at| (header.fields[k].decode(&record[at..]), if header.fields[k].size == 4 { header.fields[k].bits(&record[at..]) } else { 0 }))?;
            }
        }
        Data::BinaryCompressed => {
            if body.len() < 8 {
                return Err(byte_error(path, bytes.len() as u64, "the file ends before the compressed block's sizes: it is truncated"));
            }
            let compressed = u32::from_le_bytes(body[..4].try_into().expect("4 bytes")) as usize;
            let uncompressed = u32::from_le_bytes(body[4..8].try_into().expect("4 bytes")) as usize;
            if body.len() - 8 < compressed {
                return Err(byte_error(path, bytes.len() as u64, format!(
                    "the file ends early: the compressed block has {compressed} bytes from byte {}, the file only {}; it is truncated",
                    header.data_start + 8, body.len() - 8
                )));
            }
            if uncompressed as u128 != n as u128 * row as u128 {
                return Err(byte_error(path, header.data_start as u64 + 4, format!("the block uncompresses to {uncompressed} bytes, but {n} points of {row} bytes need {}", n * row)));
            }
            memory::check_request::<u8>(uncompressed, || format!("the uncompressed points of {}", path.display()))?;
            let columns = if uncompressed == 0 {
                Vec::new()
            } else {
                lzf::decompress(&body[8..8 + compressed], uncompressed)
                    .map_err(|e| byte_error(path, header.data_start as u64 + 8, format!("the LZF block does not decompress ({e:?}): the file is damaged")))?
            };
            if columns.len() != uncompressed {
                return Err(byte_error(path, header.data_start as u64 + 8, format!("the LZF block gives {} bytes, not {uncompressed}: the file is damaged", columns.len())));
            }
            // Column-major: field k's values for all points, one after another.
            let starts: Vec<usize> = header.fields.iter().scan(0, |at, f| { let o = *at; *at += f.bytes() * n; Some(o) }).collect();
            for point in 0..n {
                take(point, &|k, _| {
                    let field = &header.fields[k];
                    let raw = &columns[starts[k] + point * field.bytes()..];
                    (field.decode(raw), if field.size == 4 { field.bits(raw) } else { 0 })
                })?;
            }
        }
        Data::Ascii => {
            let text = body;
            let mut point = 0usize;
            let total_values: usize = header.fields.iter().map(|f| f.count).sum();
            let starts: Vec<usize> = header.fields.iter().scan(0, |at, f| { let o = *at; *at += f.count; Some(o) }).collect();
            let mut tokens: Vec<&[u8]> = Vec::with_capacity(total_values);
            for (line_index, line) in text.split(|&b| b == b'\n').enumerate() {
                if point == n {
                    break;
                }
                if parse::is_empty_line(line) {
                    continue;
                }
                let number = header.lines + line_index + 1;
                tokens.clear();
                tokens.extend(line.split(|b| b.is_ascii_whitespace()).filter(|t| !t.is_empty()));
                if tokens.len() != total_values {
                    return Err(Error::Format { path: path.to_path_buf(), line: Some(number as u64).filter(|&l| l != 0), message: format!("{} values, but FIELDS and COUNT give {total_values} a point", tokens.len()) });
                }
                let mut values = Vec::with_capacity(header.fields.len());
                for (k, field) in header.fields.iter().enumerate() {
                    let token = tokens[starts[k]];
                    // NaN marks a missing point in PCL's ascii output.
                    let value = if token.eq_ignore_ascii_case(b"nan") {
                        f64::NAN
                    } else {
                        parse::parse_number(token).ok_or_else(|| Error::Format {
                            path: path.to_path_buf(),
                            line: Some(number as u64).filter(|&l| l != 0),
                            message: format!("{:?} (field {}) is not a number", String::from_utf8_lossy(token), field.name),
                        })?
                    };
                    // A packed float colour is its bits; PCL writes it as a float.
                    let bits = if field.kind == b'F' && field.size == 4 { (value as f32).to_bits() } else { value as u32 };
                    values.push((value, bits));
                }
                take(point, &|k, _| values[k])?;
                point += 1;
            }
            if point < n {
                return Err(Error::Format {
                    path: path.to_path_buf(),
                    line: Some((header.lines + text.split(|&b| b == b'\n').count()) as u64).filter(|&l| l != 0),
                    message: format!("the file ends after {point} of the {n} points its header announces: it is truncated"),
                });
            }
        }
    }
    if picks.packed.is_some() || picks.rgb.is_some() {
        chunk.rgb = Some(colours);
    }
    if picks.label.is_some() {
        chunk.labels = Some(labels);
    }
    Ok(chunk)
}
