//! One preparation loop for both front ends (`contextnet3d-blocks` and
//! `contextnet3d.s3dis.prepare` / `contextnet3d prepare s3dis`): what to
//! prepare, the loop over rooms with its lock and resume decisions, the
//! manifest, `report.tsv` and the summary. The front ends parse arguments
//! and show progress ([`run::Progress`]); nothing else.
//!
//! - [`inputs`]: what to prepare (the rooms under the inputs given);
//! - [`run`]: the loop (checks, lock, each room's work, failures kept per room);
//! - [`manifest`]: one row per block, `manifest.parquet`;
//! - [`report`]: `report.tsv`;
//! - [`summary`]: the totals and the summary line.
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

/// A room to prepare: a raw folder (`Area_N/<room>/Annotations`) or a cached
/// room file (`Area_N/<room>.room`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RoomSource {
    pub area: String,
    pub name: String,
    pub path: PathBuf,
    pub cached: bool,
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
        }
    }

    pub(crate) fn with_blocks(self, origins: Vec<[f64; 2]>, counts: Vec<i64>) -> Self {
        RoomDone { origins, counts, ..self }
    }
}

