//! One preparation loop for both front ends (`contextnet3d-blocks` and
//! `contextnet3d.s3dis.prepare` / `contextnet3d prepare s3dis`): what to
//! prepare, the loop over rooms with its lock and resume decisions, the
//! manifest, `report.tsv` and the summary. The front ends parse arguments
//! and show progress ([`run::Progress`]); nothing else.
//!
//! - [`inputs`] finds what to prepare: the rooms under the inputs given
//!   (S3DIS trees, scene files, folders of them, globs);
//! - [`run`] is the loop (checks, lock, each room's work, failures kept per room);
//! - [`manifest`] writes one row per block to `manifest.parquet`;
//! - [`report`] writes `report.tsv`;
//! - [`summary`] makes the totals and the summary line.
//!
//! Each room's own work (reading, resume decision, blocks, files) is
//! [`crate::s3dis::prepare`]'s.

use std::path::PathBuf;

use crate::s3dis::ReportEntry;

pub mod inputs;
pub mod manifest;
pub mod report;
#[cfg(feature = "parquet")]
pub mod run;
pub mod summary;

pub const MANIFEST: &str = "manifest.parquet";
pub const REPORT: &str = "report.tsv";

/// What a room to prepare is read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceKind {
    /// An S3DIS room folder (`Area_N/<room>/Annotations/*.txt`).
    RawRoom,
    /// A room cached by `collect` (`Area_N/<room>.room`).
    CachedRoom,
    /// A scene file the core's readers take (PLY, LAS/LAZ, PCD, npy, text).
    SceneFile,
}

/// A room to prepare: an S3DIS room (raw folder or cached file) or a scene
/// file, under the area and name its output takes (`OUT/<area>/<name>.*`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RoomSource {
    pub area: String,
    pub name: String,
    pub path: PathBuf,
    pub kind: SourceKind,
}

impl RoomSource {
    /// Whether this is a room cached by `collect`.
    pub fn is_cached(&self) -> bool {
        self.kind == SourceKind::CachedRoom
    }
}

/// What a run did with a room.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Made from scratch.
    Written,
    /// Already complete with the same parameters; left as it was.
    Skipped,
    /// Made again because the existing output was damaged or stale (why).
    Redone(String),
}

/// The result of preparing one room.
#[derive(Debug, Clone)]
pub struct RoomDone {
    pub area: String,
    pub name: String,
    pub outcome: Outcome,
    /// The output file, relative to the output folder.
    pub output: PathBuf,
    pub points: u64,
    /// Block origins and point counts (empty for `collect`).
    pub origins: Vec<[f64; 2]>,
    pub counts: Vec<i64>,
    pub report: Vec<ReportEntry>,
    /// It came from a scene file (not an S3DIS room): the summary counts scenes.
    pub scene: bool,
}

impl RoomDone {
    /// The record of one room; block origins and counts are added by `split`.
    pub(crate) fn new(source: &RoomSource, outcome: Outcome, output: PathBuf, points: u64, report: Vec<ReportEntry>) -> Self {
        RoomDone {
            area: source.area.clone(),
            name: source.name.clone(),
            outcome,
            output,
            points,
            origins: Vec::new(),
            counts: Vec::new(),
            report,
            scene: source.kind == SourceKind::SceneFile,
        }
    }

    pub(crate) fn with_blocks(self, origins: Vec<[f64; 2]>, counts: Vec<i64>) -> Self {
        RoomDone { origins, counts, ..self }
    }
}

