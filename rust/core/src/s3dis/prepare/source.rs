//! A room's points from its source (raw folder, cached file or scene file)
//! and where its output goes.

use std::path::PathBuf;

use crate::error::Result;
use crate::s3dis::room::{load_room, BadLinePolicy, Room};
use super::*;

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
