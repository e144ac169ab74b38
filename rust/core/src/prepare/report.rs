//! `report.tsv`: every line a run repaired or skipped, one row each, for
//! both front ends (the same bytes from the CLI and from Python).

use std::path::Path;

use super::RoomDone;
use crate::error::Result;
use crate::s3dis::store;

/// A TSV field, quoted the way CSV readers (polars, pandas) expect.
fn tsv_field(text: &str) -> String {
    if text.contains(['\t', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// Writes `report.tsv` (atomically): one row per repaired or skipped line,
/// columns area, room, file, line, action, text, detail.
pub fn write_report(path: &Path, rooms: &[RoomDone]) -> Result<()> {
    store::write_atomically(path, |out| {
        writeln!(out, "area\troom\tfile\tline\taction\ttext\tdetail")?;
        for room in rooms {
            for e in &room.report {
                writeln!(
                    out,
                    "{}\t{}\t{}\t{}\t{}\t{}\t{}",
                    tsv_field(&room.area),
                    tsv_field(&room.name),
                    tsv_field(&e.file.to_string_lossy()),
                    e.line,
                    e.action.as_str(),
                    tsv_field(&e.text),
                    tsv_field(&e.detail)
                )?;
            }
        }
        Ok(())
    })
}
