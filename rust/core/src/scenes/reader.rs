//! [`SceneReader`]: a scan's points a chunk at a time, in file order and in
//! the scan's own float64 coordinates, for scans larger than memory.
//!
//! LAS/LAZ and PLY stream natively: only the chunk asked for is decoded and
//! held (for LAZ, the codec's chunk as well). PCD, `.npy`, text and S3DIS
//! rooms are read whole and then handed out in slices: their readers hold the
//! file in memory anyway, and these formats rarely hold scans of that size.

use std::path::{Path, PathBuf};

use super::las::LasStream;
use super::ply::PlyStream;
use super::{npy, pcd, read_scene, text, ChunkColumnsMut, NextChunk, SceneChunk, SceneFormat};
use crate::error::{Error, Result};

// One per open file: the streams' hundreds of bytes of decoder state cost nothing.
#[allow(clippy::large_enum_variant)]
enum Source {
    Las(LasStream),
    Ply(PlyStream),
    /// A whole file read, and the index of the next point to hand out.
    Whole(SceneChunk, usize),
}

/// Reads a scene's points a chunk at a time.
pub struct SceneReader {
    path: PathBuf,
    format: SceneFormat,
    len: u64,
    source: Source,
}

impl SceneReader {
    /// Opens `path` (any format [`super::read_scene`] reads).
    pub fn open(path: &Path) -> Result<SceneReader> {
        let format = SceneFormat::of_path(path).ok_or_else(|| {
            Error::invalid(format!("{}: not a scene format contextnet3d reads; it reads {}", path.display(), super::EXTENSIONS))
        })?;
        let source = match format {
            SceneFormat::Las | SceneFormat::Laz => Source::Las(LasStream::open(path)?),
            SceneFormat::Ply => Source::Ply(PlyStream::open(path)?),
            SceneFormat::Pcd => Source::Whole(pcd::read_points(path)?, 0),
            SceneFormat::Npy => Source::Whole(npy::read_points(path)?, 0),
            SceneFormat::Text => Source::Whole(text::read_points(path)?, 0),
            SceneFormat::S3disRoom => {
                let scene = read_scene(path)?;
                let xyz = (0..scene.len()).map(|i| scene.point64(i)).collect();
                Source::Whole(SceneChunk { xyz, rgb: scene.rgb, labels: scene.labels }, 0)
            }
        };
        let len = match &source {
            Source::Las(stream) => stream.len(),
            Source::Ply(stream) => stream.len(),
            Source::Whole(chunk, _) => chunk.len() as u64,
        };
        Ok(SceneReader { path: path.to_path_buf(), format, len, source })
    }

    /// Points in the scene.
    pub fn len(&self) -> u64 {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn format(&self) -> SceneFormat {
        self.format
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The (minimum, maximum) corners in the scan's own float64 coordinates:
    /// from the header for LAS/LAZ, else by one pass over the points (for
    /// PLY a second reading of the file, which leaves this reader's place
    /// unchanged).
    pub fn bounds(&self) -> Result<([f64; 3], [f64; 3])> {
        match &self.source {
            Source::Las(stream) => Ok(stream.bounds()),
            Source::Whole(chunk, _) => Ok(bounds_of(&chunk.xyz, [f64::INFINITY; 3], [f64::NEG_INFINITY; 3])),
            Source::Ply(_) => {
                let mut stream = PlyStream::open(&self.path)?;
                let (mut low, mut high) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
                while let Some(chunk) = stream.read_chunk(1 << 20)? {
                    (low, high) = bounds_of(&chunk.xyz, low, high);
                }
                Ok((low, high))
            }
        }
    }

    /// What the next chunk of at most `max_points` is: for uncompressed
    /// LAS and fixed-size binary PLY, a shape whose columns the caller
    /// allocates and [`SceneReader::read_chunk_into`] fills (Python gives
    /// numpy's memory); for other sources, `Built` ([`SceneReader::read_chunk`]).
    pub fn next_chunk(&mut self, max_points: usize) -> Result<NextChunk> {
        if max_points == 0 {
            return Err(Error::invalid("next_chunk: max_points must be at least 1"));
        }
        match &mut self.source {
            Source::Las(stream) => stream.next_chunk(max_points),
            Source::Ply(stream) => Ok(stream.next_chunk(max_points)),
            Source::Whole(..) => Ok(NextChunk::Built),
        }
    }

    /// Reads the next chunk into `out`, whose lengths are those of the
    /// shape [`SceneReader::next_chunk`] gave.
    pub fn read_chunk_into(&mut self, mut out: ChunkColumnsMut<'_>) -> Result<()> {
        match &mut self.source {
            Source::Las(stream) => stream.read_chunk_into(&mut out),
            Source::Ply(stream) => stream.read_chunk_into(&mut out),
            Source::Whole(..) => Err(Error::invalid(format!("{}: this reader builds its chunks; use read_chunk", self.path.display()))),
        }
    }

    /// The next `max_points` points (fewer at the end) in file order, or
    /// `None` once every point has been read.
    pub fn read_chunk(&mut self, max_points: usize) -> Result<Option<SceneChunk>> {
        if max_points == 0 {
            return Err(Error::invalid("read_chunk: max_points must be at least 1"));
        }
        match &mut self.source {
            Source::Las(stream) => stream.read_chunk(max_points),
            Source::Ply(stream) => stream.read_chunk(max_points),
            Source::Whole(chunk, next) => {
                if *next >= chunk.len() {
                    return Ok(None);
                }
                let end = (*next + max_points).min(chunk.len());
                let range = *next..end;
                *next = end;
                Ok(Some(SceneChunk {
                    xyz: chunk.xyz[range.clone()].to_vec(),
                    rgb: chunk.rgb.as_ref().map(|rgb| rgb[range.clone()].to_vec()),
                    labels: chunk.labels.as_ref().map(|labels| labels[range].to_vec()),
                }))
            }
        }
    }
}

fn bounds_of(points: &[[f64; 3]], mut low: [f64; 3], mut high: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    for point in points {
        for axis in 0..3 {
            low[axis] = low[axis].min(point[axis]);
            high[axis] = high[axis].max(point[axis]);
        }
    }
    (low, high)
}
