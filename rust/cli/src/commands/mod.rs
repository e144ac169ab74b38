//! The subcommands and what they share: options, the per-room loop, the
//! summary and the report of repaired or skipped lines.

use std::path::Path;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use contextnet3d_core::s3dis::output_lock::LockedOutput;
use contextnet3d_core::s3dis::prepare::{self, Outcome, RoomDone, RoomSource, Summary};
use contextnet3d_core::s3dis::run_arguments::{self, Naming};
use contextnet3d_core::blocks::BlockOptions;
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
    /// What every run does before its first room, in this order so that
    /// nothing is made when anything is wrong: RAW and OUT checked, the
    /// rooms found, the estimated output checked against the free disk and
    /// the rooms in flight against the available memory (`options` None for
    /// collect), and OUT created and locked.
    fn start(&self, input: &Path, out: &Path, options: Option<&BlockOptions>) -> Result<(Vec<RoomSource>, LockedOutput)> {
        run_arguments::check_paths(input, out)?;
        let rooms = prepare::find_rooms(input, &self.areas)?;
        run_arguments::check_disk(&rooms, out, options)?;
        // The loop below holds one room at a time (parallel inside it).
        run_arguments::check_memory(Naming::Flags, &rooms, options, 1)?;
        let lock = LockedOutput::acquire(out, self.wait_for_lock, &mut |holder| {
            eprintln!("waiting for the run that is writing to {} ({holder})", out.display());
        })?;
        Ok((rooms, lock))
    }

    fn policy(&self) -> BadLinePolicy {
        self.on_bad_line.into()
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

/// Runs `work` over every room with a progress bar; a room that fails is
/// reported and the run goes on with the next one.
fn for_each_room(
    rooms: &[RoomSource],
    quiet: bool,
    mut work: impl FnMut(&RoomSource) -> Result<RoomDone>,
) -> (Vec<RoomDone>, Vec<(String, Error)>) {
    let bar = progress::rooms_bar(rooms.len(), quiet);
    let mut done = Vec::with_capacity(rooms.len());
    let mut failed = Vec::new();
    for source in rooms {
        bar.set_message(format!("{}/{}", source.area, source.name));
        match work(source) {
            Ok(room) => {
                if let Outcome::Redone(why) = &room.outcome {
                    bar.suspend(|| eprintln!("{}/{}: redone ({why})", room.area, room.name));
                }
                done.push(room);
            }
            Err(error) => {
                bar.suspend(|| eprintln!("{}/{}: failed: {error}", source.area, source.name));
                failed.push((format!("{}/{}", source.area, source.name), error));
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    (done, failed)
}

/// Report entries printed at the end of a run (all are in report.tsv).
const SHOWN: usize = 5;

/// The end of a run: report file, summary, failures and the exit code.
/// `written` is the outcome of writing what came before the report (the
/// manifest of a split). A report or manifest that cannot be written (a
/// read-only or full OUT) is an error printed after the summary and the
/// rooms that failed, so that those are never hidden behind it; the files
/// already under their final names stay as they were (written atomically).
fn finish(out: &Path, done: &[RoomDone], failed: &[(String, Error)], what: &str, seconds: f64, written: Result<()>) -> Result<ExitCode> {
    let report_path = out.join(prepare::REPORT);
    let mut not_written: Vec<Error> = written.err().into_iter().collect();
    not_written.extend(prepare::write_report(&report_path, done).err());
    let code = report_and_failures(&report_path, done, failed, what, seconds);
    if not_written.is_empty() {
        return Ok(code);
    }
    for error in &not_written {
        eprintln!("error: {error}");
    }
    eprintln!("the rooms listed above are done in {} but it lacks the files named here; make the folder writable and rerun the same command (finished rooms are kept)", out.display());
    let worst = not_written.iter().chain(failed.iter().map(|(_, e)| e)).map(exit::code).max().unwrap_or(exit::IO);
    Ok(ExitCode::from(worst))
}

/// Prints the summary, the report's first entries and the failed rooms;
/// the exit code they make.
fn report_and_failures(report_path: &Path, done: &[RoomDone], failed: &[(String, Error)], what: &str, seconds: f64) -> ExitCode {
    let Summary { rooms, written, skipped, redone, points, blocks, repaired_lines, skipped_lines } = prepare::summarize(done);
    let blocks_text = if what == "split" { format!(", {blocks} blocks") } else { String::new() };
    println!(
        "{what}: {rooms} rooms ({written} written, {skipped} already done, {redone} redone), \
         {points} points{blocks_text} in {seconds:.1} s"
    );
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
