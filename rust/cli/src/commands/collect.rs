//! `collect RAW OUT`: every raw room parsed once and cached as
//! `OUT/Area_N/<room>.room`, a binary file numpy can memory-map.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use contextnet3d_core::s3dis::prepare;
use contextnet3d_core::Result;

use super::{finish, for_each_room, RoomSelection};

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
    let (rooms, out) = args.rooms.start(&args.raw, &args.out, None)?;
    let policy = args.rooms.policy();
    let (done, failed) = for_each_room(&rooms, quiet, |source| prepare::collect_room(source, &out, policy));
    finish(out.dir(), &done, &failed, "collect", start.elapsed().as_secs_f64(), Ok(()))
}
