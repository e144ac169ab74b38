//! What a run prepares: the rooms under the inputs it was given, in order.
//!
//! An input is an S3DIS tree (the dataset folder, one `Area_N` folder or an
//! output of `collect`), a scene file the core's readers take (PLY, LAS/LAZ,
//! PCD, npy, text), a folder of scene files, or a glob (`scans/*.laz`; `*`
//! and `?` in the last part of the path, for a pattern the shell did not
//! expand). A scene file becomes the room named by its file stem in the area
//! named by its folder: `scans/tile_7.laz` is `scans/tile_7`, written to
//! `OUT/scans/tile_7.blocks`. Two inputs that would write the same output
//! are refused, naming both.

use std::path::{Path, PathBuf};

use super::{RoomSource, SourceKind};
use crate::error::{Error, Result};
use crate::s3dis::prepare::find_rooms;
use crate::s3dis::run_arguments;
use crate::scenes::{SceneFormat, EXTENSIONS};

/// The area of scene files whose folder has no name (the root).
const UNNAMED_AREA: &str = "scenes";

/// The rooms of `inputs`, in the order given: an S3DIS input's rooms in
/// (area number, room name) order with `areas` kept (all when empty; scene
/// files have no area number and are all kept), a folder's scene files in
/// name order.
pub fn find_sources(inputs: &[PathBuf], areas: &[u32]) -> Result<Vec<RoomSource>> {
    if inputs.is_empty() {
        return Err(Error::invalid("no input given: name an S3DIS folder, scene files, folders of them or a glob"));
    }
    let mut sources = Vec::new();
    for input in inputs {
        for path in expand_glob(input)? {
            sources.extend(sources_of(&path, areas)?);
        }
    }
    refuse_duplicates(&sources)?;
    Ok(sources)
}

/// Checks the inputs and OUT before anything is made: each folder, and each
/// missing path that names no scene file, as an S3DIS RAW
/// ([`run_arguments::check_paths`]: a folder, not a single room, not OUT
/// itself), and OUT is not a file. Scene files and globs are named by
/// [`find_sources`] where they are wrong.
pub fn check_paths(inputs: &[PathBuf], out: &Path) -> Result<()> {
    for input in inputs {
        let named_scene = scene_format(input).is_some() || is_pattern(&input.to_string_lossy());
        if input.is_dir() || (!input.exists() && !named_scene) {
            run_arguments::check_paths(input, out)?;
        }
    }
    run_arguments::check_out(None, out)
}

fn is_pattern(text: &str) -> bool {
    text.contains(['*', '?'])
}

/// `input` itself, or the paths its last part matches as a glob (sorted).
fn expand_glob(input: &Path) -> Result<Vec<PathBuf>> {
    let Some(pattern) = input.file_name().map(|n| n.to_string_lossy().into_owned()).filter(|n| is_pattern(n)) else {
        return Ok(vec![input.to_path_buf()]);
    };
    let parent = input.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if is_pattern(&parent.to_string_lossy()) {
        return Err(Error::invalid(format!(
            "{}: only the last part of a path may hold * or ? (let the shell expand the rest)",
            input.display()
        )));
    }
    let entries = std::fs::read_dir(parent).map_err(|e| Error::io(parent, e))?;
    let mut matches: Vec<PathBuf> = entries
        .filter_map(|entry| entry.ok())
        .filter(|entry| glob_match(pattern.as_bytes(), entry.file_name().to_string_lossy().as_bytes()))
        .map(|entry| parent.join(entry.file_name()))
        .collect();
    matches.sort();
    if matches.is_empty() {
        return Err(Error::io(input, std::io::Error::new(std::io::ErrorKind::NotFound, "no file matches this pattern")));
    }
    Ok(matches)
}

/// Whether `name` matches `pattern` (`*`: any run of characters, `?`: one);
/// a leading dot is matched only by a dot, as shells do.
fn glob_match(pattern: &[u8], name: &[u8]) -> bool {
    if name.first() == Some(&b'.') && pattern.first() != Some(&b'.') {
        return false;
    }
    // Iterative matching with one backtrack point: linear in practice.
    let (mut p, mut n) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while n < name.len() {
        if p < pattern.len() && (pattern[p] == b'?' || pattern[p] == name[n]) {
            p += 1;
            n += 1;
        } else if p < pattern.len() && pattern[p] == b'*' {
            star = Some((p, n));
            p += 1;
        } else if let Some((sp, sn)) = star {
            p = sp + 1;
            n = sn + 1;
            star = Some((sp, sn + 1));
        } else {
            return false;
        }
    }
    pattern[p..].iter().all(|&c| c == b'*')
}

