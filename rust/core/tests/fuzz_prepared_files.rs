//! Fuzzing the reader of prepared files (`.blocks`, `.room`): damaged bytes
//! of a real shard and room file (flips, 8-byte overwrites as a bad shape or
//! offset would be, cuts, appended bytes, random headers) must give either a
//! checked header whose every array lies inside the file, or an error naming
//! the file and saying to re-create it; never a panic or an allocation the
//! file cannot back.
//!
//! `cargo test -p contextnet3d-core --test fuzz_prepared_files` runs a short
//! round (the proptest default of 256 cases a target, plus the fixed cases);
//! the long run is `PROPTEST_CASES=1000000 cargo test --release -p
//! contextnet3d-core --test fuzz_prepared_files` (docs/reliability.md).

use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use contextnet3d_core::s3dis::prepare::{self, RoomSource, SourceKind};
use contextnet3d_core::s3dis::store;
use contextnet3d_core::blocks::{grid_blocks, BlockOptions, Features, Sampling};
use contextnet3d_core::s3dis::Room;
use contextnet3d_core::Error;
use proptest::prelude::*;

/// A small room, its shard and its `.room` file, as bytes.
struct Samples {
    shard: Vec<u8>,
    room: Vec<u8>,
}

fn samples() -> &'static Samples {
    static SAMPLES: OnceLock<Samples> = OnceLock::new();
    SAMPLES.get_or_init(|| {
        let n = 600;
        let room = Room {
            area: "Area_1".into(),
            name: "office_1".into(),
            xyz: (0..n).map(|i| [(i % 30) as f32 * 0.1, (i / 30) as f32 * 0.1, (i % 7) as f32 * 0.3]).collect(),
            offset: [1.0, 2.0, 3.0],
            rgb: (0..n).map(|i| [(i % 256) as u8, 20, 30]).collect(),
            label: (0..n).map(|i| (i % 13) as u8).collect(),
            report: Vec::new(),
            xy64: Vec::new(),
            sources: Vec::new(),
        };
        let options = BlockOptions {
            block_size: 1.0,
            stride: 0.5,
            num_point: 64,
            min_points: 10,
            sampling: Sampling::NoReplacement,
            features: Features::PointNet,
            seed: 0,
        };
        let blocks = grid_blocks(&room.xyz, &room.rgb, &room.label, &options).unwrap();
        let dir = std::env::temp_dir().join(format!("c3d-fuzz-{}", std::process::id()));
        let (shard_path, room_path) = (dir.join("a.blocks"), dir.join("a.room"));
        let inputs = vec!["wall_1.txt\t100\t5".to_string()];
        prepare::write_shard(&shard_path, &room, &blocks, &options, Path::new("raw/Area_1/office_1"), &inputs).unwrap();
        prepare::write_room_file(&room_path, &room, Path::new("raw/Area_1/office_1"), &inputs).unwrap();
        let samples = Samples { shard: std::fs::read(&shard_path).unwrap(), room: std::fs::read(&room_path).unwrap() };
        std::fs::remove_dir_all(dir).unwrap();
        samples
    })
}

fn name() -> PathBuf {
    PathBuf::from("Area_1/office_1.blocks")
}

/// Reads damaged bytes as the CLI and Python do: header, its checks, the
/// checksums, then every array. Returns whether the file was accepted.
fn read(bytes: &[u8], kind: &str) -> bool {
    let path = name();
    let result = store::read_header_from(&path, &mut Cursor::new(bytes), bytes.len() as u64, kind).and_then(|header| {
        let header = match kind {
            "blocks" => prepare::check_shard_header(&path, header)?,
            _ => prepare::check_room_header(&path, header)?,
        };
        for array in &header.arrays {
            // The property: every array the header admits lies inside the file.
            assert!(array.offset.checked_add(array.len).is_some_and(|end| end <= bytes.len()), "{array:?} outside {} bytes", bytes.len());
        }
        store::verify_from(&path, &mut Cursor::new(bytes), &header)?;
        Ok(header)
    });
    match result {
        Ok(_) => true,
        Err(Error::Format { path: named, message, .. }) => {
            assert_eq!(named, path);
            assert!(message.contains("delete it and make it again"), "{message}");
            false
        }
        Err(other) => panic!("a damaged file must be a format error, got {other:?}"),
    }
}

#[test]
fn the_samples_are_accepted_and_the_reported_damage_of_issue_11_is_refused() {
    let Samples { shard, room } = samples();
    assert!(read(shard, "blocks") && read(room, "room"));
    assert!(!read(shard, "room") && !read(room, "blocks"));
    // Issue 11's reproducer on the old format: 8 bytes 0xFF at offset 72.
    let mut bytes = shard.clone();
    bytes[72..80].fill(0xFF);
    assert!(!read(&bytes, "blocks"));
    // Every single byte flipped, one at a time: no flip goes unnoticed.
    for at in 0..shard.len() {
        let mut bytes = shard.clone();
        bytes[at] ^= 0x01;
        assert!(!read(&bytes, "blocks"), "a flip at byte {at} went unnoticed");
    }
}

