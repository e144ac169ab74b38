//! The binary as a shell user meets it: outputs, rerun, exit codes, messages.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn binary() -> Command {
    Command::new(env!("CARGO_BIN_EXE_contextnet3d-blocks"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("c3d-cli-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// Area_<area>/<room>/Annotations/<file> with `lines` points on a grid.
fn room(root: &Path, area: u32, room: &str, file: &str, lines: usize) {
    let dir = root.join(format!("Area_{area}")).join(room).join("Annotations");
    fs::create_dir_all(&dir).unwrap();
    let text: String = (0..lines)
        .map(|i| format!("{:.3} {:.3} {:.3} {} 20 30\n", (i % 40) as f64 * 0.07, (i / 40) as f64 * 0.05, (i % 7) as f64 * 0.3, i % 256))
        .collect();
    fs::write(dir.join(file), text).unwrap();
}

fn run(args: &[&str]) -> Output {
    binary().args(args).output().unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn split_writes_shards_manifest_and_report_then_a_rerun_skips_them() {
    let dir = scratch("split");
    room(&dir.join("raw"), 2, "office_1", "wall_1.txt", 3000);
    room(&dir.join("raw"), 10, "hallway_1", "floor_1.txt", 3000);
    let (raw, out) = (dir.join("raw"), dir.join("out"));
    let first = run(&["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--num-point", "256", "--quiet"]);
    assert!(first.status.success(), "{}", text(&first.stderr));
    assert!(text(&first.stdout).contains("2 rooms (2 written, 0 already done, 0 redone)"), "{}", text(&first.stdout));
    for file in ["Area_2/office_1.blocks", "Area_10/hallway_1.blocks", "manifest.parquet", "report.tsv"] {
        assert!(out.join(file).is_file(), "{file}");
    }
    assert_eq!(&fs::read(out.join("manifest.parquet")).unwrap()[..4], b"PAR1");
    let again = run(&["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--num-point", "256", "--quiet"]);
    assert!(text(&again.stdout).contains("(0 written, 2 already done, 0 redone)"), "{}", text(&again.stdout));
    let stats = run(&["stats", out.to_str().unwrap()]);
    let listing = text(&stats.stdout);
    // Areas in numeric order: Area_2 before Area_10.
    assert!(listing.find("Area_2").unwrap() < listing.find("Area_10").unwrap(), "{listing}");
    fs::remove_dir_all(dir).unwrap();
}

#[test]
fn exit_codes_tell_data_usage_and_io_errors_apart() {
    let dir = scratch("codes");
    let raw = dir.join("raw");
    room(&raw, 1, "office_1", "wall_1.txt", 500);
    let bad = raw.join("Area_1/office_2/Annotations");
    fs::create_dir_all(&bad).unwrap();
    fs::write(bad.join("door_1.txt"), "1 2 3 4 5 6\n1 2 3 4 5\n").unwrap();
    let out = dir.join("out");
    let data = run(&["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--quiet"]);
    assert_eq!(data.status.code(), Some(1));
    let message = text(&data.stderr);
    assert!(message.contains("door_1.txt, line 2") && message.contains("--on-bad-line skip"), "{message}");
    let skipped = run(&["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--quiet", "--on-bad-line", "skip"]);
    assert_eq!(skipped.status.code(), Some(0), "{}", text(&skipped.stderr));
    assert!(text(&skipped.stdout).contains("0 lines repaired, 1 skipped"), "{}", text(&skipped.stdout));
    assert_eq!(run(&["split", "/no/such/folder", out.to_str().unwrap()]).status.code(), Some(3));
    assert_eq!(run(&["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--stride", "-1"]).status.code(), Some(2));
    assert_eq!(run(&["split", raw.to_str().unwrap()]).status.code(), Some(2));
    fs::remove_dir_all(dir).unwrap();
}

/// A room whose one annotation file has a good grid of points and then `extra`.
fn room_with_line(root: &Path, extra: &str) -> PathBuf {
    room(root, 1, "office_1", "wall_1.txt", 500);
    let file = root.join("Area_1/office_1/Annotations/wall_1.txt");
    let mut text = fs::read_to_string(&file).unwrap();
    text.push_str(extra);
    fs::write(&file, text).unwrap();
    file
}

#[test]
fn an_absurd_extent_fails_its_room_with_file_and_line_as_a_data_error() {
    // One line 1e38 m away: the grid cannot be counted. Before, the cast
    // saturated, +1 wrapped, and the room was written with 0 blocks, exit 0.
    let dir = scratch("absurd");
    let raw = dir.join("raw");
    room_with_line(&raw, "1e38 1 2 3 4 5\n");
    let out = dir.join("out");
    let result = run(&["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--quiet"]);
    let message = text(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "{message}");
    assert!(message.contains("wall_1.txt, line 501") && message.contains("metres"), "{message}");
    assert!(!out.join("Area_1/office_1.blocks").exists());
    fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_value_beyond_float32_is_a_bad_line_not_a_usage_error() {
    let dir = scratch("f32");
    let raw = dir.join("raw");
    room_with_line(&raw, "1e39 1 2 3 4 5\n");
    let out = dir.join("out");
    let result = run(&["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--quiet"]);
    let message = text(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "{message}");
    assert!(message.contains("wall_1.txt, line 501") && message.contains("float32"), "{message}");
    // Skipped and reported when asked; the room's other points are kept.
    let skipped = run(&["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--quiet", "--on-bad-line", "skip"]);
    assert_eq!(skipped.status.code(), Some(0), "{}", text(&skipped.stderr));
    assert!(text(&skipped.stdout).contains("0 lines repaired, 1 skipped"), "{}", text(&skipped.stdout));
    fs::remove_dir_all(dir).unwrap();
}
