//! PLY scenes: ascii, binary_little_endian and binary_big_endian.
//!
//! Written by hand: the PLY crates of crates.io read every property of every
//! row into a map of named values (tens of times slower than plyfile's numpy
//! reads) and the maintained ones do not stream. Here the header is parsed
//! once into a row layout; binary rows of fixed size are decoded from
//! blocks by byte offsets, so a file is read in chunks of rows
//! ([`PlyStream`]) without ever being held whole. Rows whose colour and
//! label need no check (uchar or ushort colour, uchar label) are decoded in
//! parallel straight into the output columns (see `records.rs`); other
//! rows go through a row of float64 values first.
//!
//! Read from the `vertex` element: `x y z` of any numeric type; colour from
//! `red green blue`, `r g b` or `diffuse_red diffuse_green diffuse_blue`
//! (uchar as is, ushort divided by 257, other integers 0-255, float and
//! double 0-1 when no value of the first chunk exceeds 1, else 0-255);
//! labels from `label`, `class`, `classification` or `scalar_Label`. Other
//! properties are skipped, and so are other elements before the vertices
//! (those after them are never read).

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};


use super::{byte_error, checked_label, point_error, records, SceneChunk};
use crate::error::{Error, Result};
use crate::memory;
use crate::s3dis::parse;
use crate::s3dis::store;

/// The names a colour and a label property go by, in order of preference.
const COLOUR_NAMES: [[&str; 3]; 3] = [["red", "green", "blue"], ["r", "g", "b"], ["diffuse_red", "diffuse_green", "diffuse_blue"]];
const LABEL_NAMES: [&str; 4] = ["label", "class", "classification", "scalar_Label"];

/// The longest header read before giving up: a file that is not PLY, or a
/// header without `end_header`, must not be read whole as one.
const MAX_HEADER_BYTES: u64 = 1 << 20;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    Ascii,
    BinaryLittleEndian,
    BinaryBigEndian,
}

/// A scalar property type of PLY.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn is_float(self) -> bool {
        matches!(self, Scalar::F32 | Scalar::F64)
    }

    /// The value at the start of `bytes` (at least `size()` long).
    #[inline]
    fn decode(self, bytes: &[u8], little: bool) -> f64 {
        macro_rules! get {
            ($t:ty, $n:expr) => {{
                let raw: [u8; $n] = bytes[..$n].try_into().expect("sized");
                if little { <$t>::from_le_bytes(raw) } else { <$t>::from_be_bytes(raw) }
            }};
        }
        match self {
            Scalar::I8 => f64::from(bytes[0] as i8),
            Scalar::U8 => f64::from(bytes[0]),
            Scalar::I16 => f64::from(get!(i16, 2)),
            Scalar::U16 => f64::from(get!(u16, 2)),
            Scalar::I32 => f64::from(get!(i32, 4)),
            Scalar::U32 => f64::from(get!(u32, 4)),
            Scalar::F32 => f64::from(get!(f32, 4)),
            Scalar::F64 => get!(f64, 8),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Kind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone, PartialEq, Eq)]
struct Property {
    name: String,
    kind: Kind,
}

#[derive(Debug, Clone, PartialEq, Eq)]
struct Element {
    name: String,
    count: u64,
    properties: Vec<Property>,
}

impl Element {
    /// Bytes per binary row when no property is a list.
    fn fixed_size(&self) -> Option<usize> {
        self.properties
            .iter()
            .map(|p| match p.kind {
                Kind::Scalar(s) => Some(s.size()),
                Kind::List { .. } => None,
            })
            .sum()
    }
}

/// How a colour property's values become 0-255.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ColourScale {
    /// uchar, and other integers (checked to lie in 0-255).
    Direct,
    /// ushort: 16-bit colour.
    Sixteen,
    /// float or double: decided on the first chunk (0-1 or 0-255).
    Float(Option<f64>),
}

/// Where the vertex fields lie in a row.
#[derive(Debug, Clone)]
struct Layout {
    /// Property index of x, y, z; colours; label.
    xyz: [usize; 3],
    rgb: Option<[usize; 3]>,
    label: Option<usize>,
    /// Byte offset and type of every property of a fixed-size binary row.
    offsets: Vec<(usize, Scalar)>,
    stride: Option<usize>,
    colour_scale: ColourScale,
}

/// A PLY file's vertices, read a chunk of rows at a time.
pub struct PlyStream {
    path: PathBuf,
    reader: BufReader<File>,
    encoding: Encoding,
    vertex: Element,
    layout: Layout,
    /// Rows of the vertex element not read yet.
    remaining: u64,
    /// The byte offset of the next row (binary) or the next line number (ascii).
    position: u64,
    buffer: Vec<u8>,
    /// The two blocks of fixed-size rows (one read while one is decoded).
    buffers: [Vec<u8>; 2],
}

