//! The loop of a run, for both front ends: RAW and OUT checked, the rooms
//! found, the estimated output checked against the free disk and the
//! largest room against the available memory, OUT locked for the whole run,
//! then every room in turn (each parallel inside, on the pool of
//! [`crate::parallel`], so memory is bounded by the largest room). A room
//! that fails is kept with its error and the run goes on; at the end
//! `manifest.parquet` (for a split) and `report.tsv` are written, each tried
//! even when the other fails. Each room is kept or redone by the resume
//! rules of [`crate::s3dis::prepare`].

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use super::summary::{summarize, Summary};
use super::{inputs, manifest, report, RoomDone, RoomSource, MANIFEST, REPORT};
use crate::blocks::BlockOptions;
use crate::error::{Error, Result};
use crate::s3dis::output_lock::LockedOutput;
use crate::s3dis::prepare::{collect_room, split_room};
use crate::s3dis::run_arguments::{self, Naming};
use crate::s3dis::BadLinePolicy;

/// What every room becomes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Job {
    /// A cached room, `OUT/Area_N/<room>.room`.
    Collect,
    /// A shard of blocks, `OUT/Area_N/<room>.blocks`, and the manifest.
    Split(BlockOptions),
}

impl Job {
    /// `collect` or `split`, as the command lines name it.
    pub fn name(&self) -> &'static str {
        match self {
            Job::Collect => "collect",
            Job::Split(_) => "split",
        }
    }

    /// The block options of a split.
    pub fn block_options(&self) -> Option<&BlockOptions> {
        match self {
            Job::Collect => None,
            Job::Split(options) => Some(options),
        }
    }
}

/// What a run prepares, where, and how.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// S3DIS trees (the dataset folder, one `Area_N` folder, an output of
    /// collect), scene files, folders of them or globs ([`inputs`]).
    pub inputs: Vec<PathBuf>,
    pub out: PathBuf,
    pub job: Job,
    /// Only these area numbers (all when empty).
    pub areas: Vec<u32>,
    /// Lines no repair makes valid: fail the room or skip them.
    pub policy: BadLinePolicy,
    /// When another run holds OUT, wait for it instead of failing at once.
    pub wait_for_lock: bool,
    /// How a refused argument is named: the command line's flags or
    /// Python's keywords.
    pub naming: Naming,
}

/// What a front end shows of a run. `started` and `finished` may stop the
/// run (`Break`, e.g. on Ctrl-C): the rooms finished so far stay, whole,
/// and a rerun of the same command goes on from there.
pub trait Progress {
    /// The rooms found, before the first one starts.
    fn planned(&mut self, _rooms: &[RoomSource]) {}
    /// Another run (`holder`) writes to OUT and this one waits for it.
    fn waiting(&mut self, out: &Path, holder: &str) {
        eprintln!("waiting for the run that is writing to {} ({holder})", out.display());
    }
    /// A room's work begins.
    fn started(&mut self, _source: &RoomSource) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
    /// A room's work ended, with its record or its error.
    fn finished(&mut self, _source: &RoomSource, _result: std::result::Result<&RoomDone, &Error>) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

/// A run that shows nothing.
pub struct Silent;

impl Progress for Silent {}

/// What a run did.
#[derive(Debug)]
pub struct Run {
    /// The rooms done (written, kept or redone), in input order.
    pub done: Vec<RoomDone>,
    /// `Area_N/room` and the error of every room that failed.
    pub failed: Vec<(String, Error)>,
    /// Stopped by the front end before the last room; nothing was written
    /// after the room it stopped at (no report, no manifest).
    pub interrupted: bool,
    /// The manifest or report that could not be written (a read-only or
    /// full OUT), with why. The rooms are done all the same; the files
    /// already under these names are as they were (written atomically).
    pub not_written: Vec<Error>,
    pub summary: Summary,
}

/// `Area_N/room`, as runs name a room.
pub fn room_name(source: &RoomSource) -> String {
    format!("{}/{}", source.area, source.name)
}

/// Runs `options.job` over every room of `options.input`.
///
/// Errors before the first room (bad paths, no rooms, too little disk or
/// memory, OUT locked by another run) are this function's error, and
/// nothing is made then; a room's error is kept in [`Run::failed`], and an
/// error writing the manifest or report in [`Run::not_written`], so that a
/// front end can show it after the rooms that failed.
pub fn run(options: &RunOptions, progress: &mut dyn Progress) -> Result<Run> {
    inputs::check_paths(&options.inputs, &options.out)?;
    let rooms = inputs::find_sources(&options.inputs, &options.areas)?;
    run_arguments::check_disk(&rooms, &options.out, options.job.block_options())?;
    // The loop below holds one room at a time (parallel inside it).
    run_arguments::check_memory(options.naming, &rooms, options.job.block_options(), 1)?;
    let lock = LockedOutput::acquire(&options.out, options.wait_for_lock, &mut |holder| progress.waiting(&options.out, holder))?;
    progress.planned(&rooms);
    let mut run = Run { done: Vec::with_capacity(rooms.len()), failed: Vec::new(), interrupted: false, not_written: Vec::new(), summary: Summary::default() };
    for source in &rooms {
        if progress.started(source).is_break() {
            run.interrupted = true;
            break;
        }
        let result = match &options.job {
            Job::Collect => collect_room(source, &lock, options.policy),
            Job::Split(block_options) => split_room(source, &lock, block_options, options.policy),
        };
        let flow = progress.finished(source, result.as_ref());
        match result {
            Ok(done) => run.done.push(done),
            Err(error) => run.failed.push((room_name(source), error)),
        }
        if flow.is_break() {
            run.interrupted = true;
            break;
        }
    }
    run.summary = summarize(&run.done);
    if run.interrupted {
        return Ok(run);
    }
    if let Job::Split(_) = options.job {
        run.not_written.extend(manifest::write_manifest(&lock.dir().join(MANIFEST), &manifest::manifest(&run.done)).err());
    }
    run.not_written.extend(report::write_report(&lock.dir().join(REPORT), &run.done).err());
    Ok(run)
}
