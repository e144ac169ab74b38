//! Bulk preparation of an S3DIS tree, room by room, resumable.
//!
//! A run works one room at a time (each room's parsing and blocking are
//! parallel inside), so memory is bounded by the largest room, not the
//! dataset. Every output is written atomically ([`store::write_atomically`])
//! into a folder this run holds the lock of ([`LockedOutput`]); a rerun keeps
//! each room whose output is whole (its header and every array's checksum),
//! was made with the same parameters and from the same input files (names,
//! sizes, modification times: [`inputs`]), and redoes every other one. The
//! loop over rooms, the manifest, report and summary are
//! [`crate::prepare`]'s, which both front ends drive.

use std::path::{Path, PathBuf};

use crate::blocks::{BlockOptions, Blocks, CHANNELS};
use super::inputs;
use super::output_lock::LockedOutput;
use super::{CLASSES, CLUTTER};
use super::room::{load_room, Action, BadLinePolicy, ReportEntry, Room};
use super::store::{self, ArrayOut, Header};
use crate::error::{Error, Result};
pub use crate::prepare::manifest::{manifest, Manifest};
pub use crate::prepare::report::write_report;
pub use crate::prepare::summary::{summarize, Summary};
pub use crate::prepare::{Outcome, RoomDone, RoomSource, SourceKind, MANIFEST, REPORT};

/// Extension of a cached room written by `collect`.
pub const ROOM_EXT: &str = "room";
/// Extension of a block shard written by `split`.
pub const BLOCKS_EXT: &str = "blocks";

fn area_number(name: &str) -> Option<u32> {
    name.strip_prefix("Area_")?.parse().ok()
}

fn sorted_children(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut children: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| !p.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.')))
        .collect();
    children.sort();
    Ok(children)
}

/// The rooms under `input` in (area number, room name) order: `input` may be
/// the dataset folder (holding `Area_N`), one `Area_N` folder, or an output
/// of `collect` (holding `Area_N/<room>.room`). `areas` keeps only those area
/// numbers (all when empty).
pub fn find_rooms(input: &Path, areas: &[u32]) -> Result<Vec<RoomSource>> {
    if !input.is_dir() {
        return Err(Error::io(input, std::io::Error::new(std::io::ErrorKind::NotFound, "no such folder")));
    }
    let own_name = input.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let area_dirs: Vec<PathBuf> = if area_number(&own_name).is_some() {
        vec![input.to_path_buf()]
    } else {
        let mut dirs: Vec<PathBuf> = sorted_children(input)?
            .into_iter()
            .filter(|p| p.is_dir() && p.file_name().and_then(|n| area_number(&n.to_string_lossy())).is_some())
            .collect();
        dirs.sort_by_key(|p| p.file_name().and_then(|n| area_number(&n.to_string_lossy())));
        dirs
    };
    let mut rooms = Vec::new();
    for area_dir in area_dirs {
        let area = area_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if !areas.is_empty() && !area_number(&area).is_some_and(|k| areas.contains(&k)) {
            continue;
        }
        for child in sorted_children(&area_dir)? {
            let file_name = child.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            if child.is_dir() && child.join("Annotations").is_dir() {
                rooms.push(RoomSource { area: area.clone(), name: file_name, path: child, kind: SourceKind::RawRoom });
            } else if child.is_file() && child.extension().is_some_and(|e| e == ROOM_EXT) {
                let name = file_name.trim_end_matches(".room").to_string();
                rooms.push(RoomSource { area: area.clone(), name, path: child, kind: SourceKind::CachedRoom });
            }
        }
    }
    if rooms.is_empty() {
        let which = if areas.is_empty() { String::new() } else { format!(" in areas {areas:?}") };
        return Err(Error::invalid(format!(
            "no S3DIS rooms{which} under {} (expected Area_N/<room>/Annotations/*.txt or Area_N/<room>.room)",
            input.display()
        )));
    }
    Ok(rooms)
}

