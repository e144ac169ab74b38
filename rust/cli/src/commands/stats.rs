//! `stats PATH`: rooms, points, blocks and points per class, per area, of a
//! raw tree, a collect output or a split output.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use contextnet3d_core::s3dis::{prepare, CLASSES};
use contextnet3d_core::Result;

use super::OnBadLine;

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
    let areas = prepare::stats(&args.path, args.on_bad_line.into(), &mut progress)?;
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
    let totals: Vec<u64> = (0..CLASSES.len()).map(|c| areas.iter().map(|a| a.class_points[c]).sum()).collect();
    let all: u64 = totals.iter().sum::<u64>().max(1);
    println!("\n{} per class:", if has_blocks { "sampled block points" } else { "points" });
    for (name, count) in CLASSES.iter().zip(&totals) {
        println!("  {name:<9} {count:>12} {:>6.2} %", 100.0 * *count as f64 / all as f64);
    }
    Ok(ExitCode::SUCCESS)
}
