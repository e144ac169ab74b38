//! Where the rooms and shards of an S3DIS input or output are.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use super::*;

pub(super) fn area_number(name: &str) -> Option<u32> {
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

/// The block shards under an output of `split`, in (area, room) order: the
/// `Area_N` folders by number, then the folders of scene files by name.
pub fn find_shards(dir: &Path) -> Result<Vec<(String, PathBuf)>> {
    let mut shards = Vec::new();
    for area_dir in sorted_children(dir)? {
        let area = area_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if !area_dir.is_dir() {
            continue;
        }
        for child in sorted_children(&area_dir)? {
            if child.extension().is_some_and(|e| e == BLOCKS_EXT) {
                shards.push((area.clone(), child));
            }
        }
    }
    shards.sort_by_key(|(area, path)| (area_number(area).is_none(), area_number(area), area.clone(), path.clone()));
    Ok(shards)
}