fn header_error(path: &Path, line: u64, message: String) -> Error {
    Error::Format { path: path.to_path_buf(), line: Some(line).filter(|&l| l != 0), message }
}

/// Reads the header (up to and including `end_header`): the encoding, the
/// elements, and how many bytes (and lines) it took.
fn read_header(path: &Path, reader: &mut impl BufRead) -> Result<(Encoding, Vec<Element>, u64, u64)> {
    let mut consumed = 0u64;
    let mut line_number = 0u64;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut line = Vec::new();
    loop {
        line.clear();
        let read = reader.by_ref().take(MAX_HEADER_BYTES).read_until(b'\n', &mut line).map_err(|e| Error::io(path, e))?;
        consumed += read as u64;
        line_number += 1;
        if read == 0 || consumed > MAX_HEADER_BYTES {
            let why = if read == 0 { "the file ends inside the PLY header" } else { "no end_header within the first 1 MiB" };
            return Err(header_error(path, line_number, format!("{why} (no end_header line); the file is truncated or not PLY")));
        }
        let text = String::from_utf8_lossy(&line);
        let words: Vec<&str> = text.split_ascii_whitespace().collect();
        if line_number == 1 {
            if words != ["ply"] {
                return Err(header_error(path, 1, "not a PLY file: the first line must be \"ply\"".into()));
            }
            continue;
        }
        match words.as_slice() {
            [] | ["comment", ..] | ["obj_info", ..] => {}
            ["format", name, _version] => {
                encoding = Some(match *name {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::BinaryLittleEndian,
                    "binary_big_endian" => Encoding::BinaryBigEndian,
                    other => return Err(header_error(path, line_number, format!("unknown PLY format {other:?} (ascii, binary_little_endian or binary_big_endian)"))),
                });
            }
            ["element", name, count] => {
                let count = count.parse::<u64>().map_err(|_| header_error(path, line_number, format!("element {name} has count {count:?}, not a whole number")))?;
                elements.push(Element { name: (*name).to_owned(), count, properties: Vec::new() });
            }
            ["property", rest @ ..] => {
                let element = elements.last_mut().ok_or_else(|| header_error(path, line_number, "a property before any element".into()))?;
                let unknown = |t: &str| header_error(path, line_number, format!("unknown property type {t:?}"));
                let property = match rest {
                    ["list", count, item, name] => Property {
                        name: (*name).to_owned(),
                        kind: Kind::List { count: Scalar::parse(count).ok_or_else(|| unknown(count))?, item: Scalar::parse(item).ok_or_else(|| unknown(item))? },
                    },
                    [kind, name] => Property { name: (*name).to_owned(), kind: Kind::Scalar(Scalar::parse(kind).ok_or_else(|| unknown(kind))?) },
                    _ => return Err(header_error(path, line_number, format!("malformed property line {:?}", text.trim_end()))),
                };
                element.properties.push(property);
            }
            ["end_header"] => break,
            _ => return Err(header_error(path, line_number, format!("unexpected header line {:?}", text.trim_end()))),
        }
    }
    let encoding = encoding.ok_or_else(|| header_error(path, line_number, "the header has no format line".into()))?;
    Ok((encoding, elements, consumed, line_number))
}

impl Layout {
    fn new(path: &Path, vertex: &Element) -> Result<Layout> {
        let find = |name: &str| vertex.properties.iter().position(|p| p.name == name);
        let scalar = |index: usize| match vertex.properties[index].kind {
            Kind::Scalar(s) => Ok(s),
            Kind::List { .. } => Err(header_error(path, 0, format!("vertex property {} is a list; a coordinate, colour or label must be a single value", vertex.properties[index].name))),
        };
        let mut xyz = [0usize; 3];
        for (axis, name) in ["x", "y", "z"].iter().enumerate() {
            xyz[axis] = find(name).ok_or_else(|| header_error(path, 0, format!("the vertex element has no property {name:?}")))?;
            scalar(xyz[axis])?;
        }
        let rgb = COLOUR_NAMES.iter().find_map(|names| Some([find(names[0])?, find(names[1])?, find(names[2])?]));
        let colour_scale = match rgb {
            Some(indices) => {
                let kind = scalar(indices[0])?;
                for &index in &indices[1..] {
                    scalar(index)?;
                }
                match kind {
                    Scalar::U16 => ColourScale::Sixteen,
                    s if s.is_float() => ColourScale::Float(None),
                    _ => ColourScale::Direct,
                }
            }
            None => ColourScale::Direct,
        };
        let label = LABEL_NAMES.iter().find_map(|name| find(name));
        if let Some(index) = label {
            scalar(index)?;
        }
        let mut offsets = Vec::new();
        let mut at = 0;
        for property in &vertex.properties {
            if let Kind::Scalar(s) = property.kind {
                offsets.push((at, s));
                at += s.size();
            } else {
                offsets.push((usize::MAX, Scalar::U8));
            }
        }
        Ok(Layout { xyz, rgb, label, offsets, stride: vertex.fixed_size(), colour_scale })
    }
}

