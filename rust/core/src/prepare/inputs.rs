//! What a run prepares: the rooms under the inputs it was given, in order.

use std::path::Path;

use super::RoomSource;
use crate::error::Result;
use crate::s3dis::prepare::find_rooms;

/// The rooms of `input` (the S3DIS dataset folder, one `Area_N` folder or
/// an output of `collect`), `areas` kept (all when empty), in (area number,
/// room name) order.
pub fn find_sources(input: &Path, areas: &[u32]) -> Result<Vec<RoomSource>> {
    find_rooms(input, areas)
}
