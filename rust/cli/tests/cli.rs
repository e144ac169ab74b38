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
fn stats_counts_a_scenes_own_labels_and_s3dis_rooms_by_class() {
    let dir = scratch("stats-labels");
    // A scan whose labels are LAS-style codes: 2 (ground) and 6 (building).
    let scans = dir.join("scans");
    fs::create_dir_all(&scans).unwrap();
    let lines: String = (0..3000)
        .map(|i| format!("{:.3} {:.3} {:.3} 10 20 30 {}\n", (i % 50) as f64 * 0.04, (i / 50) as f64 * 0.03, (i % 5) as f64 * 0.2, if i % 3 == 0 { 6 } else { 2 }))
        .collect();
    fs::write(scans.join("tile.txt"), lines).unwrap();
    let out = dir.join("out");
    let split = run(&["split", scans.to_str().unwrap(), out.to_str().unwrap(), "--num-point", "256", "--quiet"]);
    assert!(split.status.success(), "{}", text(&split.stderr));
    let listing = text(&run(&["stats", out.to_str().unwrap()]).stdout);
    assert!(listing.contains("per label:") && listing.contains("label 2") && listing.contains("label 6"), "{listing}");
    assert!(!listing.contains("floor") && !listing.contains("label 0"), "{listing}");
    // S3DIS rooms keep their 13 classes by name.
    room(&dir.join("raw"), 1, "office_1", "wall_1.txt", 500);
    let s3dis = text(&run(&["stats", dir.join("raw").to_str().unwrap()]).stdout);
    assert!(s3dis.contains("points per class:") && s3dis.contains("wall") && s3dis.contains("clutter"), "{s3dis}");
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

#[test]
fn a_damaged_room_file_fails_its_room_alone_naming_it() {
    let dir = scratch("damaged");
    let raw = dir.join("raw");
    room(&raw, 1, "office_1", "wall_1.txt", 2000);
    room(&raw, 1, "office_2", "wall_1.txt", 2000);
    let (rooms, out) = (dir.join("rooms"), dir.join("out"));
    assert!(run(&["collect", raw.to_str().unwrap(), rooms.to_str().unwrap(), "--quiet"]).status.success());
    let damaged = rooms.join("Area_1/office_1.room");
    let mut bytes = fs::read(&damaged).unwrap();
    bytes[72..80].fill(0xFF); // issue 11's reproducer: it panicked split (exit 101)
    fs::write(&damaged, &bytes).unwrap();
    let split = run(&["split", rooms.to_str().unwrap(), out.to_str().unwrap(), "--num-point", "256", "--quiet"]);
    assert_eq!(split.status.code(), Some(1), "{}", text(&split.stderr));
    let message = text(&split.stderr);
    assert!(message.contains("office_1.room") && message.contains("delete it and make it again"), "{message}");
    assert!(out.join("Area_1/office_2.blocks").is_file() && out.join("manifest.parquet").is_file());
    // A rerun of collect makes it again; the split then completes.
    let again = run(&["collect", raw.to_str().unwrap(), rooms.to_str().unwrap(), "--quiet"]);
    assert!(text(&again.stdout).contains("(0 written, 1 already done, 1 redone)"), "{}", text(&again.stdout));
    let split = run(&["split", rooms.to_str().unwrap(), out.to_str().unwrap(), "--num-point", "256", "--quiet"]);
    assert!(text(&split.stdout).contains("(1 written, 1 already done, 0 redone)"), "{}", text(&split.stdout));
    fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_rerun_redoes_a_room_whose_input_changed_or_whose_shard_has_a_flipped_byte() {
    let dir = scratch("stale");
    let raw = dir.join("raw");
    room(&raw, 1, "office_1", "wall_1.txt", 3000);
    room(&raw, 1, "office_2", "wall_1.txt", 3000);
    room(&raw, 1, "office_2", "beam_0.txt", 500);
    room(&raw, 1, "office_3", "wall_1.txt", 3000);
    let out = dir.join("out");
    let split = || run(&["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--num-point", "256", "--quiet"]);
    assert!(split().status.success());
    room(&raw, 1, "office_1", "wall_1.txt", 1000); // 2000 lines fewer
    fs::remove_file(raw.join("Area_1/office_2/Annotations/beam_0.txt")).unwrap();
    let shard = out.join("Area_1/office_3.blocks");
    let mut bytes = fs::read(&shard).unwrap();
    let at = bytes.len() - 3000; // inside the arrays
    bytes[at] ^= 0x40;
    fs::write(&shard, &bytes).unwrap();
    let again = split();
    let (stdout, stderr) = (text(&again.stdout), text(&again.stderr));
    assert!(stdout.contains("(0 written, 0 already done, 3 redone)"), "{stdout}");
    assert!(stderr.contains("office_1: redone (its input changed: wall_1.txt resized)"), "{stderr}");
    assert!(stderr.contains("office_2: redone (its input changed: beam_0.txt removed)"), "{stderr}");
    assert!(stderr.contains("office_3: redone (") && stderr.contains("does not match its checksum"), "{stderr}");
    assert!(text(&split().stdout).contains("(0 written, 3 already done, 0 redone)"));
    fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_second_run_into_a_locked_folder_exits_at_once_naming_the_first_or_waits_if_asked() {
    use contextnet3d_core::s3dis::output_lock::LockedOutput;
    let dir = scratch("lock");
    let raw = dir.join("raw");
    room(&raw, 1, "office_1", "wall_1.txt", 500);
    let out = dir.join("out");
    let lock = LockedOutput::acquire(&out, false, &mut |_| {}).unwrap();
    let refused = run(&["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--quiet"]);
    assert_eq!(refused.status.code(), Some(3));
    let message = text(&refused.stderr);
    assert!(message.contains(&format!("another run is writing to this folder (pid {}", std::process::id())), "{message}");
    assert!(!out.join("Area_1").exists());
    let log = dir.join("stderr.txt");
    let mut waiting = binary()
        .args(["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--quiet", "--wait-for-lock"])
        .stderr(fs::File::create(&log).unwrap())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while !fs::read_to_string(&log).unwrap().contains("waiting for the run") && start.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(waiting.try_wait().unwrap().is_none(), "it must wait while the folder is locked");
    drop(lock);
    assert!(waiting.wait().unwrap().success());
    assert!(out.join("Area_1/office_1.blocks").is_file());
    fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_arguments_are_refused_before_any_work_with_what_is_allowed() {
    let dir = scratch("arguments");
    let raw = dir.join("raw");
    room(&raw, 1, "office_1", "wall_1.txt", 200);
    let out = dir.join("out");
    let cases: [(&[&str], &str); 5] = [
        (&["--stride", "-0.5"], "--stride must be a number of metres > 0, got -0.5"),
        (&["--stride", "0.0001"], "the stride must be at least --block-size / 16 = 0.0625 m"),
        (&["--num-point", "3000000000"], "--num-point must be a whole number from 1 to 1048576, got 3000000000"),
        (&["--min-points", "-1"], "--min-points must be a whole number from 1 to 100000000, got -1"),
        (&["--seed", "-1"], "--seed must be a whole number from 0 to 18446744073709551615, got -1"),
    ];
    for (arguments, message) in cases {
        let mut all = vec!["split", raw.to_str().unwrap(), out.to_str().unwrap()];
        all.extend_from_slice(arguments);
        let refused = run(&all);
        assert_eq!(refused.status.code(), Some(2), "{arguments:?}");
        assert!(text(&refused.stderr).contains(message) && !text(&refused.stderr).contains("unexpected argument"), "{}", text(&refused.stderr));
    }
    let threads = run(&["--threads", "-2", "split", raw.to_str().unwrap(), out.to_str().unwrap()]);
    assert!(text(&threads.stderr).contains("--threads must be a whole number >= 1, got -2"), "{}", text(&threads.stderr));
    // (a .txt file is a scene split reads: a file of no scene format is refused)
    fs::write(dir.join("notes.md"), "x").unwrap();
    let file_raw = run(&["split", dir.join("notes.md").to_str().unwrap(), out.to_str().unwrap()]);
    assert!(text(&file_raw.stderr).contains("is a file, not a folder"), "{}", text(&file_raw.stderr));
    let one_room = run(&["collect", raw.join("Area_1/office_1").to_str().unwrap(), out.to_str().unwrap()]);
    assert!(text(&one_room.stderr).contains(&format!("give its area folder instead: {}", raw.join("Area_1").display())));
    let file_out = run(&["split", raw.to_str().unwrap(), dir.join("notes.md").to_str().unwrap()]);
    assert!(text(&file_out.stderr).contains("is a file; OUT must be a folder"), "{}", text(&file_out.stderr));
    assert_eq!(file_out.status.code(), Some(2));
    assert!(!out.exists(), "nothing is made when an argument is wrong");
    fs::remove_dir_all(dir).unwrap();
}

#[test]
fn off_a_terminal_a_run_draws_no_bar_and_prints_its_summary_line() {
    let dir = scratch("no-tty");
    room(&dir.join("raw"), 1, "office_1", "wall_1.txt", 500);
    let (raw, out) = (dir.join("raw"), dir.join("out"));
    // No --quiet: stderr is a pipe here, as in a CI log.
    let split = run(&["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--num-point", "64"]);
    assert!(split.status.success(), "{}", text(&split.stderr));
    assert_eq!(text(&split.stderr), "", "a bar or its redraws reached a log");
    let summary = text(&split.stdout);
    assert_eq!(summary.lines().count(), 1, "{summary}");
    assert!(summary.starts_with("split: 1 rooms (1 written, 0 already done, 0 redone)"), "{summary}");
    fs::remove_dir_all(dir).unwrap();
}

#[test]
fn stats_lists_every_damaged_shard_counts_the_others_and_exits_1() {
    let dir = scratch("stats-damaged");
    let raw = dir.join("raw");
    for k in 1..=3 {
        room(&raw, 1, &format!("office_{k}"), "wall_1.txt", 2000);
    }
    room(&raw, 2, "office_1", "wall_1.txt", 2000);
    let out = dir.join("out");
    assert!(run(&["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--num-point", "256", "--quiet"]).status.success());
    let whole = run(&["stats", out.to_str().unwrap()]);
    assert!(whole.status.success(), "{}", text(&whole.stderr));
    // Two shards damaged in two ways: a header field, and one payload byte
    // (found by its checksum).
    let header = out.join("Area_1/office_1.blocks");
    let mut bytes = fs::read(&header).unwrap();
    bytes[72..80].fill(0xFF);
    fs::write(&header, &bytes).unwrap();
    let payload = out.join("Area_1/office_3.blocks");
    let mut bytes = fs::read(&payload).unwrap();
    let at = bytes.len() - 100;
    bytes[at] ^= 0x01;
    fs::write(&payload, &bytes).unwrap();
    let stats = run(&["stats", out.to_str().unwrap()]);
    let (stdout, stderr) = (text(&stats.stdout), text(&stats.stderr));
    assert_eq!(stats.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("2 shards could not be read and are not counted above:"), "{stderr}");
    for (name, path) in [("Area_1/office_1", &header), ("Area_1/office_3", &payload)] {
        let line = stderr.lines().find(|l| l.starts_with(&format!("  {name}: "))).unwrap_or_else(|| panic!("{name} not listed: {stderr}"));
        assert!(line.contains(&path.display().to_string()) && line.contains("delete it and make it again"), "{line}");
    }
    assert!(stderr.contains("checksum"), "{stderr}");
    // The good shards are still counted: one room in Area_1, one in Area_2,
    // with the rows the undamaged run printed for Area_2.
    let row = |listing: &str, area: &str| listing.lines().find(|l| l.starts_with(area)).map(str::to_string);
    let area_1: Vec<String> = row(&stdout, "Area_1 ").unwrap().split_whitespace().map(str::to_string).collect();
    assert_eq!(area_1[1], "1", "{stdout}");
    assert_eq!(row(&stdout, "Area_2 "), row(&text(&whole.stdout), "Area_2 "), "{stdout}");
    fs::remove_dir_all(dir).unwrap();
}

#[test]
fn version_is_the_workspace_version() {
    // The workspace manifest read as text: the one place the version is kept.
    let manifest = fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../Cargo.toml")).unwrap();
    let section = &manifest[manifest.find("[workspace.package]").unwrap()..];
    let line = section.lines().find(|l| l.trim_start().starts_with("version")).unwrap();
    let version = line.split('"').nth(1).unwrap();
    let shown = run(&["--version"]);
    assert!(shown.status.success());
    assert_eq!(text(&shown.stdout).trim(), format!("contextnet3d-blocks {version}"));
}

#[test]
fn a_report_that_cannot_be_written_is_said_after_the_failed_rooms_and_keeps_the_shards() {
    let dir = scratch("report-blocked");
    let raw = dir.join("raw");
    room(&raw, 1, "office_1", "wall_1.txt", 2000);
    let bad = raw.join("Area_1/office_2/Annotations");
    fs::create_dir_all(&bad).unwrap();
    fs::write(bad.join("door_1.txt"), "1 2 3 4 5 6\n1 2 3 4 5\n").unwrap();
    let out = dir.join("out");
    // A folder where the report goes: its temporary cannot be renamed onto it.
    fs::create_dir_all(out.join("report.tsv")).unwrap();
    fs::write(out.join("report.tsv/kept.txt"), "mine").unwrap();
    let split = run(&["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--num-point", "256", "--quiet"]);
    let stderr = text(&split.stderr);
    assert_eq!(split.status.code(), Some(3), "{stderr}");
    let failed = stderr.find("  Area_1/office_2: ").unwrap_or_else(|| panic!("the failed room is not listed: {stderr}"));
    assert!(stderr.contains("door_1.txt, line 2"), "{stderr}");
    let unwritten = stderr.find("report.tsv").unwrap();
    assert!(failed < stderr.rfind("error: ").unwrap() && unwritten > 0, "{stderr}");
    assert!(stderr.contains("rerun the same command"), "{stderr}");
    assert!(text(&split.stdout).contains("split: 1 rooms (1 written"), "{}", text(&split.stdout));
    assert!(out.join("Area_1/office_1.blocks").is_file() && out.join("manifest.parquet").is_file());
    assert_eq!(fs::read_to_string(out.join("report.tsv/kept.txt")).unwrap(), "mine");
    let leftovers: Vec<_> = fs::read_dir(&out).unwrap().flatten().filter(|e| e.file_name().to_string_lossy().contains(".tmp-")).collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_thread_count_over_the_bound_is_refused_naming_threads_or_the_variable() {
    let dir = scratch("threads");
    let raw = dir.join("raw");
    room(&raw, 1, "office_1", "wall_1.txt", 200);
    let out = dir.join("out");
    for asked in ["100000", "1180591620717411303424"] {
        let refused = run(&["--threads", asked, "split", raw.to_str().unwrap(), out.to_str().unwrap(), "--quiet"]);
        let stderr = text(&refused.stderr);
        assert_eq!(refused.status.code(), Some(2), "{stderr}");
        assert!(stderr.starts_with("error: --threads asks for ") && stderr.contains("use at most"), "{stderr}");
    }
    let from_env = binary()
        .env("CONTEXTNET3D_NUM_THREADS", "100000")
        .args(["split", raw.to_str().unwrap(), out.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    let stderr = text(&from_env.stderr);
    assert_eq!(from_env.status.code(), Some(2), "{stderr}");
    assert!(stderr.starts_with("error: CONTEXTNET3D_NUM_THREADS=\"100000\" asks for 100000 worker threads"), "{stderr}");
    assert!(!stderr.contains("failed"), "refused up front, not by each room: {stderr}");
    assert!(!out.exists(), "nothing is made when the thread count is wrong");
    fs::remove_dir_all(dir).unwrap();
}
