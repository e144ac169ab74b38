//! `split`: one room cut into blocks, `<out>/<area>/<room>.blocks`.

use crate::blocks::BlockOptions;
use crate::error::Result;
use crate::s3dis::inputs;
use crate::s3dis::output_lock::LockedOutput;
use crate::s3dis::room::BadLinePolicy;
use crate::s3dis::store::{self, Header};
use super::*;
use super::files::{parameters, report_of};
use super::resume::reusable;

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
