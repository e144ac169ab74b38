//! `split RAW_OR_ROOMS OUT`: every room cut into blocks, one shard per room
//! (`OUT/Area_N/<room>.blocks`), plus `OUT/manifest.parquet`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::ValueEnum;
use contextnet3d_core::s3dis::{manifest, prepare, BlockOptions, Features, Sampling};
use contextnet3d_core::Result;

use super::{finish, for_each_room, output_folder, RoomSelection};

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
    /// The raw dataset (folder of Area_N), one Area_N folder, or an output of collect.
    input: PathBuf,
    /// Output folder (created; rooms already done with the same parameters are kept).
    out: PathBuf,
    /// Block side in metres.
    #[arg(long, default_value_t = 1.0)]
    block_size: f64,
    /// Grid step in metres (PointNet's released data used 0.5).
    #[arg(long, default_value_t = 1.0)]
    stride: f64,
    /// Points per block.
    #[arg(long, default_value_t = 4096)]
    num_point: usize,
    /// Blocks with fewer points are dropped.
    #[arg(long, default_value_t = 100)]
    min_points: usize,
    #[arg(long, value_enum, default_value = "no-replacement")]
    sampling: SamplingArg,
    #[arg(long, value_enum, default_value = "pointnet")]
    features: FeaturesArg,
    /// Seed of every block's sampling (each block draws from its own stream)
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    rooms: RoomSelection,
}

pub fn run(args: Args, quiet: bool) -> Result<ExitCode> {
    let start = Instant::now();
    let options = BlockOptions {
        block_size: args.block_size,
        stride: args.stride,
        num_point: args.num_point,
        min_points: args.min_points,
        sampling: match args.sampling {
            SamplingArg::NoReplacement => Sampling::NoReplacement,
            SamplingArg::Pointnet => Sampling::PointNet,
        },
        features: match args.features {
            FeaturesArg::Pointnet => Features::PointNet,
            FeaturesArg::Centered => Features::Centered,
        },
        seed: args.seed,
    };
    options.validate()?;
    let rooms = args.rooms.find(&args.input)?;
    let out = output_folder(&args.out)?;
    let policy = args.rooms.policy();
    let (done, failed) = for_each_room(&rooms, quiet, |source| prepare::split_room(source, &out, &options, policy));
    manifest::write_manifest(&out.join(prepare::MANIFEST), &prepare::manifest(&done))?;
    finish(&out, &done, &failed, "split", start.elapsed().as_secs_f64())
}
