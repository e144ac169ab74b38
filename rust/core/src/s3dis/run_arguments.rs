//! The checks both command lines (`contextnet3d-blocks` and `contextnet3d
//! prepare s3dis`) and Python's `prepare` / `collect` make before any work,
//! in one place so that they say the same words: numbers in range, RAW a
//! folder of rooms (not a file, not one room), OUT a folder, and an output
//! that fits on the disk.

use std::path::Path;

use crate::blocks::{BlockOptions, CHANNELS};
use super::prepare::{self, RoomSource};
use super::{inputs, store};
use crate::error::{Error, Result};

/// Points per block at most: a block row is 45 bytes a point, so this is
/// 47 MB a block (PointNet uses 4096).
pub const MAX_NUM_POINT: usize = 1 << 20;
/// More than any 1 m block of S3DIS holds (about 10^6 points).
pub const MAX_MIN_POINTS: usize = 100_000_000;
/// Block sides between a millimetre (S3DIS's precision) and a kilometre.
pub const MIN_BLOCK_SIZE: f64 = 0.001;
pub const MAX_BLOCK_SIZE: f64 = 1000.0;
/// Blocks overlapping along an axis at most (`block_size / stride`): each
/// point is written into up to its square of blocks, so a tiny stride makes
/// the output explode (PointNet's 1 m / 0.5 m is 2).
pub const MAX_OVERLAP: f64 = 16.0;
/// Bytes of one sampled point in a shard: 9 float32 features, a label, an index.
const SHARD_BYTES_PER_POINT: u64 = (CHANNELS * 4 + 1 + 8) as u64;
/// Bytes of one point in a `.room` file: xyz float32, rgb, label.
const ROOM_BYTES_PER_POINT: u64 = 12 + 3 + 1;
/// Bytes of one line of an S3DIS annotation file, on average (30.8 over the
/// sample rooms: `-15.609 39.505 2.145 71 64 54`).
const RAW_BYTES_PER_POINT: u64 = 30;
/// Points in a 1 m block of S3DIS before sampling, about: the two sample
/// rooms of shared/data (429,431 points) make 120 blocks at 1 m / 0.5 m,
/// 14,300 points a block; with it the estimate of their shards is 21 MB,
/// against 22 MB written.
const POINTS_PER_SQUARE_METRE: f64 = 15_000.0;

/// How the checked values are named in messages: the command lines' flags
/// (`--num-point`) or Python's keywords (`num_point`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Naming {
    Flags,
    Keywords,
}

impl Naming {
    fn name(self, key: &str) -> String {
        match self {
            Naming::Flags => format!("--{}", key.replace('_', "-")),
            Naming::Keywords => key.to_string(),
        }
    }
}

fn count(naming: Naming, key: &str, value: i128, min: usize, max: usize) -> Result<usize> {
    if value < min as i128 || value > max as i128 {
        return Err(Error::invalid(format!("{} must be a whole number from {min} to {max}, got {value}", naming.name(key))));
    }
    Ok(value as usize)
}

/// Checks the block parameters of a run and returns them as options; the
/// integers come in wide so that a negative or huge number is named, not
/// wrapped.
#[allow(clippy::too_many_arguments)]
pub fn block_options(
    naming: Naming,
    block_size: f64,
    stride: f64,
    num_point: i128,
    min_points: i128,
    seed: i128,
    sampling: crate::blocks::Sampling,
    features: crate::blocks::Features,
) -> Result<BlockOptions> {
    for (key, value) in [("block_size", block_size), ("stride", stride)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(Error::invalid(format!("{} must be a number of metres > 0, got {value}", naming.name(key))));
        }
    }
    if !(MIN_BLOCK_SIZE..=MAX_BLOCK_SIZE).contains(&block_size) {
        return Err(Error::invalid(format!(
            "{} must be from {MIN_BLOCK_SIZE} to {MAX_BLOCK_SIZE} metres, got {block_size}",
            naming.name("block_size")
        )));
    }
    if block_size / stride > MAX_OVERLAP {
        return Err(Error::invalid(format!(
            "{} {stride} is too small for {} {block_size}: every point would be written into {:.0} blocks; \
             the stride must be at least {} / {MAX_OVERLAP} = {} m",
            naming.name("stride"),
            naming.name("block_size"),
            (block_size / stride).ceil().powi(2),
            naming.name("block_size"),
            block_size / MAX_OVERLAP
        )));
    }
    if stride > MAX_BLOCK_SIZE {
        return Err(Error::invalid(format!("{} must be at most {MAX_BLOCK_SIZE} metres, got {stride}", naming.name("stride"))));
    }
    let num_point = count(naming, "num_point", num_point, 1, MAX_NUM_POINT)?;
    let min_points = count(naming, "min_points", min_points, 1, MAX_MIN_POINTS)?;
    if seed < 0 || seed > u64::MAX as i128 {
        return Err(Error::invalid(format!("{} must be a whole number from 0 to {}, got {seed}", naming.name("seed"), u64::MAX)));
    }
    let options = BlockOptions { block_size, stride, num_point, min_points, sampling, features, seed: seed as u64 };
    options.validate()?;
    Ok(options)
}