/// A scene file's format (a file whose extension a scene reader takes).
fn scene_format(path: &Path) -> Option<SceneFormat> {
    SceneFormat::of_path(path).filter(|format| *format != SceneFormat::S3disRoom)
}

fn scene_source(path: &Path) -> RoomSource {
    // `tile.las` is in the current folder: its parent is "" until canonical.
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let area = parent
        .canonicalize()
        .ok()
        .as_deref()
        .and_then(|parent| parent.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| UNNAMED_AREA.to_string());
    let name = path.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    RoomSource { area, name, path: path.to_path_buf(), kind: SourceKind::SceneFile }
}

/// The rooms of one input (after glob expansion).
fn sources_of(path: &Path, areas: &[u32]) -> Result<Vec<RoomSource>> {
    if path.is_file() {
        if scene_format(path).is_none() {
            return Err(Error::invalid(format!(
                "{} is a file, not a folder; RAW must be the dataset folder (holding Area_N), one Area_N folder or an output of collect, or a scene file ({EXTENSIONS})",
                path.display()
            )));
        }
        return Ok(vec![scene_source(path)]);
    }
    if !path.is_dir() {
        return Err(Error::io(path, std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder")));
    }
    let s3dis_error = match find_rooms(path, areas) {
        Ok(rooms) => return Ok(rooms),
        Err(error) => error,
    };
    let entries = std::fs::read_dir(path).map_err(|e| Error::io(path, e))?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && !p.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.')))
        .filter(|p| scene_format(p).is_some())
        .collect();
    if files.is_empty() {
        return Err(Error::invalid(format!("{s3dis_error}; nor scene files ({EXTENSIONS})")));
    }
    files.sort();
    Ok(files.iter().map(|file| scene_source(file)).collect())
}

/// Two sources with the same `area/name` would write the same output file.
fn refuse_duplicates(sources: &[RoomSource]) -> Result<()> {
    let mut seen: std::collections::HashMap<(&str, &str), &Path> = std::collections::HashMap::new();
    for source in sources {
        if let Some(first) = seen.insert((&source.area, &source.name), &source.path) {
            return Err(Error::invalid(format!(
                "{} and {} would both be prepared as {}/{}; rename one or give them in separate runs",
                first.display(),
                source.path.display(),
                source.area,
                source.name
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn globs_match_as_shells_do() {
        assert!(glob_match(b"*.laz", b"tile_1.laz"));
        assert!(glob_match(b"tile_?.laz", b"tile_1.laz"));
        assert!(!glob_match(b"tile_?.laz", b"tile_12.laz"));
        assert!(glob_match(b"*_*.l*", b"a_b.las"));
        assert!(!glob_match(b"*.laz", b"tile.las"));
        assert!(!glob_match(b"*.laz", b".hidden.laz"));
        assert!(glob_match(b"*", b"x"));
    }

    #[test]
    fn scene_files_take_their_folder_as_area_and_their_stem_as_name() {
        let dir = std::env::temp_dir().join(format!("contextnet3d-inputs-{}", std::process::id()));
        let scans = dir.join("scans");
        std::fs::create_dir_all(&scans).unwrap();
        for name in ["b.ply", "a.laz", "notes.md", ".hidden.ply"] {
            std::fs::write(scans.join(name), b"").unwrap();
        }
        let found = find_sources(std::slice::from_ref(&scans), &[]).unwrap();
        let names: Vec<(String, String)> = found.iter().map(|s| (s.area.clone(), s.name.clone())).collect();
        assert_eq!(names, [("scans".into(), "a".into()), ("scans".into(), "b".into())]);
        assert!(found.iter().all(|s| s.kind == SourceKind::SceneFile));
        let globbed = find_sources(&[scans.join("*.ply")], &[]).unwrap();
        assert_eq!(globbed.len(), 1);
        std::fs::write(scans.join("a.ply"), b"").unwrap();
        let error = find_sources(std::slice::from_ref(&scans), &[]).unwrap_err().to_string();
        assert!(error.contains("would both be prepared as scans/a"), "{error}");
        let error = find_sources(&[scans.join("notes.md")], &[]).unwrap_err().to_string();
        assert!(error.contains("is a file, not a folder; RAW must be"), "{error}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
