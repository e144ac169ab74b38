//! Scenes: the points of any scan, however they were stored.
//!
//! A [`Scene`] is the general form of an S3DIS [`Room`]: float64 points
//! shifted to their minimum corner in float64 and only then cast to float32
//! (so a survey in UTM metres keeps its millimetres), the offset kept to
//! export back to the scan's own coordinates, optional colour and optional
//! per-point labels. [`read_scene`] reads any supported file or an S3DIS room
//! folder; each format has its own module:
//!
//! - [`ply`]: PLY, ascii and binary of either endianness (and [`write_ply`]);
//! - [`las`]: LAS/LAZ 1.0-1.4 (and [`write_las_with_labels`]);
//! - [`pcd`]: PCD, ascii, binary and binary_compressed;
//! - [`npy`]: `.npy` arrays (N×3, N×6 with colour, N×7 with a label);
//! - [`text`]: plain `x y z [r g b [label]]` lines.
//!
//! [`SceneReader`] gives a scan's points a chunk at a time in their original
//! float64 coordinates, for scans larger than memory (see [`reader`]).

pub mod las;
pub mod npy;
pub mod pcd;
pub mod ply;
pub mod reader;
mod records;
pub mod text;
mod two_pass;

pub use las::write_las_with_labels;
pub use ply::write_ply;
pub use reader::SceneReader;
pub use two_pass::{ChunkColumnsMut, ColumnsMut, NextChunk, SceneShape, TwoPassScene};

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::memory;
use crate::s3dis::{self, BadLinePolicy, Room};

/// Where a scene's points came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SceneFormat {
    /// An S3DIS room folder (`<room>/Annotations/<class>_<k>.txt`).
    S3disRoom,
    Ply,
    Las,
    Laz,
    Pcd,
    Npy,
    /// Plain `x y z [r g b [label]]` lines.
    Text,
}

impl SceneFormat {
    /// The name used in Python and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            SceneFormat::S3disRoom => "s3dis",
            SceneFormat::Ply => "ply",
            SceneFormat::Las => "las",
            SceneFormat::Laz => "laz",
            SceneFormat::Pcd => "pcd",
            SceneFormat::Npy => "npy",
            SceneFormat::Text => "text",
        }
    }

    /// The format a path names: a folder is an S3DIS room, a file goes by its
    /// extension (case-insensitive); `None` for anything else.
    pub fn of_path(path: &Path) -> Option<SceneFormat> {
        if path.is_dir() {
            return Some(SceneFormat::S3disRoom);
        }
        let extension = path.extension()?.to_string_lossy().to_ascii_lowercase();
        Some(match extension.as_str() {
            "ply" => SceneFormat::Ply,
            "las" => SceneFormat::Las,
            "laz" => SceneFormat::Laz,
            "pcd" => SceneFormat::Pcd,
            "npy" => SceneFormat::Npy,
            "txt" | "xyz" => SceneFormat::Text,
            _ => return None,
        })
    }
}

/// The extensions [`read_scene`] reads, for messages.
pub const EXTENSIONS: &str = ".ply, .las, .laz, .pcd, .npy, .txt, .xyz (or an S3DIS room folder)";

/// One scene: points shifted so that the minimum corner is the origin.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The file's stem, or the room folder's name.
    pub name: String,
    /// The float64 minimum corner subtracted: original = xyz + offset.
    pub offset: [f64; 3],
    /// Coordinates minus `offset`, shifted in float64 then cast to float32.
    pub xyz: Vec<[f32; 3]>,
    /// x and y minus `offset` in float64: block membership is decided on
    /// these, as PointNet decides it for S3DIS.
    pub xy64: Vec<[f64; 2]>,
    pub rgb: Option<Vec<[u8; 3]>>,
    /// Per-point labels (class indices), where the source has them.
    pub labels: Option<Vec<u8>>,
    pub source: PathBuf,
    pub format: SceneFormat,
}

impl Scene {
    pub fn len(&self) -> usize {
        self.xyz.len()
    }

    pub fn is_empty(&self) -> bool {
        self.xyz.is_empty()
    }

    /// Point `index` in the scan's own coordinates (float64).
    pub fn point64(&self, index: usize) -> [f64; 3] {
        let [x, y] = self.xy64[index];
        [x + self.offset[0], y + self.offset[1], f64::from(self.xyz[index][2]) + self.offset[2]]
    }

