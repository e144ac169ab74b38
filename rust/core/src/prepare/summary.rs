//! The totals of a run and its one-line summary, the same words from the
//! CLI and from Python.

use super::{Outcome, RoomDone};
use crate::s3dis::Action;

/// Totals of a run, for the summary line.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Summary {
    pub rooms: usize,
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
        s.blocks += room.counts.len();
        s.repaired_lines += room.report.iter().filter(|r| r.action == Action::Repaired).count();
        s.skipped_lines += room.report.iter().filter(|r| r.action == Action::Skipped).count();
    }
    s
}

impl Summary {
    /// `N rooms (W written, S already done, R redone), P points` and, for a
    /// split (`blocks`), `, B blocks`: what both front ends print.
    pub fn line(&self, blocks: bool) -> String {
        let Summary { rooms, written, skipped, redone, points, .. } = self;
        let mut text = format!("{rooms} rooms ({written} written, {skipped} already done, {redone} redone), {points} points");
        if blocks {
            text.push_str(&format!(", {} blocks", self.blocks));
        }
        text
    }
}
