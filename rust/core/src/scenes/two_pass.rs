//! [`TwoPassScene`]: a scene of fixed-size binary records (uncompressed
//! LAS, binary PLY without list properties) read in two passes, into
//! columns the caller may allocate.
//!
//! LAS: the first pass over the file finds the minimum corner and the first
//! chunk's colour and label decisions (which decide the columns); the
//! caller then allocates the columns for [`TwoPassScene::shape`] and the
//! second pass over the file fills them. PLY (whose columns the header
//! decides): one pass over the file fills the columns with the unshifted
//! points while finding the minimum, and a pass over the columns in memory
//! shifts them, which costs less than reading the file again. The
//! Python front end allocates them as numpy arrays: numpy asks the kernel
//! for huge pages for large arrays, and fresh memory's page faults are most
//! of a big read otherwise (Rust's allocator gets 4 KiB pages).

use std::path::{Path, PathBuf};

use super::las::{LasLayout, LasStream};
use super::ply::{DirectColumns, PlyStream};
use super::{scene_name, Scene, SceneFormat};
use crate::error::{Error, Result};
use crate::memory;

/// The columns a scene has: how many points, and whether colour and labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SceneShape {
    pub count: usize,
    pub rgb: bool,
    pub labels: bool,
}

/// A scene's columns in memory the caller provides, each `count` long
/// (`rgb` and `labels` present exactly where the shape has them).
#[derive(Debug)]
pub struct ColumnsMut<'a> {
    pub xyz: &'a mut [[f32; 3]],
    pub xy64: &'a mut [[f64; 2]],
    pub rgb: Option<&'a mut [[u8; 3]]>,
    pub labels: Option<&'a mut [u8]>,
}

/// A chunk's columns in memory the caller provides (see
/// [`super::SceneReader::next_chunk`]): points in their own float64
/// coordinates, colour and labels where the shape has them.
#[derive(Debug)]
pub struct ChunkColumnsMut<'a> {
    pub xyz: &'a mut [[f64; 3]],
    pub rgb: Option<&'a mut [[u8; 3]]>,
    pub labels: Option<&'a mut [u8]>,
}

impl ChunkColumnsMut<'_> {
    /// Refuses columns that do not have `shape`'s lengths.
    pub(crate) fn check(&self, shape: SceneShape, path: &Path) -> Result<()> {
        let lengths = [Some(self.xyz.len()), self.rgb.as_ref().map(|c| c.len()), self.labels.as_ref().map(|c| c.len())];
        let wanted = [Some(shape.count), shape.rgb.then_some(shape.count), shape.labels.then_some(shape.count)];
        if lengths != wanted {
            return Err(Error::invalid(format!("{}: chunk columns of lengths {lengths:?} for a chunk of shape {shape:?}", path.display())));
        }
        Ok(())
    }
}

/// What the next chunk of a [`super::SceneReader`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NextChunk {
    /// Every point has been read.
    End,
    /// A chunk of this shape, to be read with `read_chunk_into`.
    Fill(SceneShape),
    /// A chunk this reader builds itself: read it with `read_chunk`.
    Built,
}

enum Source {
    Ply(PlyStream, DirectColumns),
    Las(LasStream, LasLayout),
}

/// A scene file opened (and for LAS, after its first pass).
pub struct TwoPassScene {
    path: PathBuf,
    format: SceneFormat,
    /// LAS: from the first pass; PLY: found while filling.
    offset: Option<[f64; 3]>,
    shape: SceneShape,
    source: Source,
}