    /// A scene from points in their original float64 coordinates: the
    /// minimum corner is found and subtracted in float64, then the shifted
    /// points are cast to float32. A non-finite coordinate, or a scene whose
    /// extent float32 cannot hold, is an error naming `source` and the point.
    pub fn from_points(
        name: String,
        source: PathBuf,
        format: SceneFormat,
        points: &[[f64; 3]],
        rgb: Option<Vec<[u8; 3]>>,
        labels: Option<Vec<u8>>,
    ) -> Result<Scene> {
        if points.is_empty() {
            return Err(Error::Format { path: source, line: None, message: "the file holds no points".into() });
        }
        let count = points.len();
        for (what, len) in [("colours", rgb.as_ref().map(Vec::len)), ("labels", labels.as_ref().map(Vec::len))] {
            if let Some(len) = len.filter(|&len| len != count) {
                return Err(Error::invalid(format!("{}: {len} {what} for {count} points", source.display())));
            }
        }
        // One parallel pass for the corners and finiteness together; the
        // first bad point is searched for only when there is one.
        let Extent { low: offset, high, finite } = Extent::of(points);
        if !finite {
            let index = points.par_iter().position_first(|p| !p.iter().all(|v| v.is_finite())).unwrap_or(0);
            return Err(point_error(&source, index, format!("has a non-finite coordinate {:?}", points[index])));
        }
        // A shifted value is at most its axis's extent: when every extent
        // fits float32, every point does, and the cast pass checks nothing.
        if (0..3).any(|axis| !((high[axis] - offset[axis]) as f32).is_finite()) {
            let shift = |p: &[f64; 3]| [p[0] - offset[0], p[1] - offset[1], p[2] - offset[2]];
            let index = points.par_iter().position_first(|p| !shift(p).iter().all(|v| (*v as f32).is_finite())).unwrap_or(0);
            return Err(point_error(
                &source,
                index,
                format!("lies {:?} from the scene's minimum corner, beyond float32's range; the coordinates are not metres, or the file mixes far-apart scans", shift(&points[index])),
            ));
        }
        let mut xyz = memory::try_with_capacity::<[f32; 3]>(count, || format!("the float32 points of {} ({count} points)", source.display()))?;
        let mut xy64 = memory::try_with_capacity::<[f64; 2]>(count, || format!("the float64 x, y of {} ({count} points)", source.display()))?;
        // rayon's indexed extend writes straight into the reserved capacity.
        rayon::join(
            || xyz.par_extend(points.par_iter().map(|p| [(p[0] - offset[0]) as f32, (p[1] - offset[1]) as f32, (p[2] - offset[2]) as f32])),
            || xy64.par_extend(points.par_iter().map(|p| [p[0] - offset[0], p[1] - offset[1]])),
        );
        Ok(Scene { name, offset, xyz, xy64, rgb, labels, source, format })
    }
}

/// The minimum and maximum corners of points, and whether all are finite.
pub(crate) struct Extent {
    pub(crate) low: [f64; 3],
    pub(crate) high: [f64; 3],
    pub(crate) finite: bool,
}

impl Extent {
    pub(crate) const EMPTY: Extent = Extent { low: [f64::INFINITY; 3], high: [f64::NEG_INFINITY; 3], finite: true };

    fn of(points: &[[f64; 3]]) -> Extent {
        points
            .par_chunks(1 << 16)
            .map(|part| {
                let mut extent = Extent::EMPTY;
                for &p in part {
                    extent.add(p);
                }
                extent
            })
            .reduce(|| Extent::EMPTY, Extent::merge)
    }

    #[inline(always)]
    pub(crate) fn add(&mut self, p: [f64; 3]) {
        self.widen(p);
        self.finite &= p[0].is_finite() & p[1].is_finite() & p[2].is_finite();
    }

    /// Widens the corners to `p`, leaving the finite flag to the caller
    /// (see [`Extent::add`]).
    #[inline(always)]
    pub(crate) fn widen(&mut self, p: [f64; 3]) {
        for (axis, &v) in p.iter().enumerate() {
            // Plain comparisons (one instruction each; f64::min's NaN rule
            // costs several): a NaN may or may not reach the corners, but
            // the finite flag catches it, and corners are used only where
            // every point is finite.
            if v < self.low[axis] {
                self.low[axis] = v;
            }
            if v > self.high[axis] {
                self.high[axis] = v;
            }
        }
    }

    /// The offset a scene of these points shifts by: their minimum, where
    /// every point is finite and every extent fits float32 (a shifted value
    /// is at most its axis's extent); `None` otherwise, and
    /// [`Scene::from_points`] names the bad point.
    pub(crate) fn offset(&self) -> Option<[f64; 3]> {
        let fits = (0..3).all(|axis| ((self.high[axis] - self.low[axis]) as f32).is_finite());
        (self.finite && fits).then_some(self.low)
    }