impl PlyStream {
    /// Opens `path` and reads its header; the stream starts at the first vertex.
    pub fn open(path: &Path) -> Result<PlyStream> {
        let file = File::open(path).map_err(|e| Error::io(path, e))?;
        let mut reader = BufReader::with_capacity(1 << 20, file);
        let (encoding, elements, header_bytes, header_lines) = read_header(path, &mut reader)?;
        let vertex_at = elements.iter().position(|e| e.name == "vertex").ok_or_else(|| {
            header_error(path, 0, format!("no vertex element (elements: {})", elements.iter().map(|e| e.name.as_str()).collect::<Vec<_>>().join(", ")))
        })?;
        let vertex = elements[vertex_at].clone();
        let layout = Layout::new(path, &vertex)?;
        let position = if encoding == Encoding::Ascii { header_lines + 1 } else { header_bytes };
        let mut stream = PlyStream { path: path.to_path_buf(), reader, encoding, vertex, layout, remaining: 0, position, buffer: Vec::new(), buffers: Default::default() };
        for element in &elements[..vertex_at] {
            stream.skip_element(element)?;
        }
        stream.remaining = stream.vertex.count;
        Ok(stream)
    }

    /// Vertices in the file, as the header says.
    pub fn len(&self) -> u64 {
        self.vertex.count
    }

    pub fn is_empty(&self) -> bool {
        self.vertex.count == 0
    }

    pub fn encoding(&self) -> Encoding {
        self.encoding
    }

    fn ends_early(&self, element: &str, row: u64, count: u64) -> Error {
        let place = match self.encoding {
            Encoding::Ascii => format!("line {}", self.position),
            _ => format!("byte offset {}", self.position),
        };
        Error::Format {
            path: self.path.clone(),
            line: Some(if self.encoding == Encoding::Ascii { self.position } else { 0 }).filter(|&l| l != 0),
            message: format!("the file ends at {place}, inside element {element} (row {row} of {count}); the file is truncated"),
        }
    }

    /// Reads past the rows of an element before the vertices.
    fn skip_element(&mut self, element: &Element) -> Result<()> {
        match (self.encoding, element.fixed_size()) {
            (Encoding::Ascii, _) => {
                for row in 0..element.count {
                    self.buffer.clear();
                    let read = self.reader.read_until(b'\n', &mut self.buffer).map_err(|e| Error::io(&self.path, e))?;
                    if read == 0 {
                        return Err(self.ends_early(&element.name, row, element.count));
                    }
                    self.position += 1;
                }
            }
            (_, Some(size)) => {
                let bytes = element.count.checked_mul(size as u64).ok_or_else(|| byte_error(&self.path, self.position, format!("element {} is larger than any file", element.name)))?;
                let skipped = std::io::copy(&mut self.reader.by_ref().take(bytes), &mut std::io::sink()).map_err(|e| Error::io(&self.path, e))?;
                if skipped < bytes {
                    self.position += skipped;
                    return Err(self.ends_early(&element.name, skipped / size as u64, element.count));
                }
                self.position += bytes;
            }
            (_, None) => {
                for row in 0..element.count {
                    if !self.read_binary_row(element)? {
                        return Err(self.ends_early(&element.name, row, element.count));
                    }
                }
            }
        }
        Ok(())
    }