// ---- Report entries as text (in file metadata and report.tsv). ----

fn encode_entry(entry: &ReportEntry) -> String {
    let clean = |s: &str| s.replace(['\t', '\n', '\r'], " ");
    format!(
        "{}\t{}\t{}\t{}\t{}",
        clean(&entry.file.to_string_lossy()),
        entry.line,
        entry.action.as_str(),
        clean(&entry.text),
        clean(&entry.detail)
    )
}

fn decode_entry(text: &str) -> Option<ReportEntry> {
    let mut parts = text.splitn(5, '\t');
    let file = PathBuf::from(parts.next()?);
    let line = parts.next()?.parse().ok()?;
    let action = match parts.next()? {
        "repaired" => Action::Repaired,
        "skipped" => Action::Skipped,
        _ => return None,
    };
    Some(ReportEntry { file, line, action, text: parts.next()?.to_string(), detail: parts.next()?.to_string() })
}

fn report_of(header: &Header) -> Vec<ReportEntry> {
    header.meta.iter().filter(|(k, _)| k == "report").filter_map(|(_, v)| decode_entry(v)).collect()
}

// ---- Cached rooms. ----

/// The arrays of a `.room` file.
const ROOM_ARRAYS: [store::Expected; 3] = [
    store::Expected { name: "xyz", dtype: "<f4", ndim: 2 },
    store::Expected { name: "rgb", dtype: "|u1", ndim: 2 },
    store::Expected { name: "label", dtype: "|u1", ndim: 1 },
];

/// The arrays of a `.blocks` shard.
const SHARD_ARRAYS: [store::Expected; 5] = [
    store::Expected { name: "features", dtype: "<f4", ndim: 3 },
    store::Expected { name: "labels", dtype: "|u1", ndim: 2 },
    store::Expected { name: "indices", dtype: "<i8", ndim: 2 },
    store::Expected { name: "origins", dtype: "<f8", ndim: 2 },
    store::Expected { name: "counts", dtype: "<i8", ndim: 1 },
];

/// The header of a `.room` file, its arrays checked to agree: xyz (N, 3),
/// rgb (N, 3), label (N,), and an offset of three numbers.
pub fn read_room_header(path: &Path) -> Result<Header> {
    check_room_header(path, store::read_header(path, "room")?)
}

/// The checks of [`read_room_header`] on a header already read.
pub fn check_room_header(path: &Path, header: Header) -> Result<Header> {
    let [xyz, rgb, label] = store::expect_arrays(path, &header, &ROOM_ARRAYS)?[..] else { unreachable!("three arrays asked") };
    let n = label.shape[0];
    let offset = header.meta("offset").unwrap_or_default().split(' ').filter(|v| v.parse::<f64>().is_ok()).count();
    if xyz.shape != [n, 3] || rgb.shape != [n, 3] || offset != 3 {
        return Err(store::damaged(path, "its arrays and offset disagree in size"));
    }
    Ok(header)
}

/// The header of a `.blocks` shard, its arrays checked to agree: features
/// (B, N, 9), labels and indices (B, N), origins (B, 2), counts (B,).
pub fn read_shard_header(path: &Path) -> Result<Header> {
    check_shard_header(path, store::read_header(path, "blocks")?)
}

/// The checks of [`read_shard_header`] on a header already read.
pub fn check_shard_header(path: &Path, header: Header) -> Result<Header> {
    let [features, labels, indices, origins, counts] = store::expect_arrays(path, &header, &SHARD_ARRAYS)?[..] else {
        unreachable!("five arrays asked")
    };
    let (b, n) = (counts.shape[0], labels.shape[1]);
    if features.shape != [b, n, CHANNELS] || labels.shape != [b, n] || indices.shape != [b, n] || origins.shape != [b, 2] {
        return Err(store::damaged(path, "its arrays disagree in size"));
    }
    Ok(header)
}