    fn merge(a: Extent, b: Extent) -> Extent {
        Extent {
            low: std::array::from_fn(|axis| a.low[axis].min(b.low[axis])),
            high: std::array::from_fn(|axis| a.high[axis].max(b.high[axis])),
            finite: a.finite && b.finite,
        }
    }
}

/// Points in a scan's own float64 coordinates, in file order, with their
/// colours and labels where the file has them: a whole file as a reader
/// gives it, or the next part of one ([`SceneReader`]'s chunks).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SceneChunk {
    pub xyz: Vec<[f64; 3]>,
    pub rgb: Option<Vec<[u8; 3]>>,
    pub labels: Option<Vec<u8>>,
}

impl SceneChunk {
    pub fn len(&self) -> usize {
        self.xyz.len()
    }

    pub fn is_empty(&self) -> bool {
        self.xyz.is_empty()
    }

    /// The scene these points make (see [`Scene::from_points`]).
    pub fn into_scene(self, path: &Path, format: SceneFormat) -> Result<Scene> {
        Scene::from_points(scene_name(path), path.to_path_buf(), format, &self.xyz, self.rgb, self.labels)
    }
}

/// An S3DIS room is a scene with colour and labels; its float64 x, y are
/// kept (or made from the float32 points where the room has none).
impl From<Room> for Scene {
    fn from(room: Room) -> Scene {
        let xy64 = if room.xy64.len() == room.xyz.len() {
            room.xy64
        } else {
            room.xyz.iter().map(|p| [f64::from(p[0]), f64::from(p[1])]).collect()
        };
        // The room folder: the parent of the Annotations folder of its files.
        let source = room
            .sources
            .first()
            .and_then(|s| s.path.parent()?.parent().map(Path::to_path_buf))
            .unwrap_or_else(|| PathBuf::from(&room.name));
        Scene {
            name: room.name,
            offset: room.offset,
            xyz: room.xyz,
            xy64,
            rgb: Some(room.rgb),
            labels: Some(room.label),
            source,
            format: SceneFormat::S3disRoom,
        }
    }
}

/// A format error about point `index` (0-based) of a file.
pub(crate) fn point_error(path: &Path, index: usize, what: String) -> Error {
    Error::Format { path: path.to_path_buf(), line: None, message: format!("point {index} {what}") }
}

/// A format error at a byte offset of a binary file (line 0).
pub(crate) fn byte_error(path: &Path, offset: u64, what: impl std::fmt::Display) -> Error {
    Error::Format { path: path.to_path_buf(), line: None, message: format!("at byte offset {offset}: {what}") }
}

/// Labels as class indices: a value outside 0-255 is an error naming the
/// file and the point (the network's classes are uint8).
pub(crate) fn checked_label(path: &Path, index: usize, value: f64) -> Result<u8> {
    if value.fract() == 0.0 && (0.0..=255.0).contains(&value) {
        Ok(value as u8)
    } else {
        Err(point_error(
            path,
            index,
            format!("has label {value}; labels must be whole numbers 0-255 (class indices); remap the classes first"),
        ))
    }
}

/// The first `limit` bytes of a file (fewer when it is shorter): what a
/// header-only look needs, without reading a scan of gigabytes.
pub(crate) fn read_head(path: &Path, limit: u64) -> Result<Vec<u8>> {
    use std::io::Read;
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut head = Vec::new();
    file.take(limit).read_to_end(&mut head).map_err(|e| Error::io(path, e))?;
    Ok(head)
}

/// The points a scene file holds, before reading it (for the memory and disk
/// estimates of a run): from the header where the format has one (LAS/LAZ,
/// PLY, PCD, npy), estimated from the lines of its first 64 KiB for text;
/// `None` for a folder or a file whose header cannot be read (the run's read
/// then reports the file properly).
pub fn point_count(path: &Path) -> Option<u64> {
    match SceneFormat::of_path(path)? {
        SceneFormat::Las | SceneFormat::Laz | SceneFormat::Ply => SceneReader::open(path).ok().map(|r| r.len()),
        SceneFormat::Npy => npy::point_count(path).ok(),
        SceneFormat::Pcd => pcd::point_count(path).ok(),
        SceneFormat::Text => text::estimated_point_count(path).ok(),
        SceneFormat::S3disRoom => None,
    }
}

