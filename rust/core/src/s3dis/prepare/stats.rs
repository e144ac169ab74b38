//! `stats`: rooms, points, blocks and points per class, per area.

use std::path::Path;

use crate::error::{Error, Result};
use crate::prepare::SourceKind;
use crate::s3dis::room::BadLinePolicy;
use crate::s3dis::store::{self, Header};
use crate::scenes::SceneFormat;
use super::*;

/// Label values a point can carry (255, [`NO_LABEL`], is a point without one).
pub const LABEL_VALUES: usize = 256;

/// Points per label value (for `stats`): index `l` counts the points of label
/// `l`, [`NO_LABEL`] those without one. A scene's labels are its own codes (a
/// LAS classification), so they are counted as they are, not as S3DIS classes.
pub fn label_histogram(label: &[u8]) -> [u64; LABEL_VALUES] {
    let mut counts = [0u64; LABEL_VALUES];
    for &l in label {
        counts[usize::from(l)] += 1;
    }
    counts
}

/// Whether a shard's recorded source is an S3DIS room (a room folder, or a
/// room collected from one) rather than a scene file, whose labels are its own.
fn source_is_s3dis_room(header: &Header) -> bool {
    // A scene file goes by its extension (it may have moved since); a room folder has none.
    let scene_file = |source: &str| matches!(SceneFormat::of_path(Path::new(source)), Some(f) if f != SceneFormat::S3disRoom);
    !header.meta("source").is_some_and(scene_file)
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
    /// Points per label value ([`label_histogram`]): of the rooms, or of the
    /// sampled block points.
    pub label_points: Vec<u64>,
    /// Every room of the area is an S3DIS room: its labels are S3DIS classes.
    pub s3dis_labels: bool,
}

impl AreaStats {
    fn new(area: &str) -> Self {
        AreaStats { area: area.to_string(), label_points: vec![0; LABEL_VALUES], s3dis_labels: true, ..AreaStats::default() }
    }

    fn add(&mut self, histogram: &[u64; LABEL_VALUES], s3dis: bool) {
        for (total, count) in self.label_points.iter_mut().zip(histogram) {
            *total += count;
        }
        self.s3dis_labels &= s3dis;
    }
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

impl Stats {
    /// Points per label value over every area.
    pub fn label_totals(&self) -> Vec<u64> {
        (0..LABEL_VALUES).map(|l| self.areas.iter().map(|a| a.label_points[l]).sum()).collect()
    }

    /// Whether every room counted is an S3DIS room, so labels 0-12 name S3DIS's classes.
    pub fn labels_are_s3dis(&self) -> bool {
        self.areas.iter().all(|a| a.s3dis_labels)
    }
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
            areas.push(AreaStats::new(area));
        }
        areas.len() - 1
    };
    let shards = if input.is_dir() { find_shards(input)? } else { Vec::new() };
    if !shards.is_empty() {
        stats.of_shards = true;
        let read = |path: &Path| -> Result<(Header, [u64; LABEL_VALUES])> {
            let header = read_shard_header(path)?;
            store::verify(path, &header)?;
            let labels = header.array("labels").ok_or_else(|| store::damaged(path, "it has no labels array"))?;
            let histogram = label_histogram(&store::read_array(path, labels)?);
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
            a.add(&histogram, source_is_s3dis_room(&header));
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
        a.add(&label_histogram(&room.label), source.kind != SourceKind::SceneFile);
    }
    Ok(stats)
}
