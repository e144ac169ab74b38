//! The subcommands and what they share: options, the progress of the
//! core's loop over rooms ([`contextnet3d_core::prepare::run`]) and the end
//! of a run (summary, failures, exit code).

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use contextnet3d_core::prepare::run::{self as prepare_run, Job, Progress, Run, RunOptions};
use contextnet3d_core::prepare::{Outcome, RoomDone, RoomSource, REPORT};
use contextnet3d_core::s3dis::run_arguments::{self, Naming};
use contextnet3d_core::s3dis::{Action, BadLinePolicy};
use contextnet3d_core::{parallel, Error, Result};

use crate::{exit, progress};

mod collect;
mod split;
mod stats;

/// Prepare S3DIS (Stanford3dDataset_v1.2_Aligned_Version) for training: raw
/// rooms to cached rooms, PointNet-style blocks and a Parquet manifest.
#[derive(Debug, Parser)]
#[command(name = "contextnet3d-blocks", version, about, long_about = None)]
pub struct Cli {
    /// Worker threads (default: CONTEXTNET3D_NUM_THREADS, else every core).
    #[arg(long, global = true, allow_negative_numbers = true)]
    threads: Option<i128>,
    /// No progress bar.
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    Collect(collect::Args),
    Split(split::Args),
    Stats(stats::Args),
}

/// What to do with a line that no repair makes valid.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum OnBadLine {
    /// Fail the room, naming the file and line (other rooms go on).
    Error,
    /// Drop the line and list it in report.tsv.
    Skip,
}

/// Which rooms to read and what to do with bad lines: shared by `collect`
/// and `split`.
#[derive(Debug, clap::Args)]
struct RoomSelection {
    /// Only these areas, e.g. 1,2,5.
    #[arg(long, value_delimiter = ',')]
    areas: Vec<u32>,
    /// Lines no repair makes valid: fail the room, or skip them.
    #[arg(long, value_enum, default_value = "error")]
    on_bad_line: OnBadLine,
    /// When another run is writing to OUT, wait for it to end (default: exit at once, naming it).
    #[arg(long)]
    wait_for_lock: bool,
}

impl RoomSelection {
    /// The core's run over the rooms of `input` into `out`, with a progress
    /// bar: it checks RAW and OUT, finds the rooms, checks the estimated
    /// output against the free disk and the largest room against the
    /// available memory, and locks OUT before the first room, so that
    /// nothing is made when anything is wrong.
    fn run(&self, inputs: Vec<PathBuf>, out: PathBuf, job: Job, quiet: bool) -> Result<Run> {
        let options = RunOptions {
            inputs,
            out,
            job,
            areas: self.areas.clone(),
            policy: self.on_bad_line.into(),
            wait_for_lock: self.wait_for_lock,
            naming: Naming::Flags,
        };
        let mut bar = RoomsBar { bar: None, quiet };
        let run = prepare_run::run(&options, &mut bar);
        if let Some(bar) = bar.bar {
            bar.finish_and_clear();
        }
        run
    }
}

/// The progress of a run as an indicatif bar; a redone or failed room is
/// printed above it as it happens.
struct RoomsBar {
    bar: Option<indicatif::ProgressBar>,
    quiet: bool,
}

impl Progress for RoomsBar {
    fn planned(&mut self, rooms: &[RoomSource]) {
        self.bar = Some(progress::rooms_bar(rooms.len(), self.quiet));
    }

    fn started(&mut self, source: &RoomSource) -> ControlFlow<()> {
        if let Some(bar) = &self.bar {
            bar.set_message(prepare_run::room_name(source));
        }
        ControlFlow::Continue(())
    }

    fn finished(&mut self, source: &RoomSource, result: std::result::Result<&RoomDone, &Error>) -> ControlFlow<()> {
        let Some(bar) = &self.bar else { return ControlFlow::Continue(()) };
        let name = prepare_run::room_name(source);
        match result {
            Ok(RoomDone { outcome: Outcome::Redone(why), .. }) => bar.suspend(|| eprintln!("{name}: redone ({why})")),
            Ok(_) => {}
            Err(error) => bar.suspend(|| eprintln!("{name}: failed: {error}")),
        }
        bar.inc(1);
        ControlFlow::Continue(())
    }
}

