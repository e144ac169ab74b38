//! `collect`: one room cached as `<out>/<area>/<room>.room`.

use crate::error::{Error, Result};
use crate::s3dis::inputs;
use crate::s3dis::output_lock::LockedOutput;
use crate::s3dis::room::BadLinePolicy;
use super::*;
use super::files::report_of;
use super::resume::reusable;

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