/// Writes a room as a `.room` file (atomically). `inputs` is what it was
/// made from ([`inputs::fingerprint`]).
pub fn write_room_file(path: &Path, room: &Room, source: &Path, inputs: &[String]) -> Result<()> {
    let mut meta = vec![
        ("area".to_string(), room.area.clone()),
        ("name".to_string(), room.name.clone()),
        ("offset".to_string(), format!("{:?} {:?} {:?}", room.offset[0], room.offset[1], room.offset[2])),
        ("source".to_string(), source.to_string_lossy().into_owned()),
    ];
    meta.extend(inputs.iter().map(|i| (inputs::KEY.to_string(), i.clone())));
    meta.extend(room.report.iter().map(|r| ("report".to_string(), encode_entry(r))));
    let n = room.len();
    let arrays = [
        ArrayOut { name: "xyz", dtype: "<f4", shape: vec![n, 3], bytes: store::f32_bytes(room.xyz.iter().flatten().copied()) },
        ArrayOut { name: "rgb", dtype: "|u1", shape: vec![n, 3], bytes: room.rgb.iter().flatten().copied().collect() },
        ArrayOut { name: "label", dtype: "|u1", shape: vec![n], bytes: room.label.clone() },
        // The float64 x, y that block membership is decided on (PointNet's).
        ArrayOut { name: "xy64", dtype: "<f8", shape: vec![room.xy64.len(), 2], bytes: store::f64_bytes(room.xy64.iter().flatten().copied()) },
    ];
    store::check_free_space(path, arrays.iter().map(|a| a.bytes.len() as u64).sum())?;
    store::write_file(path, "room", &meta, &arrays)
}

/// Reads a `.room` file back, every array checked against its checksum.
pub fn read_room_file(path: &Path) -> Result<Room> {
    let header = read_room_header(path)?;
    let array = |name: &str| store::read_array(path, header.array(name).expect("checked by read_room_header"));
    let xyz = store::f32_values(&array("xyz")?);
    let rgb = array("rgb")?;
    let label = array("label")?;
    let offset: Vec<f64> = header.meta("offset").unwrap_or_default().split(' ').filter_map(|v| v.parse().ok()).collect();
    Ok(Room {
        area: header.meta("area").unwrap_or_default().to_string(),
        name: header.meta("name").unwrap_or_default().to_string(),
        xyz: xyz.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect(),
        offset: [offset[0], offset[1], offset[2]],
        rgb: rgb.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        label,
        report: report_of(&header),
        // Older caches have none: their float32 xyz then decides membership.
        xy64: match header.array("xy64") {
            Some(info) => store::f64_values(&store::read_array(path, info)?).chunks_exact(2).map(|p| [p[0], p[1]]).collect(),
            None => Vec::new(),
        },
        sources: Vec::new(),
    })
}

/// The room of a source: parsed from the raw folder, read from its cache,
/// or read from a scene file by the core's scene readers.
pub fn load_source(source: &RoomSource, policy: BadLinePolicy) -> Result<Room> {
    let mut room = match source.kind {
        SourceKind::CachedRoom => read_room_file(&source.path)?,
        SourceKind::RawRoom => load_room(&source.path, policy)?,
        SourceKind::SceneFile => scene_room(crate::scenes::read_scene(&source.path)?),
    };
    room.area.clone_from(&source.area);
    room.name.clone_from(&source.name);
    Ok(room)
}

/// A scene as a room: shifted the same way (float64 minimum corner, kept as
/// the offset). A scene without colour gets black points, one without
/// labels [`NO_LABEL`] for every point.
fn scene_room(scene: crate::scenes::Scene) -> Room {
    let n = scene.len();
    Room {
        area: String::new(),
        name: scene.name,
        xyz: scene.xyz,
        offset: scene.offset,
        rgb: scene.rgb.unwrap_or_else(|| vec![[0; 3]; n]),
        label: scene.labels.unwrap_or_else(|| vec![NO_LABEL; n]),
        report: Vec::new(),
        xy64: scene.xy64,
        sources: Vec::new(),
    }
}

