//! The prepared files' contents: `.room` files (`collect`) and `.blocks`
//! shards (`split`), their headers, the report entries and block parameters
//! recorded in their metadata.

use std::path::{Path, PathBuf};

use crate::blocks::{BlockOptions, Blocks, CHANNELS};
use crate::error::Result;
use crate::s3dis::inputs;
use crate::s3dis::room::{Action, ReportEntry, Room};
use crate::s3dis::store::{self, ArrayOut, Header};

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

pub(super) fn report_of(header: &Header) -> Vec<ReportEntry> {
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

/// The parameters recorded in a shard, compared on rerun.
pub(super) fn parameters(options: &BlockOptions) -> Vec<(String, String)> {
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
