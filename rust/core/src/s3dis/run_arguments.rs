//! The checks both command lines (`contextnet3d-blocks` and `contextnet3d
//! prepare s3dis`) and Python's `prepare` / `collect` make before any work,
//! in one place so that they say the same words: numbers in range, RAW a
//! folder of rooms (not a file, not one room), OUT a folder, an output
//! that fits on the disk, and rooms in flight that fit in memory.

use std::path::Path;

use crate::blocks::{BlockOptions, CHANNELS};
use super::prepare::{self, RoomSource, SourceKind};
use crate::scenes;
use super::{inputs, store};
use crate::error::{Error, Result};
use crate::{memory, parallel};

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

/// Bytes of memory a room's point costs while the room is read: its raw
/// text, the parsed pieces and the room's arrays, which overlap at the
/// parse's peak. Measured on the sample rooms (peak RSS over the process's
/// before, 120,000 and 309,431 points, 1 and 2 threads): 67-72 bytes a
/// point; with the blocks model below, a whole split's peak is estimated
/// at 100 / 161 bytes a point for strides 1.0 / 0.5 against 82 / 130
/// measured (docs/reliability.md).
const PARSE_BYTES_PER_POINT: u64 = 80;
/// Bytes of memory each of a point's memberships of a block costs while a
/// room is cut into blocks (its index in the block's list of members).
const MEMBERSHIP_BYTES: u64 = 8;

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

/// Checks a thread count against 1 and the pool's upper bound
/// ([`parallel::check_num_threads`]), naming it as the caller spelt it
/// (`--threads`), so that both command lines refuse it in the same words.
pub fn threads(naming: Naming, threads: i128) -> Result<usize> {
    let name = naming.name("threads");
    if threads < 1 {
        return Err(Error::invalid(format!("{name} must be a whole number >= 1, got {threads}")));
    }
    // Beyond usize is beyond the bound too: the largest usize gets the
    // bound's message (which names the limit), not a wrapped count.
    parallel::check_num_threads(usize::try_from(threads).unwrap_or(usize::MAX), &name)
}

/// Checks the thread count `CONTEXTNET3D_NUM_THREADS` asks for, when no
/// `--threads` is given, before any work: otherwise a bad setting would
/// only be met by the first room, which would fail with it, and every room after it.
pub fn threads_from_environment() -> Result<()> {
    parallel::num_threads().map(drop)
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
    check_out(Some(raw), out)
}

/// Checks OUT before anything is made: not a file, and not `raw` (the
/// input folder, where there is one) itself.
pub fn check_out(raw: Option<&Path>, out: &Path) -> Result<()> {
    if out.exists() && !out.is_dir() {
        return Err(Error::invalid(format!(
            "{} is a file; OUT must be a folder (a new one, or the output of an earlier run to resume)",
            out.display()
        )));
    }
    let Some(raw) = raw else { return Ok(()) };
    if let (Ok(a), Ok(b)) = (raw.canonicalize(), out.canonicalize()) {
        if a == b {
            return Err(Error::invalid(format!("OUT {} is RAW itself; give another folder so that the raw data stays as it is", out.display())));
        }
    }
    Ok(())
}

/// Points of a room, from its input's size (raw), its cached header, or a
/// scene file's header ([`scenes::point_count`]: exact for LAS/LAZ, PLY,
/// PCD and npy, estimated from its lines for text).
fn points_of(source: &RoomSource) -> u64 {
    if source.is_cached() {
        return prepare::read_room_header(&source.path)
            .ok()
            .and_then(|h| h.array("label").map(|a| a.shape[0] as u64))
            .unwrap_or(0);
    }
    if source.kind == SourceKind::SceneFile {
        if let Some(points) = scenes::point_count(&source.path) {
            return points;
        }
    }
    inputs::fingerprint(source).map_or(0, |f| inputs::total_size(&f) / RAW_BYTES_PER_POINT)
}