    /// Reads one binary row of an element with list properties into
    /// `self.buffer`, recording each property's offset in it; `false` at the
    /// end of the file.
    fn read_binary_row(&mut self, element: &Element) -> Result<bool> {
        let little = self.encoding == Encoding::BinaryLittleEndian;
        self.buffer.clear();
        for property in &element.properties {
            let (count_kind, item_size) = match property.kind {
                Kind::Scalar(s) => (None, s.size()),
                Kind::List { count, item } => (Some(count), item.size()),
            };
            let items = match count_kind {
                None => 1,
                Some(kind) => {
                    let mut raw = [0u8; 8];
                    if !self.fill(&mut raw[..kind.size()])? {
                        return Ok(false);
                    }
                    self.buffer.extend_from_slice(&raw[..kind.size()]);
                    let n = kind.decode(&raw, little);
                    if !(0.0..=f64::from(u32::MAX)).contains(&n) {
                        return Err(byte_error(&self.path, self.position, format!("list {} of element {} has length {n}", property.name, element.name)));
                    }
                    n as usize
                }
            };
            let start = self.buffer.len();
            self.buffer.resize(start + items * item_size, 0);
            let mut part = std::mem::take(&mut self.buffer);
            let ok = self.fill(&mut part[start..])?;
            self.buffer = part;
            if !ok {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// Fills `out` from the file; `false` if the file ends first.
    fn fill(&mut self, out: &mut [u8]) -> Result<bool> {
        match self.reader.read_exact(out) {
            Ok(()) => {
                self.position += out.len() as u64;
                Ok(true)
            }
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Ok(false),
            Err(e) => Err(Error::io(&self.path, e)),
        }
    }

    /// The next `max_points` vertices (fewer at the end), or `None` when all
    /// have been read.
    pub fn read_chunk(&mut self, max_points: usize) -> Result<Option<SceneChunk>> {
        if self.remaining == 0 {
            return Ok(None);
        }
        let rows = usize::try_from(self.remaining).unwrap_or(usize::MAX).min(max_points.max(1));
        let first_row = self.vertex.count - self.remaining;
        if let (Some(stride), Some(columns)) = (self.layout.stride, self.direct_columns()) {
            let chunk = self.fixed_rows_direct(rows, stride, first_row, &columns)?;
            self.remaining -= rows as u64;
            return Ok(Some(chunk));
        }
        // Raw values per row: x y z, r g b, label.
        let mut values = memory::try_with_capacity::<[f64; 7]>(rows, || format!("{rows} vertices of {}", self.path.display()))?;
        match (self.encoding, self.layout.stride) {
            (Encoding::Ascii, _) => self.ascii_rows(rows, first_row, &mut values)?,
            (_, Some(stride)) => self.fixed_rows(rows, stride, first_row, &mut values)?,
            (_, None) => {
                let vertex = self.vertex.clone();
                for row in 0..rows {
                    if !self.read_binary_row(&vertex)? {
                        return Err(self.ends_early("vertex", first_row + row as u64, vertex.count));
                    }
                    let offsets = self.list_row_offsets(&vertex);
                    let row_bytes = std::mem::take(&mut self.buffer);
                    values.push(self.pick(|index| {
                        let (at, kind) = offsets[index];
                        kind.decode(&row_bytes[at..], self.encoding == Encoding::BinaryLittleEndian)
                    }));
                    self.buffer = row_bytes;
                }
            }
        }
        self.remaining -= rows as u64;
        self.finish_chunk(values, first_row).map(Some)
    }

    /// Offsets of the scalar properties in a row read by [`read_binary_row`].
    fn list_row_offsets(&self, vertex: &Element) -> Vec<(usize, Scalar)> {
        let little = self.encoding == Encoding::BinaryLittleEndian;
        let mut at = 0;
        let mut offsets = Vec::with_capacity(vertex.properties.len());
        for property in &vertex.properties {
            match property.kind {
                Kind::Scalar(s) => {
                    offsets.push((at, s));
                    at += s.size();
                }
                Kind::List { count, item } => {
                    let n = count.decode(&self.buffer[at..], little) as usize;
                    offsets.push((at, count));
                    at += count.size() + n * item.size();
                }
            }
        }
        offsets
    }

    /// x y z r g b label of one row, from a property-value getter.
    #[inline]
    fn pick(&self, value: impl Fn(usize) -> f64) -> [f64; 7] {
        let layout = &self.layout;
        let mut out = [0.0; 7];
        for (slot, &index) in out[..3].iter_mut().zip(&layout.xyz) {
            *slot = value(index);
        }
        if let Some(rgb) = layout.rgb {
            for (slot, &index) in out[3..6].iter_mut().zip(&rgb) {
                *slot = value(index);
            }
        }
        if let Some(label) = layout.label {
            out[6] = value(label);
        }
        out
    }

    /// The columns of a fixed-size binary row when they decode without a
    /// check or a decision: colour absent, all uchar or all ushort (÷257),
    /// label absent or uchar. `None` sends the rows through the general path.
    fn direct_columns(&self) -> Option<DirectColumns> {
        if self.encoding == Encoding::Ascii {
            return None;
        }
        let offsets = &self.layout.offsets;
        let rgb = match self.layout.rgb {
            None => None,
            Some(indices) => {
                let [a, b, c] = indices.map(|i| offsets[i]);
                match (a.1, b.1, c.1) {
                    (Scalar::U8, Scalar::U8, Scalar::U8) => Some(([a.0, b.0, c.0], false)),
                    (Scalar::U16, Scalar::U16, Scalar::U16) => Some(([a.0, b.0, c.0], true)),
                    _ => return None,
                }
            }
        };
        let label = match self.layout.label.map(|i| offsets[i]) {
            None => None,
            Some((at, Scalar::U8)) => Some(at),
            Some(_) => return None,
        };
        Some(DirectColumns {
            stride: self.layout.stride?,
            xyz: self.layout.xyz.map(|i| offsets[i]),
            little: self.encoding == Encoding::BinaryLittleEndian,
            rgb,
            label,
        })
    }

    /// Fixed-size binary rows decoded straight into the chunk's columns, in
    /// parallel over each block of rows (see [`records`]).
    fn fixed_rows_direct(&mut self, rows: usize, stride: usize, first_row: u64, columns: &DirectColumns) -> Result<SceneChunk> {
        let mut chunk = records::empty_chunk(columns, rows, || format!("{rows} vertices of {}", self.path.display()))?;
        let mut buffers = std::mem::take(&mut self.buffers);
        let read = records::read_blocks(&mut self.reader, rows, stride, &mut buffers, |block| records::append_chunk(columns, block, &mut chunk));
        self.buffers = buffers;
        let got = read.map_err(|e| Error::io(&self.path, e))?;
        self.position += got;
        if got < (rows * stride) as u64 {
            return Err(self.ends_early("vertex", first_row + got / stride as u64, self.vertex.count));
        }
        Ok(chunk)
    }

    /// The next chunk of at most `max_points`, for a caller that allocates
    /// its columns: only fixed-size binary rows needing no check are read
    /// that way.
    pub(crate) fn next_chunk(&self, max_points: usize) -> super::NextChunk {
        let Some(columns) = self.direct_columns() else { return super::NextChunk::Built };
        if self.remaining == 0 {
            return super::NextChunk::End;
        }
        use records::RecordLayout;
        let count = usize::try_from(self.remaining).unwrap_or(usize::MAX).min(max_points.max(1));
        super::NextChunk::Fill(super::SceneShape { count, rgb: columns.has_rgb(), labels: columns.has_labels() })
    }

    /// Reads the next chunk (of [`PlyStream::next_chunk`]'s shape) into `out`.
    pub(crate) fn read_chunk_into(&mut self, out: &mut super::ChunkColumnsMut<'_>) -> Result<()> {
        let super::NextChunk::Fill(shape) = self.next_chunk(out.xyz.len()) else {
            return Err(Error::invalid(format!("{}: these vertices are not read into given columns", self.path.display())));
        };
        out.check(shape, &self.path)?;
        let columns = self.direct_columns().expect("checked by next_chunk");
        let (rows, stride, first_row) = (shape.count, columns.stride, self.vertex.count - self.remaining);
        let mut filled = 0;
        let mut buffers = std::mem::take(&mut self.buffers);
        let read = records::read_blocks(&mut self.reader, rows, stride, &mut buffers, |block| records::fill_chunk(&columns, block, out, &mut filled));
        self.buffers = buffers;
        let got = read.map_err(|e| Error::io(&self.path, e))?;
        self.position += got;
        if got < (rows * stride) as u64 {
            return Err(self.ends_early("vertex", first_row + got / stride as u64, self.vertex.count));
        }
        self.remaining -= rows as u64;
        Ok(())
    }

    /// The columns of a whole scene read in one pass over the file, for a
    /// file whose vertex rows are fixed-size binary with colour and label
    /// needing no check; `None` for any other file.
    pub(crate) fn one_pass_columns(&self) -> Option<DirectColumns> {
        self.layout.stride?;
        (self.remaining == self.vertex.count).then(|| self.direct_columns()).flatten()
    }

    /// Every vertex into `out` in one pass over the file, then shifted in
    /// memory (see `records::read_unshifted_at`): the offset, or `None`
    /// where a point is bad (non-finite, or an extent float32 cannot hold).
    pub(crate) fn read_in_one_pass(&mut self, columns: &DirectColumns, out: &mut super::ColumnsMut<'_>) -> Result<Option<[f64; 3]>> {
        let rows = out.xyz.len();
        let (start, stride) = (self.position, columns.stride);
        let read = columns.read_unshifted_at(self.reader.get_ref(), start, out).map_err(|e| Error::io(&self.path, e))?;
        let extent = match read {
            records::RecordsRead::Whole(extent) => extent,
            records::RecordsRead::Short(got) => {
                self.position = start + got;
                return Err(self.ends_early("vertex", got / stride as u64, self.vertex.count));
            }
        };
        self.position = start + (rows * stride) as u64;
        self.remaining = 0;
        let Some(offset) = extent.offset() else { return Ok(None) };
        records::shift_in_place(out, offset);
        Ok(Some(offset))
    }

    fn fixed_rows(&mut self, rows: usize, stride: usize, first_row: u64, values: &mut Vec<[f64; 7]>) -> Result<()> {
        let little = self.encoding == Encoding::BinaryLittleEndian;
        // Blocks of rows, so that the buffer stays small for any chunk size.
        let block_rows = ((4 << 20) / stride).max(1);
        let mut done = 0;
        while done < rows {
            let n = block_rows.min(rows - done);
            let mut block = std::mem::take(&mut self.buffer);
            block.resize(n * stride, 0);
            let got = read_up_to(&mut self.reader, &mut block).map_err(|e| Error::io(&self.path, e))?;
            if got < block.len() {
                self.position += got as u64;
                self.buffer = block;
                return Err(self.ends_early("vertex", first_row + (done + got / stride) as u64, self.vertex.count));
            }
            self.position += got as u64;
            let offsets = &self.layout.offsets;
            values.extend(block.chunks_exact(stride).map(|row| {
                self.pick(|index| {
                    let (at, kind) = offsets[index];
                    kind.decode(&row[at..], little)
                })
            }));
            self.buffer = block;
            done += n;
        }
        Ok(())
    }

    fn ascii_rows(&mut self, rows: usize, first_row: u64, values: &mut Vec<[f64; 7]>) -> Result<()> {
        let properties = self.vertex.properties.clone();
        let mut line = std::mem::take(&mut self.buffer);
        let mut fields = vec![0.0f64; properties.len()];
        for row in 0..rows {
            line.clear();
            let read = self.reader.read_until(b'\n', &mut line).map_err(|e| Error::io(&self.path, e))?;
            if read == 0 {
                self.buffer = line;
                return Err(self.ends_early("vertex", first_row + row as u64, self.vertex.count));
            }
            let line_number = self.position;
            self.position += 1;
            let mut tokens = line.split(|b| b.is_ascii_whitespace()).filter(|t| !t.is_empty());
            // A row cut short at the end of the file is a truncated file.
            if !line.ends_with(b"\n") && line.split(|b| b.is_ascii_whitespace()).filter(|t| !t.is_empty()).count() < properties.len() {
                self.buffer = line;
                self.position = line_number;
                return Err(self.ends_early("vertex", first_row + row as u64, self.vertex.count));
            }
            let bad = |what: String| Error::Format { path: self.path.clone(), line: Some(line_number).filter(|&l| l != 0), message: what };
            for (index, property) in properties.iter().enumerate() {
                let mut next = |what: &str| -> Result<f64> {
                    let token = tokens.next().ok_or_else(|| bad(format!("vertex row {} has too few values: no {what}", first_row + row as u64)))?;
                    parse::parse_number(token).ok_or_else(|| bad(format!("{:?} ({what}) is not a finite number", String::from_utf8_lossy(token))))
                };
                match property.kind {
                    Kind::Scalar(_) => fields[index] = next(&property.name)?,
                    Kind::List { .. } => {
                        let n = next(&property.name)?;
                        for _ in 0..n as usize {
                            next(&property.name)?;
                        }
                    }
                }
            }
            values.push(self.pick(|index| fields[index]));
        }
        self.buffer = line;
        Ok(())
    }

    /// Colours and labels from the raw values, checked.
    fn finish_chunk(&mut self, values: Vec<[f64; 7]>, first_row: u64) -> Result<SceneChunk> {
        let path = &self.path;
        let xyz: Vec<[f64; 3]> = values.iter().map(|v| [v[0], v[1], v[2]]).collect();
        let rgb = match self.layout.rgb {
            None => None,
            Some(_) => {
                if let ColourScale::Float(None) = self.layout.colour_scale {
                    let unit = values.iter().all(|v| v[3] <= 1.0 && v[4] <= 1.0 && v[5] <= 1.0);
                    self.layout.colour_scale = ColourScale::Float(Some(if unit { 255.0 } else { 1.0 }));
                }
                let (scale, rounded) = match self.layout.colour_scale {
                    ColourScale::Direct => (1.0, false),
                    ColourScale::Sixteen => (1.0 / 257.0, true),
                    ColourScale::Float(scale) => (scale.unwrap_or(1.0), true),
                };
                let mut rgb = Vec::with_capacity(values.len());
                for (row, v) in values.iter().enumerate() {
                    let mut colour = [0u8; 3];
                    for k in 0..3 {
                        let scaled = if rounded { (v[3 + k] * scale).round() } else { v[3 + k] };
                        if !(0.0..=255.0).contains(&scaled) || scaled.fract() != 0.0 {
                            return Err(point_error(path, first_row as usize + row, format!("has colour value {} ({}); colours are 0-255, 0-1 as floats, or 16-bit as ushort", v[3 + k], ["red", "green", "blue"][k])));
                        }
                        colour[k] = scaled as u8;
                    }
                    rgb.push(colour);
                }
                Some(rgb)
            }
        };
        let labels = match self.layout.label {
            None => None,
            Some(_) => Some(values.iter().enumerate().map(|(row, v)| checked_label(path, first_row as usize + row, v[6])).collect::<Result<Vec<u8>>>()?),
        };
        Ok(SceneChunk { xyz, rgb, labels })
    }
}

/// Where x, y, z, the colour and the label lie in a fixed-size binary row
/// whose colour and label need no check (see `PlyStream::direct_columns`).
#[derive(Clone, Copy)]
pub(crate) struct DirectColumns {
    stride: usize,
    xyz: [(usize, Scalar); 3],
    little: bool,
    /// Byte offsets of red, green, blue, and whether they are ushort (÷257).
    rgb: Option<([usize; 3], bool)>,
    label: Option<usize>,
}

impl DirectColumns {
    #[inline(always)]
    fn f64_at(&self, row: &[u8], at: usize) -> f64 {
        let raw: [u8; 8] = row[at..at + 8].try_into().expect("8 bytes");
        if self.little { f64::from_le_bytes(raw) } else { f64::from_be_bytes(raw) }
    }

    #[inline(always)]
    fn f32_at(&self, row: &[u8], at: usize) -> f64 {
        let raw: [u8; 4] = row[at..at + 4].try_into().expect("4 bytes");
        f64::from(if self.little { f32::from_le_bytes(raw) } else { f32::from_be_bytes(raw) })
    }
}

impl DirectColumns {
    /// [`records::read_unshifted_at`] with these columns, through a
    /// [`ContiguousColumns`] where the row allows one.
    fn read_unshifted_at(&self, file: &File, start: u64, out: &mut super::ColumnsMut<'_>) -> std::io::Result<records::RecordsRead> {
        let [(ax, kx), (ay, ky), (az, kz)] = self.xyz;
        let (size, double) = match (kx, ky, kz) {
            (Scalar::F64, Scalar::F64, Scalar::F64) => (8, true),
            (Scalar::F32, Scalar::F32, Scalar::F32) => (4, false),
            _ => return records::read_unshifted_at(file, start, self, out),
        };
        let rgb = match self.rgb {
            None => Some(None),
            Some(([r, g, b], sixteen)) => {
                let step = if sixteen { 2 } else { 1 };
                (g == r + step && b == g + step).then_some(Some((r, sixteen)))
            }
        };
        let (Some(rgb), true) = (rgb, ay == ax + size && az == ay + size) else {
            return records::read_unshifted_at(file, start, self, out);
        };
        let stride = self.stride;
        let label = self.label;
        match (double, self.little) {
            (true, true) => records::read_unshifted_at(file, start, &ContiguousColumns::<true, true> { stride, xyz: ax, rgb, label }, out),
            (true, false) => records::read_unshifted_at(file, start, &ContiguousColumns::<true, false> { stride, xyz: ax, rgb, label }, out),
            (false, true) => records::read_unshifted_at(file, start, &ContiguousColumns::<false, true> { stride, xyz: ax, rgb, label }, out),
            (false, false) => records::read_unshifted_at(file, start, &ContiguousColumns::<false, false> { stride, xyz: ax, rgb, label }, out),
        }
    }
}

/// The usual row of [`DirectColumns`]: x, y, z one after the other, all
/// float64 (`DOUBLE`) or all float32, in one byte order (`LITTLE`), and red,
/// green, blue one after the other. Type and byte order are fixed at
/// compile time and each field group is cut from the row in one piece, so
/// the per-point decode has no branch on either and one bounds check per
/// group (the general layout's were most of a big file's decode time).
#[derive(Clone, Copy)]
struct ContiguousColumns<const DOUBLE: bool, const LITTLE: bool> {
    stride: usize,
    /// The byte offset of x.
    xyz: usize,
    /// The byte offset of red, and whether the colour is ushort (÷257).
    rgb: Option<(usize, bool)>,
    label: Option<usize>,
}

impl<const DOUBLE: bool, const LITTLE: bool> records::RecordLayout for ContiguousColumns<DOUBLE, LITTLE> {
    fn record_len(&self) -> usize {
        self.stride
    }

    #[inline(always)]
    fn xyz(&self, row: &[u8]) -> [f64; 3] {
        if DOUBLE {
            let raw: &[u8; 24] = row[self.xyz..self.xyz + 24].try_into().expect("24 bytes");
            let value = |k: usize| {
                let bytes: [u8; 8] = raw[8 * k..8 * k + 8].try_into().expect("8 bytes");
                if LITTLE { f64::from_le_bytes(bytes) } else { f64::from_be_bytes(bytes) }
            };
            [value(0), value(1), value(2)]
        } else {
            let raw: &[u8; 12] = row[self.xyz..self.xyz + 12].try_into().expect("12 bytes");
            let value = |k: usize| {
                let bytes: [u8; 4] = raw[4 * k..4 * k + 4].try_into().expect("4 bytes");
                f64::from(if LITTLE { f32::from_le_bytes(bytes) } else { f32::from_be_bytes(bytes) })
            };
            [value(0), value(1), value(2)]
        }
    }

    fn has_rgb(&self) -> bool {
        self.rgb.is_some()
    }

    #[inline(always)]
    fn rgb(&self, row: &[u8]) -> [u8; 3] {
        match self.rgb {
            None => [0; 3],
            Some((at, false)) => row[at..at + 3].try_into().expect("3 bytes"),
            Some((at, true)) => {
                let raw: &[u8; 6] = row[at..at + 6].try_into().expect("6 bytes");
                let value = |k: usize| records::sixteen_to_eight(if LITTLE { u16::from_le_bytes([raw[2 * k], raw[2 * k + 1]]) } else { u16::from_be_bytes([raw[2 * k], raw[2 * k + 1]]) });
                [value(0), value(1), value(2)]
            }
        }
    }

    fn has_labels(&self) -> bool {
        self.label.is_some()
    }

    #[inline(always)]
    fn label(&self, row: &[u8]) -> u8 {
        self.label.map_or(0, |at| row[at])
    }
}

impl records::RecordLayout for DirectColumns {
    fn record_len(&self) -> usize {
        self.stride
    }

    /// The common coordinate types have loads of their own; others decode by type.
    #[inline(always)]
    fn xyz(&self, row: &[u8]) -> [f64; 3] {
        let [(ax, kx), (ay, ky), (az, kz)] = self.xyz;
        match (kx, ky, kz) {
            (Scalar::F64, Scalar::F64, Scalar::F64) => [self.f64_at(row, ax), self.f64_at(row, ay), self.f64_at(row, az)],
            (Scalar::F32, Scalar::F32, Scalar::F32) => [self.f32_at(row, ax), self.f32_at(row, ay), self.f32_at(row, az)],
            _ => [kx.decode(&row[ax..], self.little), ky.decode(&row[ay..], self.little), kz.decode(&row[az..], self.little)],
        }
    }

    fn has_rgb(&self) -> bool {
        self.rgb.is_some()
    }

    #[inline(always)]
    fn rgb(&self, row: &[u8]) -> [u8; 3] {
        let Some((at, sixteen)) = self.rgb else { return [0; 3] };
        if sixteen {
            at.map(|at| records::sixteen_to_eight(if self.little { u16::from_le_bytes([row[at], row[at + 1]]) } else { u16::from_be_bytes([row[at], row[at + 1]]) }))
        } else {
            at.map(|at| row[at])
        }
    }

    fn has_labels(&self) -> bool {
        self.label.is_some()
    }

    #[inline(always)]
    fn label(&self, row: &[u8]) -> u8 {
        self.label.map_or(0, |at| row[at])
    }
}

/// Reads until `out` is full or the reader ends; the bytes read.
fn read_up_to(reader: &mut impl Read, out: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < out.len() {
        match reader.read(&mut out[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// Reads every vertex of a PLY file.
pub fn read_points(path: &Path) -> Result<SceneChunk> {
    let mut stream = PlyStream::open(path)?;
    let count = usize::try_from(stream.len()).unwrap_or(usize::MAX);
    Ok(stream.read_chunk(count)?.unwrap_or_default())
}

/// Writes points in their original float64 coordinates as binary
/// little-endian PLY: `double x y z`, `uchar red green blue` where `rgb` is
/// given and `uchar label` where `labels` are, written to a temporary file
/// and renamed into place (readers never see a part).
pub fn write_ply(path: &Path, xyz: &[[f64; 3]], rgb: Option<&[[u8; 3]]>, labels: Option<&[u8]>) -> Result<()> {
    let n = xyz.len();
    for (what, len) in [("colours", rgb.map(<[_]>::len)), ("labels", labels.map(<[_]>::len))] {
        if let Some(len) = len.filter(|&len| len != n) {
            return Err(Error::invalid(format!("write_ply {}: {len} {what} for {n} points", path.display())));
        }
    }
    let row = 24 + if rgb.is_some() { 3 } else { 0 } + usize::from(labels.is_some());
    store::check_free_space(path, (n as u64).saturating_mul(row as u64))?;
    store::write_atomically(path, |out| {
        let mut header = format!("ply\nformat binary_little_endian 1.0\ncomment written by contextnet3d\nelement vertex {n}\nproperty double x\nproperty double y\nproperty double z\n");
        if rgb.is_some() {
            header.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
        }
        if labels.is_some() {
            header.push_str("property uchar label\n");
        }
        header.push_str("end_header\n");
        out.write_all(header.as_bytes())?;
        let mut block = Vec::with_capacity(row * 65536);
        for start in (0..n).step_by(65536) {
            block.clear();
            for i in start..(start + 65536).min(n) {
                for value in xyz[i] {
                    block.extend_from_slice(&value.to_le_bytes());
                }
                if let Some(rgb) = rgb {
                    block.extend_from_slice(&rgb[i]);
                }
                if let Some(labels) = labels {
                    block.push(labels[i]);
                }
            }
            out.write_all(&block)?;
        }
        Ok(())
    })
}