/// Checks a thread count (the pool's own upper bound applies after).
pub fn threads(naming: Naming, threads: i128) -> Result<usize> {
    if threads < 1 || threads > usize::MAX as i128 {
        return Err(Error::invalid(format!("{} must be a whole number >= 1, got {threads}", naming.name("threads"))));
    }
    Ok(threads as usize)
}

/// Checks RAW and OUT before anything is made: RAW must be a folder of
/// rooms (the dataset, one `Area_N`, or a collect output), not a file or one
/// room; OUT must not be a file nor RAW itself.
pub fn check_paths(raw: &Path, out: &Path) -> Result<()> {
    let what = "RAW must be the dataset folder (holding Area_N), one Area_N folder or an output of collect";
    match std::fs::metadata(raw) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(Error::io(raw, std::io::Error::new(e.kind(), format!("no such folder; {what}"))));
        }
        Err(e) => return Err(Error::io(raw, e)),
        Ok(meta) if !meta.is_dir() => {
            return Err(Error::invalid(format!("{} is a file, not a folder; {what}", raw.display())));
        }
        Ok(_) => {}
    }
    if raw.join("Annotations").is_dir() {
        let parent = raw.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".."));
        return Err(Error::invalid(format!(
            "{} is a single room (it holds Annotations/); give its area folder instead: {}",
            raw.display(),
            parent.display()
        )));
    }
    if out.exists() && !out.is_dir() {
        return Err(Error::invalid(format!(
            "{} is a file; OUT must be a folder (a new one, or the output of an earlier run to resume)",
            out.display()
        )));
    }
    if let (Ok(a), Ok(b)) = (raw.canonicalize(), out.canonicalize()) {
        if a == b {
            return Err(Error::invalid(format!("OUT {} is RAW itself; give another folder so that the raw data stays as it is", out.display())));
        }
    }
    Ok(())
}

/// Points of a room, from its input's size (raw) or its cached header.
fn points_of(source: &RoomSource) -> u64 {
    if source.cached {
        return prepare::read_room_header(&source.path)
            .ok()
            .and_then(|h| h.array("label").map(|a| a.shape[0] as u64))
            .unwrap_or(0);
    }
    inputs::fingerprint(source).map_or(0, |f| inputs::total_size(&f) / RAW_BYTES_PER_POINT)
}

/// Bytes a run will write, estimated before it starts: for `collect`
/// (`options` None) 16 bytes a point; for `split`, each point lies in
/// (block / stride)² blocks and a block of S3DIS's density keeps
/// `num_point` of its points, 45 bytes each. Outputs already there are
/// replaced or kept, so their size is taken off.
pub fn estimate_output_bytes(rooms: &[RoomSource], out: &Path, options: Option<&BlockOptions>) -> u64 {
    let points: u64 = rooms.iter().map(points_of).sum();
    let estimate = match options {
        None => points * ROOM_BYTES_PER_POINT,
        Some(o) => {
            let overlap = (o.block_size / o.stride).powi(2);
            let kept = (o.num_point as f64 / (POINTS_PER_SQUARE_METRE * o.block_size * o.block_size)).min(1.0);
            (points as f64 * overlap * kept * SHARD_BYTES_PER_POINT as f64) as u64
        }
    };
    let ext = if options.is_some() { prepare::BLOCKS_EXT } else { prepare::ROOM_EXT };
    let existing: u64 = rooms
        .iter()
        .filter_map(|r| std::fs::metadata(out.join(prepare::output_path(r, ext))).ok())
        .map(|m| m.len())
        .sum();
    estimate.saturating_sub(existing)
}

