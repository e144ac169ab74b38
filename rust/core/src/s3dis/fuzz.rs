//! Property-based fuzzing of the S3DIS text parser (proptest, on stable).
//!
//! Inputs are lines strung from pieces that real and damaged copies hold
//! (numbers of every form the syntax allows, huge exponents, `inf`/`nan`,
//! control bytes, NUL, non-ASCII, CR, tabs) and raw random bytes. Every
//! target checks that nothing panics and that the paths agree: the fast
//! paths equal the general one wherever they answer, every point is finite
//! and within float32's range, and a point's line found again by
//! `line_of_point` gives that very point.
//!
//! `cargo test` runs each target for proptest's default 256 cases; the long
//! run sets `PROPTEST_CASES` (see docs/reliability.md):
//!
//!     PROPTEST_CASES=1000000 cargo test --release -p contextnet3d-core s3dis::fuzz

use proptest::prelude::*;

use super::parse::{self, Point, Repair, MAX_COORDINATE};
use super::room::{line_of_point, parse_chunk, point_of_line};
use super::BadLinePolicy;

/// One field-like piece of a line.
fn piece() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        4 => "-?[0-9]{1,8}(\\.[0-9]{0,8})?".prop_map(String::into_bytes),
        2 => "[0-9]{1,3}(\\.0{1,6})?".prop_map(String::into_bytes),
        1 => "[+-]?[0-9]{0,3}\\.?[0-9]{0,3}[eE][+-]?[0-9]{1,3}".prop_map(String::into_bytes),
        1 => "[0-9]{14,20}(\\.[0-9]{1,4})?".prop_map(String::into_bytes),
        1 => prop::sample::select(vec!["inf", "-inf", "nan", "NaN", "infinity", "1e39", "3.4028235e38", "-3.4028236e38", "1e38", "256", "-0", ".", "-", "+", "1.2.3"])
            .prop_map(|s| s.as_bytes().to_vec()),
        1 => prop::collection::vec(any::<u8>(), 0..4),
    ]
}

/// Separators, line ends and damage between pieces.
fn gap() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        12 => Just(b" ".to_vec()),
        1 => prop::sample::select(vec![&b"  "[..], b"\t", b"\r", b"\x00", b"\x03", b"\x10", b"\x16", b"\x7f", b"\xc3\xa9", b"\xff", b""]).prop_map(<[u8]>::to_vec),
    ]
}

/// A line: mostly six pieces, sometimes fewer or more, with its end.
fn line() -> impl Strategy<Value = Vec<u8>> {
    (prop::collection::vec((piece(), gap()), 0..9), prop::sample::select(vec![&b"\n"[..], b"\n", b"\n", b"\r\n", b" \n", b"\x00\n", b""])).prop_map(|(fields, end)| {
        let mut line = Vec::new();
        for (k, (piece, gap)) in fields.iter().enumerate() {
            if k > 0 {
                line.extend_from_slice(gap);
            }
            line.extend_from_slice(piece);
        }
        line.extend_from_slice(end);
        line
    })
}

/// A file-like buffer of lines, or raw bytes.
fn text() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        4 => prop::collection::vec(line(), 0..12).prop_map(|lines| lines.concat()),
        1 => prop::collection::vec(any::<u8>(), 0..200),
    ]
}

fn sound(point: &Point) -> bool {
    point.xyz.iter().all(|v| v.is_finite() && v.abs() <= MAX_COORDINATE)
}

proptest! {
    /// One line through every path: general, repair, and both fast paths.
    #[test]
    fn fuzz_one_line_never_panics_and_the_paths_agree(line in line()) {
        let bare = line.strip_suffix(b"\n").unwrap_or(&line);
        let general = parse::parse_line(bare);
        if let Ok(point) = &general {
            prop_assert!(sound(point));
        }
        match parse::repair_line(bare) {
            Repair::Repaired { point, detail } => {
                prop_assert!(sound(&point));
                prop_assert!(!detail.is_empty());
            }
            Repair::Failed { detail } => prop_assert!(!detail.is_empty()),
        }
        // The fast paths, where they answer, give the general path's point
        // (a line without control bytes; others the fast paths refuse).
        let mut padded = line.clone();
        padded.resize(padded.len() + 80, b'\n');
        for (point, next) in [parse::parse_plain_line(&line, 0), parse::parse_word_line(&padded, 0)].into_iter().flatten() {
            prop_assert_eq!(Ok(point), general.clone());
            // The end of the line, or one past it into the padding.
            prop_assert!(next <= line.len() + 1);
        }
    }

    /// A chunk of lines as the reader parses it, both policies.
    #[test]
    fn fuzz_a_chunk_never_panics_and_its_points_are_found_again(bytes in text()) {
        let skipped = parse_chunk(&bytes, BadLinePolicy::Skip);
        let lines = bytes.split(|&b| b == b'\n').count() as u64 - u64::from(bytes.last() == Some(&b'\n') || bytes.is_empty());
        prop_assert_eq!(skipped.lines, lines);
        prop_assert!(skipped.points.len() as u64 <= lines);
        for point in &skipped.points {
            prop_assert!(sound(point));
        }
        for issue in &skipped.issues {
            prop_assert!(issue.local_line >= 1 && issue.local_line <= lines);
        }
        // Each point's line, found again as errors find it, gives the point.
        for (k, point) in skipped.points.iter().enumerate() {
            let number = line_of_point(&bytes, k);
            prop_assert!(number.is_some(), "point {} not found again", k);
            let line = bytes.split(|&b| b == b'\n').nth(number.unwrap() as usize - 1).unwrap();
            prop_assert_eq!(point_of_line(line), Some(*point));
        }
        // Under "error" parsing stops at the first failed line; before it,
        // the same points.
        let strict = parse_chunk(&bytes, BadLinePolicy::Error);
        prop_assert!(strict.points.len() <= skipped.points.len());
        prop_assert_eq!(&skipped.points[..strict.points.len()], &strict.points[..]);
    }
}