/// The label of every point of a scene whose file carries none.
pub const NO_LABEL: u8 = u8::MAX;

/// Where a room's output goes: `<out>/<area>/<room>.<ext>`.
pub fn output_path(source: &RoomSource, ext: &str) -> PathBuf {
    PathBuf::from(&source.area).join(format!("{}.{ext}", source.name))
}

/// Whether an existing output can be kept: `Ok(header)` when it is whole
/// (header checked by `read`, every array against its checksum) and was made
/// from the same input; otherwise why it must be made again. `Ok(None)` when
/// there is none. Temporaries that dead runs left for it are removed first.
fn reusable(
    path: &Path,
    read: fn(&Path) -> Result<Header>,
    inputs: &[String],
    same_parameters: impl FnOnce(&Header) -> bool,
) -> Result<Option<std::result::Result<Header, String>>> {
    store::remove_stale_temporaries(path)?;
    if !path.exists() {
        return Ok(None);
    }
    let header = match read(path) {
        Ok(header) => header,
        Err(Error::Format { message, .. }) => return Ok(Some(Err(message))),
        Err(error) => return Err(error),
    };
    if !same_parameters(&header) {
        return Ok(Some(Err("made with other parameters".into())));
    }
    let recorded: Vec<String> = header.meta_all(inputs::KEY).map(str::to_string).collect();
    if let Some(change) = inputs::describe_change(&recorded, inputs) {
        return Ok(Some(Err(format!("its input changed: {change}"))));
    }
    match store::verify(path, &header) {
        Ok(()) => Ok(Some(Ok(header))),
        Err(Error::Format { message, .. }) => Ok(Some(Err(message))),
        Err(error) => Err(error),
    }
}

/// `collect`: caches one room as `<out>/<area>/<room>.room`.
pub fn collect_room(source: &RoomSource, out: &LockedOutput, policy: BadLinePolicy) -> Result<RoomDone> {
    if source.is_cached() {
        return Err(Error::invalid(format!("{} is already a cached room; collect reads raw folders", source.path.display())));
    }
    let output = output_path(source, ROOM_EXT);
    let path = out.dir().join(&output);
    let inputs = inputs::fingerprint(source)?;
    let mut outcome = Outcome::Written;
    match reusable(&path, read_room_header, &inputs, |_| true)? {
        Some(Ok(header)) => {
            let points = header.array("label").map_or(0, |a| a.shape[0] as u64);
            return Ok(RoomDone::new(source, Outcome::Skipped, output, points, report_of(&header)));
        }
        Some(Err(why)) => outcome = Outcome::Redone(why),
        None => {}
    }
    let room = load_source(source, policy)?;
    write_room_file(&path, &room, &source.path, &inputs)?;
    Ok(RoomDone::new(source, outcome, output, room.len() as u64, room.report))
}

/// The parameters recorded in a shard, compared on rerun.
fn parameters(options: &BlockOptions) -> Vec<(String, String)> {
    vec![
        ("block_size".into(), format!("{:?}", options.block_size)),
        ("stride".into(), format!("{:?}", options.stride)),
        ("num_point".into(), options.num_point.to_string()),
        ("min_points".into(), options.min_points.to_string()),
        ("sampling".into(), options.sampling.as_str().into()),
        ("features".into(), options.features.as_str().into()),
        ("seed".into(), options.seed.to_string()),
    ]
}

