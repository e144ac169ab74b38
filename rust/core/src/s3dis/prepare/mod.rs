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
//!
//! One file per job: [`find`] (the rooms and shards under a path),
//! [`source`] (a room's points from its source, where its output goes),
//! [`files`] (the `.room` and `.blocks` files), [`resume`] (keep or redo),
//! [`collect`], [`split`] and [`stats`].

mod collect;
mod files;
mod find;
mod resume;
mod source;
mod split;
mod stats;

pub use crate::prepare::manifest::{manifest, Manifest};
pub use crate::prepare::report::write_report;
pub use crate::prepare::summary::{summarize, Summary};
pub use crate::prepare::{Outcome, RoomDone, RoomSource, SourceKind, MANIFEST, REPORT};
pub use collect::collect_room;
pub use files::{check_room_header, check_shard_header, read_room_file, read_room_header, read_shard_header, write_room_file, write_shard};
pub use find::{find_rooms, find_shards};
pub use source::{load_source, output_path, NO_LABEL};
pub use split::split_room;
pub use stats::{label_histogram, stats, AreaStats, Stats, LABEL_VALUES};

/// Extension of a cached room written by `collect`.
pub const ROOM_EXT: &str = "room";
/// Extension of a block shard written by `split`.
pub const BLOCKS_EXT: &str = "blocks";
