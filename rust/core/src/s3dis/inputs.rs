//! What a prepared file was made from, so that a rerun notices changed input.
//!
//! A room's fingerprint is one line per entry of its `Annotations/` folder
//! (every entry, not only those the reader takes, so that a file added under
//! any name counts), or the one cached `.room` file it was read from:
//! `name TAB size TAB modification time in ns` (`? ?` where the entry cannot
//! be examined, as a dangling link). It is taken before the room is read, so
//! a file changed while it is being read makes the next run redo the room.
//! Sizes and times are what `make` and `rsync` trust; the time in
//! nanoseconds catches a rewrite of the same size.

use std::path::Path;
use std::time::UNIX_EPOCH;

use super::prepare::{RoomSource, SourceKind};
use crate::error::{Error, Result};

/// The metadata key of a fingerprint line (it repeats, one per file).
pub const KEY: &str = "input";

fn line(name: &str, path: &Path) -> String {
    let name = name.replace(['\t', '\n', '\r'], " ");
    match std::fs::metadata(path) {
        Ok(meta) => {
            let mtime = meta
                .modified()
                .ok()
                .and_then(|t| t.duration_since(UNIX_EPOCH).ok())
                .map_or_else(|| "?".to_string(), |d| d.as_nanos().to_string());
            format!("{name}\t{}\t{mtime}", meta.len())
        }
        Err(_) => format!("{name}\t?\t?"),
    }
}

/// The fingerprint of a room's input, in name order.
pub fn fingerprint(source: &RoomSource) -> Result<Vec<String>> {
    if source.kind != SourceKind::RawRoom {
        let name = source.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        return Ok(vec![line(&name, &source.path)]);
    }
    let annotations = source.path.join("Annotations");
    let entries = std::fs::read_dir(&annotations).map_err(|e| Error::io(&annotations, e))?;
    let mut lines = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(&annotations, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        lines.push((name.clone(), line(&name, &entry.path())));
    }
    lines.sort();
    Ok(lines.into_iter().map(|(_, line)| line).collect())
}

/// Sum of the sizes in a fingerprint (bytes of input).
pub fn total_size(fingerprint: &[String]) -> u64 {
    fingerprint.iter().filter_map(|l| l.split('\t').nth(1)?.parse::<u64>().ok()).sum()
}

/// What differs between a recorded fingerprint and today's, in words (the
/// first few names), or `None` when they agree.
pub fn describe_change(recorded: &[String], now: &[String]) -> Option<String> {
    if recorded == now {
        return None;
    }
    if recorded.is_empty() {
        return Some("the file does not record what it was made from (made by an older version)".into());
    }
    let name = |l: &String| l.split('\t').next().unwrap_or_default().to_string();
    let before: std::collections::BTreeMap<String, &String> = recorded.iter().map(|l| (name(l), l)).collect();
    let after: std::collections::BTreeMap<String, &String> = now.iter().map(|l| (name(l), l)).collect();
    let mut changes = Vec::new();
    for (file, line) in &after {
        match before.get(file) {
            None => changes.push(format!("{file} added")),
            Some(old) if old != line => {
                let size = |l: &str| l.split('\t').nth(1).map(str::to_string);
                let what = if size(old) != size(line) { "resized" } else { "modified" };
                changes.push(format!("{file} {what}"));
            }
            Some(_) => {}
        }
    }
    changes.extend(before.keys().filter(|f| !after.contains_key(*f)).map(|f| format!("{f} removed")));
    const SHOWN: usize = 3;
    let more = changes.len().saturating_sub(SHOWN);
    changes.truncate(SHOWN);
    let mut text = changes.join(", ");
    if more > 0 {
        text.push_str(&format!(" and {more} more"));
    }
    Some(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(entries: &[(&str, u64, u64)]) -> Vec<String> {
        entries.iter().map(|(n, s, t)| format!("{n}\t{s}\t{t}")).collect()
    }

    #[test]
    fn a_change_is_named_added_removed_resized_or_modified() {
        let old = lines(&[("beam_1.txt", 10, 5), ("wall_1.txt", 20, 5), ("door_1.txt", 30, 5)]);
        assert_eq!(describe_change(&old, &old), None);
        let new = lines(&[("beam_1.txt", 10, 6), ("wall_1.txt", 19, 7), ("chair_1.txt", 1, 1)]);
        assert_eq!(
            describe_change(&old, &new).unwrap(),
            "beam_1.txt modified, chair_1.txt added, wall_1.txt resized and 1 more"
        );
        assert!(describe_change(&[], &new).unwrap().contains("older version"));
        assert_eq!(total_size(&new), 30);
    }
}