/// A damage: where and what.
#[derive(Debug, Clone)]
enum Damage {
    Flip { at: usize, mask: u8 },
    Word { at: usize, value: u64 },
    Cut { at: usize },
    Append { bytes: Vec<u8> },
    /// A new header length, as a damaged first word.
    HeaderLength { value: u64 },
}

fn damage() -> impl Strategy<Value = Damage> {
    let special = prop_oneof![Just(0u64), Just(u64::MAX), Just(1 << 40), Just(1 << 62), any::<u64>(), 0..100_000u64];
    prop_oneof![
        (any::<usize>(), 1..=255u8).prop_map(|(at, mask)| Damage::Flip { at, mask }),
        (any::<usize>(), special.clone()).prop_map(|(at, value)| Damage::Word { at, value }),
        any::<usize>().prop_map(|at| Damage::Cut { at }),
        proptest::collection::vec(any::<u8>(), 1..64).prop_map(|bytes| Damage::Append { bytes }),
        special.prop_map(|value| Damage::HeaderLength { value }),
    ]
}

fn apply(bytes: &mut Vec<u8>, damages: &[Damage]) {
    for damage in damages {
        let n = bytes.len().max(1);
        match damage {
            Damage::Flip { at, mask } => {
                if let Some(b) = bytes.get_mut(at % n) {
                    *b ^= mask;
                }
            }
            Damage::Word { at, value } => {
                let at = at % n;
                let end = (at + 8).min(bytes.len());
                let word = value.to_le_bytes();
                bytes[at..end].copy_from_slice(&word[..end - at]);
            }
            Damage::Cut { at } => bytes.truncate(at % n),
            Damage::Append { bytes: more } => bytes.extend_from_slice(more),
            Damage::HeaderLength { value } => {
                let end = bytes.len().min(8);
                bytes[..end].copy_from_slice(&value.to_le_bytes()[..end]);
            }
        }
    }
}

/// Flips inside the JSON header, where the shapes and offsets are: the most
/// telling part to damage.
fn header_flip() -> impl Strategy<Value = (usize, u8)> {
    (any::<usize>(), prop_oneof![Just(b'0'), Just(b'9'), Just(b','), Just(b']'), Just(b'"'), any::<u8>()])
}

proptest! {
    #[test]
    fn damaged_shards_are_refused_or_read_inside_the_file(damages in proptest::collection::vec(damage(), 1..4)) {
        let mut bytes = samples().shard.clone();
        apply(&mut bytes, &damages);
        read(&bytes, "blocks");
    }

    #[test]
    fn damaged_room_files_are_refused_or_read_inside_the_file(damages in proptest::collection::vec(damage(), 1..4)) {
        let mut bytes = samples().room.clone();
        apply(&mut bytes, &damages);
        read(&bytes, "room");
    }

    #[test]
    fn a_changed_character_of_the_header_is_refused_or_harmless(flips in proptest::collection::vec(header_flip(), 1..4)) {
        let mut bytes = samples().shard.clone();
        let header_end = 8 + u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        for (at, value) in flips {
            bytes[8 + at % (header_end - 8)] = value;
        }
        read(&bytes, "blocks");
    }

    #[test]
    fn random_bytes_are_refused(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        prop_assert!(!read(&bytes, "blocks"));
    }
}

#[test]
fn a_damaged_file_on_disk_fails_its_room_alone_with_its_path() {
    // Through the files, as split meets them: the damaged room's error names
    // its path; reading the healthy one still works.
    let dir = std::env::temp_dir().join(format!("c3d-fuzz-disk-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (good, bad) = (dir.join("good.room"), dir.join("bad.room"));
    std::fs::write(&good, &samples().room).unwrap();
    let mut bytes = samples().room.clone();
    bytes[72..80].fill(0xFF);
    std::fs::write(&bad, &bytes).unwrap();
    let source = |path: &Path| RoomSource { area: "Area_1".into(), name: "x".into(), path: path.to_path_buf(), kind: SourceKind::CachedRoom };
    let error = prepare::load_source(&source(&bad), Default::default()).unwrap_err().to_string();
    assert!(error.contains("bad.room") && error.contains("delete it and make it again"), "{error}");
    assert_eq!(prepare::load_source(&source(&good), Default::default()).unwrap().len(), 600);
    std::fs::remove_dir_all(dir).unwrap();
}
