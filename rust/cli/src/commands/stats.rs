//! `stats PATH`: rooms, points, blocks and points per class, per area, of a
//! raw tree, a collect output or a split output. A shard or room that cannot
//! be read is listed on stderr after the totals of the others (exit 1 for
//! damaged data, 3 for a file that cannot be opened).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use contextnet3d_core::s3dis::{prepare, CLASSES};
use contextnet3d_core::s3dis::prepare::NO_LABEL;
use contextnet3d_core::Result;

use super::OnBadLine;
use crate::exit;

/// Count rooms, points, blocks and points per class.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A raw dataset, a collect output or a split output.
    path: PathBuf,
    /// Lines no repair makes valid (raw input only): fail, or skip them.
    #[arg(long, value_enum, default_value = "error")]
    on_bad_line: OnBadLine,
}

pub fn run(args: Args, quiet: bool) -> Result<ExitCode> {
    let quiet = quiet || !std::io::stderr().is_terminal();
    let mut progress = |name: &str| {
        if !quiet {
            eprint!("\r\x1b[2Kreading {name}");
        }
    };
    let stats = prepare::stats(&args.path, args.on_bad_line.into(), &mut progress)?;
    let (totals, s3dis) = (stats.label_totals(), stats.labels_are_s3dis());
    let prepare::Stats { areas, failed, of_shards } = stats;
    if !quiet {
        eprint!("\r\x1b[2K");
    }
    let has_blocks = areas.iter().any(|a| a.blocks.is_some());
    print!("{:<8} {:>6} {:>12}", "area", "rooms", "points");
    if has_blocks {
        print!(" {:>8}", "blocks");
    }
    println!();
    for a in &areas {
        print!("{:<8} {:>6} {:>12}", a.area, a.rooms, a.points);
        if let Some(blocks) = a.blocks {
            print!(" {blocks:>8}");
        }
        println!();
    }
    let all: u64 = totals.iter().sum::<u64>().max(1);
    let points = if has_blocks { "sampled block points" } else { "points" };
    // S3DIS rooms: the 13 classes by name. Scenes: their own label codes (a
    // LAS classification is not S3DIS's), each code that occurs.
    let rows: Vec<(String, u64)> = (0..totals.len())
        .filter(|&l| (s3dis && l < CLASSES.len()) || totals[l] > 0)
        .map(|l| {
            let name = match (l, s3dis) {
                (l, _) if l == usize::from(NO_LABEL) => "unlabelled".to_string(),
                (l, true) if l < CLASSES.len() => CLASSES[l].to_string(),
                (l, _) => format!("label {l}"),
            };
            (name, totals[l])
        })
        .collect();
    println!("\n{points} per {}:", if s3dis { "class" } else { "label" });
    for (name, count) in rows {
        println!("  {name:<10} {count:>12} {:>6.2} %", 100.0 * count as f64 / all as f64);
    }
    if failed.is_empty() {
        return Ok(ExitCode::SUCCESS);
    }
    // The totals above leave these out; each error names its file and what
    // to do (a damaged shard: delete it and rerun split).
    let what = if of_shards { "shards" } else { "rooms" };
    eprintln!("{} {what} could not be read and are not counted above:", failed.len());
    for (name, error) in &failed {
        eprintln!("  {name}: {error}");
    }
    Ok(ExitCode::from(failed.iter().map(|(_, e)| exit::code(e)).max().unwrap_or(exit::DATA)))
}