/// Bytes of the shards of `points` points: each point lies in
/// (block / stride)² blocks and a block of S3DIS's density keeps
/// `num_point` of its points.
fn shard_bytes(points: u64, o: &BlockOptions) -> f64 {
    let overlap = (o.block_size / o.stride).powi(2);
    let kept = (o.num_point as f64 / (POINTS_PER_SQUARE_METRE * o.block_size * o.block_size)).min(1.0);
    points as f64 * overlap * kept * SHARD_BYTES_PER_POINT as f64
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
        Some(o) => shard_bytes(points, o) as u64,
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

/// Bytes of memory one room of `points` points needs at its peak: (to read
/// it (the parse), to cut it into blocks (for a split: each point listed in
/// (block / stride)² blocks, and the room's blocks, sized as
/// [`estimate_output_bytes`] sizes them, held until the shard is written)).
fn room_working_set(points: u64, options: Option<&BlockOptions>) -> (u64, u64) {
    let parse = points.saturating_mul(PARSE_BYTES_PER_POINT);
    let Some(o) = options else { return (parse, 0) };
    let overlap = (o.block_size / o.stride).powi(2);
    let memberships = points as f64 * overlap * MEMBERSHIP_BYTES as f64;
    (parse, (memberships + shard_bytes(points, o)) as u64)
}

/// A run's peak memory, estimated before it starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MemoryEstimate<'r> {
    /// Bytes to read the rooms in flight.
    pub parse: u64,
    /// Bytes to cut them into blocks (0 for a collect).
    pub blocks: u64,
    /// The largest room (None when there are none).
    pub largest: Option<&'r RoomSource>,
}

impl MemoryEstimate<'_> {
    pub fn total(&self) -> u64 {
        self.parse.saturating_add(self.blocks)
    }
}

/// The memory a run needs at its peak: the working sets of the
/// `rooms_in_flight` largest rooms together (a run holds that many rooms at
/// once; the loop today takes one room at a time, parallel inside it).
pub fn estimate_memory_bytes<'r>(rooms: &'r [RoomSource], options: Option<&BlockOptions>, rooms_in_flight: usize) -> MemoryEstimate<'r> {
    let mut sets: Vec<((u64, u64), &RoomSource)> = rooms.iter().map(|r| (room_working_set(points_of(r), options), r)).collect();
    sets.sort_by_key(|((parse, blocks), _)| std::cmp::Reverse(parse.saturating_add(*blocks)));
    let in_flight = &sets[..rooms_in_flight.max(1).min(sets.len())];
    MemoryEstimate {
        parse: in_flight.iter().fold(0u64, |sum, ((parse, _), _)| sum.saturating_add(*parse)),
        blocks: in_flight.iter().fold(0u64, |sum, ((_, blocks), _)| sum.saturating_add(*blocks)),
        largest: sets.first().map(|(_, r)| *r),
    }
}

/// Refuses a run whose rooms in flight need more memory than the system has
/// available now (MemAvailable + SwapFree of /proc/meminfo); where the
/// system does not say (not Linux), the check is skipped. A run past it
/// would be killed by the kernel part-way through a room, or swap for hours.
pub fn check_memory(naming: Naming, rooms: &[RoomSource], options: Option<&BlockOptions>, rooms_in_flight: usize) -> Result<()> {
    check_memory_against(naming, rooms, options, rooms_in_flight, memory::available_bytes())
}

