//! `stats`: rooms, points, blocks and points per class, per area.

use std::path::Path;

use crate::error::{Error, Result};
use crate::s3dis::room::BadLinePolicy;
use crate::s3dis::store::{self, Header};
use crate::s3dis::{CLASSES, CLUTTER};
use super::*;

/// Point counts per class of a set of rooms (for `stats`); points of a
/// scene without labels ([`NO_LABEL`]) are in no class.
pub fn class_histogram(label: &[u8]) -> [u64; CLASSES.len()] {
    let mut counts = [0u64; CLASSES.len()];
    for &l in label.iter().filter(|&&l| l != NO_LABEL) {
        counts[(l as usize).min(usize::from(CLUTTER))] += 1;
    }
    counts
}

/// Totals of one area, for `stats`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AreaStats {
    pub area: String,
    pub rooms: usize,
    /// Points of the rooms (before blocking).
    pub points: u64,
    /// Blocks, when the folder holds shards.
    pub blocks: Option<usize>,
    /// Points per class: of the rooms, or of the sampled block points.
    pub class_points: [u64; CLASSES.len()],
}

/// What [`stats`] found: the totals of every room or shard it could read,
/// and each one it could not, with why (a damaged shard, a bad line).
#[derive(Debug, Default)]
pub struct Stats {
    pub areas: Vec<AreaStats>,
    /// (`Area_N/room` of the shard or room, the error naming its file), in order.
    pub failed: Vec<(String, Error)>,
    /// Whether the input was a split output (shards were read, not rooms).
    pub of_shards: bool,
}

/// Per-area totals of a raw tree, a `collect` output or a `split` output.
/// `progress` is called once per room or shard with its name. A shard or
/// room that cannot be read is listed in [`Stats::failed`] and the others
/// are counted, so one damaged file hides neither the rest nor the other
/// damaged ones; every array of a shard is checked against its checksum.
pub fn stats(input: &Path, policy: BadLinePolicy, progress: &mut dyn FnMut(&str)) -> Result<Stats> {
    let mut stats = Stats::default();
    let entry = |areas: &mut Vec<AreaStats>, area: &str| -> usize {
        if areas.last().is_none_or(|a| a.area != area) {
            areas.push(AreaStats { area: area.to_string(), ..AreaStats::default() });
        }
        areas.len() - 1
    };
    let shards = if input.is_dir() { find_shards(input)? } else { Vec::new() };
    if !shards.is_empty() {
        stats.of_shards = true;
        let read = |path: &Path| -> Result<(Header, [u64; CLASSES.len()])> {
            let header = read_shard_header(path)?;
            store::verify(path, &header)?;
            let labels = header.array("labels").ok_or_else(|| store::damaged(path, "it has no labels array"))?;
            let histogram = class_histogram(&store::read_array(path, labels)?);
            Ok((header, histogram))
        };
        for (area, path) in shards {
            progress(&path.to_string_lossy());
            let (header, histogram) = match read(&path) {
                Ok(read) => read,
                Err(error) => {
                    let room = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                    stats.failed.push((format!("{area}/{room}"), error));
                    continue;
                }
            };
            let k = entry(&mut stats.areas, &area);
            let a = &mut stats.areas[k];
            a.rooms += 1;
            a.points += header.meta("points").and_then(|p| p.parse::<u64>().ok()).unwrap_or(0);
            *a.blocks.get_or_insert(0) += header.array("labels").and_then(|l| l.shape.first().copied()).unwrap_or(0);
            for (total, count) in a.class_points.iter_mut().zip(histogram) {
                *total += count;
            }
        }
        return Ok(stats);
    }
    for source in find_rooms(input, &[])? {
        let name = format!("{}/{}", source.area, source.name);
        progress(&name);
        let room = match load_source(&source, policy) {
            Ok(room) => room,
            Err(error) => {
                stats.failed.push((name, error));
                continue;
            }
        };
        let k = entry(&mut stats.areas, &source.area);
        let a = &mut stats.areas[k];
        a.rooms += 1;
        a.points += room.len() as u64;
        for (total, count) in a.class_points.iter_mut().zip(class_histogram(&room.label)) {
            *total += count;
        }
    }
    Ok(stats)
}
