//! `collect RAW OUT`: every raw room parsed once and cached as
//! `OUT/Area_N/<room>.room`, a binary file numpy can memory-map.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use contextnet3d_core::prepare::run::Job;
use contextnet3d_core::Result;

use super::{finish, RoomSelection};

/// Parse raw rooms once into memory-mappable room files.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The raw dataset (folder of Area_N), or one Area_N folder.
    raw: PathBuf,
    /// Output folder (created; rooms already there are kept).
    out: PathBuf,
    #[command(flatten)]
    rooms: RoomSelection,
}

pub fn run(args: Args, quiet: bool) -> Result<ExitCode> {
    let start = Instant::now();
    let run = args.rooms.run(vec![args.raw.clone()], args.out.clone(), Job::Collect, quiet)?;
    finish(&args.out, &run, &Job::Collect, start.elapsed().as_secs_f64())
}