impl TwoPassScene {
    /// Opens `path` and makes the first pass. `None` for a file read in one
    /// pass instead (another format, LAZ, PLY with lists or colour to
    /// check, a bad point, no points): [`super::read_scene`] reads it.
    pub fn open(path: &Path) -> Result<Option<TwoPassScene>> {
        use super::records::RecordLayout;
        let (format, source, offset) = match SceneFormat::of_path(path) {
            Some(SceneFormat::Ply) => {
                let stream = PlyStream::open(path)?;
                let Some(columns) = stream.one_pass_columns() else { return Ok(None) };
                (SceneFormat::Ply, Source::Ply(stream, columns), None)
            }
            Some(SceneFormat::Las) => {
                let mut stream = LasStream::open(path)?;
                let Some((layout, offset)) = stream.first_pass()? else { return Ok(None) };
                (SceneFormat::Las, Source::Las(stream, layout), Some(offset))
            }
            _ => return Ok(None),
        };
        let (count, rgb, labels) = match &source {
            Source::Ply(stream, columns) => (stream.len(), columns.has_rgb(), columns.has_labels()),
            Source::Las(stream, layout) => (stream.len(), layout.has_rgb(), layout.has_labels()),
        };
        let Ok(count) = usize::try_from(count) else { return Ok(None) };
        if count == 0 {
            return Ok(None);
        }
        Ok(Some(TwoPassScene { path: path.to_path_buf(), format, offset, shape: SceneShape { count, rgb, labels }, source }))
    }

    pub fn shape(&self) -> SceneShape {
        self.shape
    }

    pub fn format(&self) -> SceneFormat {
        self.format
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The scene's name (the file's stem).
    pub fn name(&self) -> String {
        scene_name(&self.path)
    }

    /// Every point into `out`, shifted by the minimum corner: the corner.
    pub fn fill(mut self, mut out: ColumnsMut<'_>) -> Result<[f64; 3]> {
        let shape = self.shape;
        let lengths = [Some(out.xyz.len()), Some(out.xy64.len()), out.rgb.as_ref().map(|c| c.len()), out.labels.as_ref().map(|c| c.len())];
        let wanted = [Some(shape.count), Some(shape.count), shape.rgb.then_some(shape.count), shape.labels.then_some(shape.count)];
        if lengths != wanted {
            return Err(Error::invalid(format!("{}: columns of lengths {lengths:?} for a scene of shape {shape:?}", self.path.display())));
        }
        match (&mut self.source, self.offset) {
            (Source::Las(stream, layout), Some(offset)) => stream.second_pass(layout, offset, &mut out).map(|()| offset),
            (Source::Ply(stream, columns), _) => match stream.read_in_one_pass(columns, &mut out)? {
                Some(offset) => Ok(offset),
                // A bad point: the general path names it.
                None => match super::ply::read_points(&self.path)?.into_scene(&self.path, self.format) {
                    Err(e) => Err(e),
                    Ok(_) => Err(Error::invalid(format!("{}: the extent of its points was bad on one reading and good on the next; was the file being written?", self.path.display()))),
                },
            },
            (Source::Las(..), None) => Err(Error::invalid(format!("{}: a LAS scene is filled after its first pass", self.path.display()))),
        }
    }

    /// The scene, its columns allocated here.
    pub fn into_scene(self) -> Result<Scene> {
        let SceneShape { count, rgb, labels } = self.shape;
        let per_point = 12 + 16 + if rgb { 3 } else { 0 } + usize::from(labels);
        memory::check_request::<u8>(count.saturating_mul(per_point), || format!("the {count} points of {}", self.path.display()))?;
        // Zeroed memory comes from the allocator untouched (calloc), so its
        // pages are first touched by the parallel pass that fills them.
        let mut xyz = vec![[0f32; 3]; count];
        let mut xy64 = vec![[0f64; 2]; count];
        let mut rgb = rgb.then(|| vec![[0u8; 3]; count]);
        let mut labels = labels.then(|| vec![0u8; count]);
        let (path, format) = (self.path.clone(), self.format);
        let offset = self.fill(ColumnsMut { xyz: &mut xyz, xy64: &mut xy64, rgb: rgb.as_deref_mut(), labels: labels.as_deref_mut() })?;
        Ok(Scene { name: scene_name(&path), offset, xyz, xy64, rgb, labels, source: path, format })
    }
}