/// Writes a room's blocks as a `.blocks` shard (atomically). `inputs` is
/// what it was made from ([`inputs::fingerprint`]).
pub fn write_shard(path: &Path, room: &Room, blocks: &Blocks, options: &BlockOptions, source: &Path, inputs: &[String]) -> Result<()> {
    let mut meta = vec![
        ("area".to_string(), room.area.clone()),
        ("name".to_string(), room.name.clone()),
        ("points".to_string(), room.len().to_string()),
        ("source".to_string(), source.to_string_lossy().into_owned()),
    ];
    meta.extend(parameters(options));
    meta.extend(inputs.iter().map(|i| (inputs::KEY.to_string(), i.clone())));
    meta.extend(room.report.iter().map(|r| ("report".to_string(), encode_entry(r))));
    let (b, n) = (blocks.len(), blocks.num_point);
    let arrays = [
        ArrayOut { name: "features", dtype: "<f4", shape: vec![b, n, CHANNELS], bytes: store::f32_bytes(blocks.features.iter().copied()) },
        ArrayOut { name: "labels", dtype: "|u1", shape: vec![b, n], bytes: blocks.labels.clone() },
        ArrayOut { name: "indices", dtype: "<i8", shape: vec![b, n], bytes: store::i64_bytes(blocks.indices.iter().copied()) },
        ArrayOut { name: "origins", dtype: "<f8", shape: vec![b, 2], bytes: store::f64_bytes(blocks.origins.iter().flatten().copied()) },
        ArrayOut { name: "counts", dtype: "<i8", shape: vec![b], bytes: store::i64_bytes(blocks.counts.iter().copied()) },
    ];
    store::check_free_space(path, arrays.iter().map(|a| a.bytes.len() as u64).sum())?;
    store::write_file(path, "blocks", &meta, &arrays)
}

/// `split`: cuts one room into blocks, `<out>/<area>/<room>.blocks`.
pub fn split_room(source: &RoomSource, out: &LockedOutput, options: &BlockOptions, policy: BadLinePolicy) -> Result<RoomDone> {
    options.validate()?;
    let output = output_path(source, BLOCKS_EXT);
    let path = out.dir().join(&output);
    let inputs = inputs::fingerprint(source)?;
    let wanted = parameters(options);
    let same = |header: &Header| wanted.iter().all(|(k, v)| header.meta(k) == Some(v.as_str()));
    let mut outcome = Outcome::Written;
    match reusable(&path, read_shard_header, &inputs, same)? {
        Some(Ok(header)) => {
            let read = |name: &str| store::read_array(&path, header.array(name).expect("checked by read_shard_header"));
            let origins = store::f64_values(&read("origins")?);
            let counts = store::i64_values(&read("counts")?);
            let points = header.meta("points").and_then(|p| p.parse().ok()).unwrap_or(0);
            return Ok(RoomDone::new(source, Outcome::Skipped, output, points, report_of(&header))
                .with_blocks(origins.chunks_exact(2).map(|o| [o[0], o[1]]).collect(), counts));
        }
        Some(Err(why)) => outcome = Outcome::Redone(why),
        None => {}
    }
    let room = load_source(source, policy)?;
    let blocks = room.blocks(options)?;
    write_shard(&path, &room, &blocks, options, &source.path, &inputs)?;
    Ok(RoomDone::new(source, outcome, output, room.len() as u64, room.report).with_blocks(blocks.origins, blocks.counts))
}

/// Point counts per class of a set of rooms (for `stats`).
pub fn class_histogram(label: &[u8]) -> [u64; CLASSES.len()] {
    let mut counts = [0u64; CLASSES.len()];
    for &l in label {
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

/// The block shards under an output of `split`, in (area, room) order.
pub fn find_shards(dir: &Path) -> Result<Vec<(String, PathBuf)>> {
    let mut shards = Vec::new();
    for area_dir in sorted_children(dir)? {
        let area = area_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if !area_dir.is_dir() || area_number(&area).is_none() {
            continue;
        }
        for child in sorted_children(&area_dir)? {
            if child.extension().is_some_and(|e| e == BLOCKS_EXT) {
                shards.push((area.clone(), child));
            }
        }
    }
    shards.sort_by_key(|(area, path)| (area_number(area), path.clone()));
    Ok(shards)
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