impl From<OnBadLine> for BadLinePolicy {
    fn from(value: OnBadLine) -> Self {
        match value {
            OnBadLine::Error => BadLinePolicy::Error,
            OnBadLine::Skip => BadLinePolicy::Skip,
        }
    }
}

pub fn run(cli: Cli) -> Result<ExitCode> {
    match cli.threads {
        Some(threads) => parallel::set_num_threads(run_arguments::threads(Naming::Flags, threads)?)?,
        None => run_arguments::threads_from_environment()?,
    }
    match cli.command {
        Command::Collect(args) => collect::run(args, cli.quiet),
        Command::Split(args) => split::run(args, cli.quiet),
        Command::Stats(args) => stats::run(args, cli.quiet),
    }
}

/// Report entries printed at the end of a run (all are in report.tsv).
const SHOWN: usize = 5;

/// The end of a run (the core has written its manifest and report, or
/// said why not): summary, failures and the exit code. A report or manifest
/// that could not be written (a read-only or full OUT) is an error printed
/// after the summary and the rooms that failed, so that those are never
/// hidden behind it; the files already under their final names stay as they
/// were (written atomically).
fn finish(out: &Path, run: &Run, job: &Job, seconds: f64) -> Result<ExitCode> {
    let code = report_and_failures(out, run, job, seconds);
    if run.not_written.is_empty() {
        return Ok(code);
    }
    for error in &run.not_written {
        eprintln!("error: {error}");
    }
    eprintln!("the rooms listed above are done in {} but it lacks the files named here; make the folder writable and rerun the same command (finished rooms are kept)", out.display());
    let worst = run.not_written.iter().chain(run.failed.iter().map(|(_, e)| e)).map(exit::code).max().unwrap_or(exit::IO);
    Ok(ExitCode::from(worst))
}

/// Prints the summary, the report's first entries and the failed rooms;
/// the exit code they make.
fn report_and_failures(out: &Path, run: &Run, job: &Job, seconds: f64) -> ExitCode {
    let (done, failed) = (&run.done, &run.failed);
    let report_path = out.join(REPORT);
    let (repaired_lines, skipped_lines) = (run.summary.repaired_lines, run.summary.skipped_lines);
    println!("{}: {} in {seconds:.1} s", job.name(), run.summary.line(matches!(job, Job::Split(_))));
    if repaired_lines + skipped_lines > 0 {
        println!("{repaired_lines} lines repaired, {skipped_lines} skipped; every one is listed in {}", report_path.display());
        for entry in done.iter().flat_map(|room| &room.report).take(SHOWN) {
            let verb = if entry.action == Action::Repaired { "repaired" } else { "skipped" };
            // Line 0 is an entry about a whole file (one passed over): no line to name.
            let at = if entry.line > 0 { format!(":{}", entry.line) } else { String::new() };
            println!("  {}{at}: {verb}: {} ({})", entry.file.display(), entry.text, entry.detail);
        }
        if repaired_lines + skipped_lines > SHOWN {
            println!("  ... and {} more", repaired_lines + skipped_lines - SHOWN);
        }
    }
    if failed.is_empty() {
        return ExitCode::SUCCESS;
    }
    eprintln!("{} rooms failed:", failed.len());
    for (room, error) in failed {
        eprintln!("  {room}: {error}");
    }
    let code = failed.iter().map(|(_, e)| exit::code(e)).max().unwrap_or(exit::DATA);
    // The hint is for bad lines only, not for a damaged prepared file (no line).
    let bad_lines = failed.iter().any(|(_, e)| matches!(e, Error::Format { line: Some(_), .. }));
    if code == exit::DATA && bad_lines {
        eprintln!("rerun with --on-bad-line skip to drop lines that cannot be repaired (finished rooms are kept)");
    }
    ExitCode::from(code)
}