/// Refuses a run whose estimated output does not fit on OUT's disk.
pub fn check_disk(rooms: &[RoomSource], out: &Path, options: Option<&BlockOptions>) -> Result<()> {
    let need = estimate_output_bytes(rooms, out, options);
    let free = store::available_space(out)?;
    if need > free {
        return Err(Error::io(
            out,
            std::io::Error::new(
                std::io::ErrorKind::StorageFull,
                format!(
                    "the output is estimated at {} and the disk has {} free; free some space, \
                     choose another OUT, or prepare fewer areas at a time (--areas)",
                    store::human_bytes(need),
                    store::human_bytes(free)
                ),
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blocks::{Features, Sampling};

    fn options(block: f64, stride: f64, num_point: i128, min_points: i128, seed: i128) -> Result<BlockOptions> {
        block_options(Naming::Flags, block, stride, num_point, min_points, seed, Sampling::NoReplacement, Features::PointNet)
    }

    #[test]
    fn numbers_out_of_range_are_named_with_the_range() {
        assert!(options(1.0, 0.5, 4096, 100, 0).is_ok());
        let message = |r: Result<BlockOptions>| r.unwrap_err().to_string();
        assert_eq!(message(options(1.0, -0.5, 4096, 100, 0)), "--stride must be a number of metres > 0, got -0.5");
        assert!(message(options(1.0, 0.0001, 4096, 100, 0)).contains("the stride must be at least --block-size / 16 = 0.0625 m"));
        assert_eq!(message(options(1.0, 1.0, -5, 100, 0)), "--num-point must be a whole number from 1 to 1048576, got -5");
        assert!(message(options(1.0, 1.0, 3_000_000_000, 100, 0)).contains("got 3000000000"));
        assert!(message(options(1.0, 1.0, 4096, -1, 0)).starts_with("--min-points must be"));
        assert!(message(options(1.0, 1.0, 4096, 0, 0)).starts_with("--min-points must be"));
        assert!(message(options(1.0, 1.0, 4096, 100, -1)).starts_with("--seed must be a whole number from 0"));
        assert!(message(options(f64::NAN, 1.0, 4096, 100, 0)).starts_with("--block-size must be"));
        assert!(message(options(5000.0, 5000.0, 4096, 100, 0)).contains("from 0.001 to 1000 metres"));
        let keyword = block_options(Naming::Keywords, 1.0, 1.0, 0, 100, 0, Sampling::NoReplacement, Features::PointNet);
        assert!(message(keyword).starts_with("num_point must be"));
        assert_eq!(threads(Naming::Flags, -2).unwrap_err().to_string(), "--threads must be a whole number >= 1, got -2");
    }

    #[test]
    fn raw_must_be_a_folder_of_rooms_and_out_not_a_file() {
        let dir = std::env::temp_dir().join(format!("c3d-args-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let room = dir.join("Area_1/office_1");
        std::fs::create_dir_all(room.join("Annotations")).unwrap();
        std::fs::write(dir.join("file.txt"), "x").unwrap();
        assert!(check_paths(&dir, &dir.join("out")).is_ok());
        let one_room = check_paths(&room, &dir.join("out")).unwrap_err().to_string();
        assert!(one_room.contains("is a single room") && one_room.contains(&dir.join("Area_1").display().to_string()), "{one_room}");
        assert!(check_paths(&dir.join("file.txt"), &dir.join("out")).unwrap_err().to_string().contains("is a file, not a folder"));
        assert!(check_paths(&dir, &dir.join("file.txt")).unwrap_err().to_string().contains("OUT must be a folder"));
        assert!(check_paths(&dir, &dir).unwrap_err().to_string().contains("is RAW itself"));
        assert!(matches!(check_paths(&dir.join("nowhere"), &dir), Err(Error::Io { .. })));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn the_output_estimate_follows_the_input_and_the_overlap_and_a_full_disk_is_refused() {
        let dir = std::env::temp_dir().join(format!("c3d-estimate-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let annotations = dir.join("Area_1/office_1/Annotations");
        std::fs::create_dir_all(&annotations).unwrap();
        std::fs::write(annotations.join("wall_1.txt"), "1.000 2.000 3.000 100 200 300\n".repeat(3000)).unwrap(); // 30 B a line
        let rooms = prepare::find_rooms(&dir, &[]).unwrap();
        let out = dir.join("out");
        assert_eq!(estimate_output_bytes(&rooms, &out, None), 3000 * 16);
        let mut o = options(1.0, 1.0, 4096, 100, 0).unwrap();
        // 4096 of 15,000 points a 1 m block are kept: 3000 x 45 x 0.27306 bytes.
        assert_eq!(estimate_output_bytes(&rooms, &out, Some(&o)), 36_864);
        o.stride = 0.5; // every point in 4 blocks
        assert_eq!(estimate_output_bytes(&rooms, &out, Some(&o)), 147_456);
        assert!(check_disk(&rooms, &out, Some(&o)).is_ok());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
