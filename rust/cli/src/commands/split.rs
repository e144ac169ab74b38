//! `split RAW_OR_ROOMS OUT`: every room cut into blocks, one shard per room
//! (`OUT/Area_N/<room>.blocks`), plus `OUT/manifest.parquet`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::ValueEnum;
use contextnet3d_core::s3dis::run_arguments::{self, Naming};
use contextnet3d_core::blocks::{Features, Sampling};
use contextnet3d_core::prepare::run::Job;
use contextnet3d_core::Result;

use super::{finish, RoomSelection};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum SamplingArg {
    /// Distinct points; all points plus evenly spread copies when too few.
    NoReplacement,
    /// PointNet's: with replacement when a block has more than --num-point.
    Pointnet,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum FeaturesArg {
    /// PointNet's 9 channels (x, y centred on the sampled minimum + block/2).
    Pointnet,
    /// The same, x, y centred on the block's centre.
    Centered,
}

/// Cut rooms into training blocks and write a Parquet manifest.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The raw dataset (folder of Area_N), one Area_N folder, an output of
    /// collect, scene files (PLY, LAS/LAZ, PCD, npy, txt), folders of them or
    /// globs; a scene file is prepared as <its folder>/<its stem>.
    #[arg(required = true, num_args = 1..)]
    inputs: Vec<PathBuf>,
    /// Output folder (created; rooms already done with the same parameters are kept).
    out: PathBuf,
    // Numbers are taken wide and signed (and `-0.5` as a value, not a flag),
    // so that run_arguments names a bad one with its range, in the same words
    // as `contextnet3d prepare s3dis`.
    /// Block side in metres.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    block_size: f64,
    /// Grid step in metres (PointNet's released data used 0.5).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    stride: f64,
    /// Points per block.
    #[arg(long, default_value_t = 4096, allow_negative_numbers = true)]
    num_point: i128,
    /// Blocks with fewer points are dropped.
    #[arg(long, default_value_t = 100, allow_negative_numbers = true)]
    min_points: i128,
    #[arg(long, value_enum, default_value = "no-replacement")]
    sampling: SamplingArg,
    #[arg(long, value_enum, default_value = "pointnet")]
    features: FeaturesArg,
    /// Seed of every block's sampling (each block draws from its own stream)
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    seed: i128,
    #[command(flatten)]
    rooms: RoomSelection,
}

pub fn run(args: Args, quiet: bool) -> Result<ExitCode> {
    let start = Instant::now();
    let sampling = match args.sampling {
        SamplingArg::NoReplacement => Sampling::NoReplacement,
        SamplingArg::Pointnet => Sampling::PointNet,
    };
    let features = match args.features {
        FeaturesArg::Pointnet => Features::PointNet,
        FeaturesArg::Centered => Features::Centered,
    };
    let options = run_arguments::block_options(
        Naming::Flags,
        args.block_size,
        args.stride,
        args.num_point,
        args.min_points,
        args.seed,
        sampling,
        features,
    )?;
    let job = Job::Split(options);
    let run = args.rooms.run(args.inputs.clone(), args.out.clone(), job, quiet)?;
    finish(&args.out, &run, &job, start.elapsed().as_secs_f64())
}