/// The name of a scene read from `path`: the file's stem or folder's name.
pub(crate) fn scene_name(path: &Path) -> String {
    let stem = if path.is_dir() { path.file_name() } else { path.file_stem() };
    stem.map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// Reads a scene: an S3DIS room folder, or a file of a format its extension
/// names (see [`EXTENSIONS`]).
pub fn read_scene(path: &Path) -> Result<Scene> {
    let format = SceneFormat::of_path(path).ok_or_else(|| {
        if !path.exists() {
            Error::io(path, std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder"))
        } else {
            Error::invalid(format!("{}: not a scene format contextnet3d reads; it reads {EXTENSIONS}", path.display()))
        }
    })?;
    match format {
        SceneFormat::S3disRoom => {
            let mut scene = Scene::from(s3dis::load_room(path, BadLinePolicy::Error)?);
            scene.source = path.to_path_buf();
            Ok(scene)
        }
        SceneFormat::Ply | SceneFormat::Las => match TwoPassScene::open(path)? {
            Some(two_pass) => two_pass.into_scene(),
            None => if format == SceneFormat::Ply { ply::read_points(path) } else { las::read_points(path) }?.into_scene(path, format),
        },
        SceneFormat::Laz => las::read_points(path)?.into_scene(path, format),
        SceneFormat::Pcd => pcd::read_points(path)?.into_scene(path, format),
        SceneFormat::Npy => npy::read_points(path)?.into_scene(path, format),
        SceneFormat::Text => text::read_points(path)?.into_scene(path, format),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_file(name: &str, bytes: &[u8]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("contextnet3d-scenes-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    }

    /// A float64 (N, 3) `.npy` as numpy.save writes it (version 1).
    fn npy_f64(points: &[[f64; 3]]) -> Vec<u8> {
        let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, 3), }}", points.len());
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
        bytes.extend_from_slice(header.as_bytes());
        for value in points.iter().flatten() {
            bytes.extend_from_slice(&value.to_le_bytes());
        }
        bytes
    }

    #[test]
    fn point_counts_come_from_the_headers_and_text_is_estimated_from_its_lines() {
        // npy: the shape, whatever the data size (a binary npy is ~24 bytes a
        // point, which a size-based guess at text's ~30 took for fewer).
        let points: Vec<[f64; 3]> = (0..5000).map(|i| [i as f64, 0.5, 1.0]).collect();
        assert_eq!(point_count(&temp_file("count.npy", &npy_f64(&points))), Some(5000));
        // PCD: the POINTS line.
        let mut pcd = b"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 700\nHEIGHT 1\nPOINTS 700\nDATA binary\n".to_vec();
        pcd.resize(pcd.len() + 700 * 12, 0);
        assert_eq!(point_count(&temp_file("count.pcd", &pcd)), Some(700));
        // Text: exact when the file fits the sample, within 2 % past it
        // (lines of varied length, a comment header).
        let mut text = String::from("// x y z r g b\n");
        let mut exact = 0u64;
        while text.len() < 50_000 {
            text.push_str(&format!("{:.3} 2.5 {:.4} 10 20 30\n", exact as f64 * 0.37, exact as f64 * 1.1));
            exact += 1;
        }
        assert_eq!(point_count(&temp_file("short.txt", text.as_bytes())), Some(exact));
        let mut long = String::from("// x y z r g b\n");
        let mut lines = 0u64;
        while long.len() < 3_000_000 {
            // A survey's lines: coordinates of one magnitude, colours of 1-3 digits.
            long.push_str(&format!("{:.3} {:.3} {:.3} {} 20 30\n", 500_000.0 + lines as f64 * 0.013, 7.25, (lines % 977) as f64 * 0.3, lines % 256));
            lines += 1;
        }
        let estimate = point_count(&temp_file("long.txt", long.as_bytes())).unwrap();
        assert!((estimate as f64 - lines as f64).abs() < 0.02 * lines as f64, "{estimate} for {lines}");
        // A folder or an unreadable header: no count (the read reports it).
        assert_eq!(point_count(&temp_file("bad.npy", b"not numpy")), None);
    }

    #[test]
    fn a_utm_sized_offset_keeps_millimetres() {
        let points = [[500_000.0, 5_000_000.0, 100.0], [500_123.456, 5_000_789.012, 135.793], [500_999.999, 5_000_000.001, 100.0]];
        let path = temp_file("utm.npy", &npy_f64(&points));
        let scene = read_scene(&path).unwrap();
        assert_eq!(scene.offset, [500_000.0, 5_000_000.0, 100.0]);
        assert_eq!((scene.format, scene.name.as_str(), scene.len()), (SceneFormat::Npy, "utm", 3));
        for (i, original) in points.iter().enumerate() {
            let back = scene.point64(i);
            for axis in 0..3 {
                // float32 of values below 1000 m: spacing 6e-5 m, far below 1 mm.
                assert!((back[axis] - original[axis]).abs() < 1e-4, "{back:?} vs {original:?}");
                let single = f64::from(scene.xyz[i][axis]) + scene.offset[axis];
                assert!((single - original[axis]).abs() < 1e-4, "{single} vs {}", original[axis]);
            }
            // x, y in float64 are exact differences.
            assert_eq!(scene.xy64[i], [original[0] - 500_000.0, original[1] - 5_000_000.0]);
        }
        assert!(scene.rgb.is_none() && scene.labels.is_none());
    }

    #[test]
    fn a_truncated_npy_names_the_file_and_what_is_missing() {
        let mut bytes = npy_f64(&[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        bytes.truncate(bytes.len() - 5);
        let path = temp_file("short.npy", &bytes);
        let err = read_scene(&path).unwrap_err();
        let Error::Format { path: named, message, .. } = &err else { panic!("{err:?}") };
        assert_eq!(named, &path);
        assert!(message.contains("ends early") && message.contains("48 bytes"), "{message}");
    }

    #[test]
    fn a_binary_ply_of_many_blocks_reads_as_the_general_path_does() {
        // 28-byte rows: about 150,000 to a 4 MiB block, so three blocks.
        let n = 400_003;
        let xyz: Vec<[f64; 3]> = (0..n).map(|i| [300_000.0 + (i % 977) as f64 * 0.37, 4_000_000.0 + (i % 1013) as f64 * 0.29, 20.0 + (i % 89) as f64 * 0.011]).collect();
        let rgb: Vec<[u8; 3]> = (0..n).map(|i| [(i % 251) as u8, (i % 241) as u8, (i % 239) as u8]).collect();
        let labels: Vec<u8> = (0..n).map(|i| (i % 13) as u8).collect();
        let path = temp_file("blocks.ply", b"");
        write_ply(&path, &xyz, Some(&rgb), Some(&labels)).unwrap();
        let two_pass = read_scene(&path).unwrap();
        let general = ply::read_points(&path).unwrap().into_scene(&path, SceneFormat::Ply).unwrap();
        assert_eq!(two_pass.offset, general.offset);
        assert_eq!(two_pass.xyz, general.xyz);
        assert_eq!(two_pass.xy64, general.xy64);
        assert_eq!(two_pass.rgb, general.rgb);
        assert_eq!(two_pass.labels, general.labels);
        assert_eq!((two_pass.name.as_str(), two_pass.format, two_pass.len()), ("blocks", SceneFormat::Ply, n));
        assert_eq!(general.rgb.as_deref(), Some(&rgb[..]));
        assert_eq!(general.labels.as_deref(), Some(&labels[..]));
        // Chunks that do not fall on block boundaries, into given columns.
        let mut reader = SceneReader::open(&path).unwrap();
        let mut read = Vec::new();
        while let NextChunk::Fill(shape) = reader.next_chunk(150_001).unwrap() {
            let (mut x, mut c, mut l) = (vec![[0.0; 3]; shape.count], vec![[0; 3]; shape.count], vec![0; shape.count]);
            reader.read_chunk_into(ChunkColumnsMut { xyz: &mut x, rgb: Some(&mut c), labels: Some(&mut l) }).unwrap();
            assert_eq!((&c[..], &l[..]), (&rgb[read.len()..read.len() + shape.count], &labels[read.len()..read.len() + shape.count]));
            read.extend(x);
        }
        assert_eq!(read, xyz);
    }

    #[test]
    fn an_unknown_extension_lists_the_formats_read() {
        let path = temp_file("scan.e57", b"x");
        let text = read_scene(&path).unwrap_err().to_string();
        assert!(text.contains("scan.e57") && text.contains(".ply") && text.contains(".las"), "{text}");
    }

    #[test]
    fn a_room_becomes_a_scene_with_its_colours_labels_and_float64_xy() {
        let room = Room {
            name: "office_1".into(),
            xyz: vec![[0.0, 0.0, 0.0], [1.5, 2.0, 3.0]],
            offset: [10.0, 20.0, 30.0],
            rgb: vec![[1, 2, 3], [4, 5, 6]],
            label: vec![2, 12],
            xy64: vec![[0.0, 0.0], [1.5, 2.0]],
            ..Room::default()
        };
        let scene = Scene::from(room);
        assert_eq!((scene.name.as_str(), scene.format), ("office_1", SceneFormat::S3disRoom));
        assert_eq!(scene.labels.as_deref(), Some(&[2u8, 12][..]));
        assert_eq!(scene.rgb.as_deref(), Some(&[[1u8, 2, 3], [4, 5, 6]][..]));
        assert_eq!(scene.point64(1), [11.5, 22.0, 33.0]);
    }
}