/// [`check_memory`] against a given amount of available memory (None:
/// unknown, nothing refused).
pub fn check_memory_against(
    naming: Naming,
    rooms: &[RoomSource],
    options: Option<&BlockOptions>,
    rooms_in_flight: usize,
    available: Option<u64>,
) -> Result<()> {
    let Some(available) = available else { return Ok(()) };
    let estimate = estimate_memory_bytes(rooms, options, rooms_in_flight);
    let Some(largest) = estimate.largest.filter(|_| estimate.total() > available) else { return Ok(()) };
    let in_flight = rooms_in_flight.max(1).min(rooms.len());
    let room = format!("{}/{} (about {} points)", largest.area, largest.name, points_of(largest));
    let what = if in_flight == 1 {
        format!("the largest room, {room},")
    } else {
        format!("the {in_flight} largest rooms, in flight at once (the largest {room}),")
    };
    let job = if options.is_some() { "to read and cut into blocks" } else { "to read" };
    // Only what would help: fewer rooms at once, then smaller blocks when
    // reading alone fits, then more memory.
    let mut remedies = Vec::new();
    if in_flight > 1 {
        remedies.push(format!("fewer {} (rooms in flight)", naming.name("threads")));
    }
    if estimate.blocks > 0 && estimate.parse <= available {
        remedies.push(format!("a smaller {} or a larger {}", naming.name("num_point"), naming.name("stride")));
    }
    remedies.push("free memory (close other programs), or prepare that room on a machine with more".to_string());
    let human = |bytes: u64| memory::human_bytes(u128::from(bytes));
    let parts = if options.is_some() {
        format!(" ({} to read, {} for the blocks)", human(estimate.parse), human(estimate.blocks))
    } else {
        String::new()
    };
    Err(Error::invalid(format!(
        "{what} is estimated to need {} of memory {job}{parts}, and this machine has {} available \
         (MemAvailable + SwapFree in /proc/meminfo); use {}",
        human(estimate.total()),
        human(available),
        remedies.join(", ")
    )))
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
        let limit = parallel::max_threads();
        assert_eq!(threads(Naming::Flags, 3).unwrap(), 3);
        assert_eq!(threads(Naming::Flags, limit as i128).unwrap(), limit);
        for over in [limit as i128 + 1, 10_000, 1 << 40, i128::MAX] {
            let message = threads(Naming::Flags, over).unwrap_err().to_string();
            // The flag is named, and the bound, whatever the number asked.
            assert!(message.starts_with("--threads asks for "), "{message}");
            assert!(message.contains(&format!("use at most {limit}")), "{message}");
        }
        assert!(threads(Naming::Keywords, 1 << 40).unwrap_err().to_string().starts_with("threads asks for"));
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

    #[test]
    fn rooms_that_do_not_fit_in_the_available_memory_are_refused_saying_what_helps() {
        let dir = std::env::temp_dir().join(format!("c3d-memory-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for (room, lines) in [("office_1", 3000), ("office_2", 1000)] {
            let annotations = dir.join("Area_1").join(room).join("Annotations");
            std::fs::create_dir_all(&annotations).unwrap();
            std::fs::write(annotations.join("wall_1.txt"), "1.000 2.000 3.000 100 200 300\n".repeat(lines)).unwrap(); // 30 B a line
        }
        let rooms = prepare::find_rooms(&dir, &[]).unwrap();
        // Reading: 80 bytes a point, for the largest room (one in flight) or the two largest.
        let one = estimate_memory_bytes(&rooms, None, 1);
        assert_eq!((one.parse, one.blocks, one.largest.map(|r| r.name.as_str())), (3000 * 80, 0, Some("office_1")));
        assert_eq!(estimate_memory_bytes(&rooms, None, 2).parse, 4000 * 80);
        assert_eq!(estimate_memory_bytes(&rooms, None, 9).parse, 4000 * 80);
        // Cutting at 1 m / 0.5 m: every point in 4 blocks (8 bytes a
        // membership) plus the room's blocks as the disk estimate sizes them.
        let mut o = options(1.0, 0.5, 4096, 100, 0).unwrap();
        let blocks = 3000 * 4 * 8 + estimate_output_bytes(&rooms[..1], &dir.join("out"), Some(&o));
        assert_eq!(estimate_memory_bytes(&rooms, Some(&o), 1).blocks, blocks);

        let refuse = |options: Option<&BlockOptions>, in_flight: usize, naming: Naming, available: u64| {
            check_memory_against(naming, &rooms, options, in_flight, Some(available)).unwrap_err().to_string()
        };
        assert!(check_memory_against(Naming::Flags, &rooms, None, 1, None).is_ok(), "unknown memory: no check");
        assert!(check_memory_against(Naming::Flags, &rooms, None, 1, Some(3000 * 80)).is_ok());
        let read = refuse(None, 1, Naming::Flags, 3000 * 80 - 1);
        assert!(read.starts_with("the largest room, Area_1/office_1 (about 3000 points), is estimated to need "), "{read}");
        assert!(read.contains(" of memory to read, and this machine has ") && read.ends_with("use free memory (close other programs), or prepare that room on a machine with more"), "{read}");
        // Reading fits, the blocks do not: smaller blocks would help, so say so.
        let split = refuse(Some(&o), 1, Naming::Flags, 3000 * 80 + 1);
        assert!(split.contains("to read and cut into blocks") && split.contains("use a smaller --num-point or a larger --stride, free memory"), "{split}");
        assert!(refuse(Some(&o), 1, Naming::Keywords, 3000 * 80 + 1).contains("a smaller num_point or a larger stride"));
        // Reading alone does not fit: smaller blocks would not help.
        assert!(!refuse(Some(&o), 1, Naming::Flags, 1000).contains("--num-point"));
        let two = refuse(None, 2, Naming::Flags, 3000 * 80);
        assert!(two.starts_with("the 2 largest rooms, in flight at once (the largest Area_1/office_1 (about 3000 points)),"), "{two}");
        assert!(two.contains("use fewer --threads (rooms in flight), free memory"), "{two}");
        o.stride = 1.0;
        assert!(check_memory_against(Naming::Flags, &[], Some(&o), 1, Some(0)).is_ok(), "no rooms, nothing to hold");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
