//! The totals of a run and its one-line summary, the same words from the
//! CLI and from Python.

use super::{Outcome, RoomDone};
use crate::s3dis::Action;

/// Totals of a run, for the summary line.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Summary {
    pub rooms: usize,
    /// Of `rooms`, those that came from scene files.
    pub scenes: usize,
    pub written: usize,
    pub skipped: usize,
    pub redone: usize,
    pub points: u64,
    pub blocks: usize,
    pub repaired_lines: usize,
    pub skipped_lines: usize,
}

pub fn summarize(rooms: &[RoomDone]) -> Summary {
    let mut s = Summary { rooms: rooms.len(), ..Summary::default() };
    for room in rooms {
        match room.outcome {
            Outcome::Written => s.written += 1,
            Outcome::Skipped => s.skipped += 1,
            Outcome::Redone(_) => s.redone += 1,
        }
        s.points += room.points;
        s.scenes += usize::from(room.scene);
        s.blocks += room.counts.len();
        s.repaired_lines += room.report.iter().filter(|r| r.action == Action::Repaired).count();
        s.skipped_lines += room.report.iter().filter(|r| r.action == Action::Skipped).count();
    }
    s
}

impl Summary {
    /// `N rooms (W written, S already done, R redone), P points` and, for a
    /// split (`blocks`), `, B blocks`: what both front ends print. Scene
    /// files are `scenes`; a run of both says `rooms and scenes`.
    pub fn line(&self, blocks: bool) -> String {
        let Summary { rooms, scenes, written, skipped, redone, points, .. } = self;
        let what = match *scenes {
            0 => "rooms",
            s if s == *rooms => "scenes",
            _ => "rooms and scenes",
        };
        let mut text = format!("{rooms} {what} ({written} written, {skipped} already done, {redone} redone), {points} points");
        if blocks {
            text.push_str(&format!(", {} blocks", self.blocks));
        }
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_calls_scene_files_scenes() {
        let line = |rooms, scenes| Summary { rooms, scenes, written: rooms, points: 10, ..Summary::default() }.line(false);
        assert_eq!(line(2, 0), "2 rooms (2 written, 0 already done, 0 redone), 10 points");
        assert_eq!(line(2, 2), "2 scenes (2 written, 0 already done, 0 redone), 10 points");
        assert_eq!(line(3, 1), "3 rooms and scenes (3 written, 0 already done, 0 redone), 10 points");
    }
}
