//! Parsing the `x y z r g b` lines of S3DIS annotation files.
//!
//! The hot path is a hand-rolled scanner: fields are split on spaces and tabs,
//! and a plain decimal such as `-15.609` is converted exactly (Clinger's fast
//! path: an integer mantissa of at most 15 digits divided by an exact power of
//! ten is correctly rounded in IEEE arithmetic). Anything else (exponents,
//! long mantissas) goes to `str::parse::<f64>`, which is also correctly
//! rounded, so the result always equals a correct float64 parse.
//!
//! Lines that fail go to [`repair_line`], which applies the rule of the
//! reference doc: a control byte is repaired where exactly one reading —
//! deleting it, or reading it as a space — gives 6 valid numbers.

/// One parsed point: raw coordinates (metres, float64) and colour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    pub xyz: [f64; 3],
    pub rgb: [u8; 3],
}

/// Exact powers of ten in float64 (10^22 is the largest exact one).
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

#[inline]
fn is_blank(byte: u8) -> bool {
    byte == b' ' || byte == b'\t' || byte == b'\r'
}

/// Bytes that stand for nothing visible: ASCII control characters other than
/// tab, line feed and carriage return, and DEL. These are the bytes the
/// repair rule may delete or read as a space.
#[inline]
pub fn is_control(byte: u8) -> bool {
    (byte < 0x20 && byte != b'\t' && byte != b'\n' && byte != b'\r') || byte == 0x7f
}

/// A line holding only spaces, tabs, carriage returns and NUL bytes carries no
/// point (blank lines, padding at the end of a file) and is skipped silently.
pub fn is_empty_line(line: &[u8]) -> bool {
    line.iter().all(|&b| is_blank(b) || b == 0)
}

/// A number token as float64, or `None` when it is not a finite number.
#[inline]
pub(crate) fn parse_number(token: &[u8]) -> Option<f64> {
    let (negative, digits) = match token.first()? {
        b'-' => (true, &token[1..]),
        b'+' => (false, &token[1..]),
        _ => (false, token),
    };
    let mut mantissa: u64 = 0;
    let mut count = 0usize;
    let mut fraction = 0usize;
    let mut seen_point = false;
    let mut simple = !digits.is_empty();
    for &byte in digits {
        match byte {
            b'0'..=b'9' => {
                mantissa = mantissa.wrapping_mul(10).wrapping_add(u64::from(byte - b'0'));
                count += 1;
                if seen_point {
                    fraction += 1;
                }
            }
            b'.' if !seen_point => seen_point = true,
            _ => {
                simple = false;
                break;
            }
        }
    }
    if simple && count > 0 && count <= 15 {
        let value = mantissa as f64 / POW10[fraction];
        return Some(if negative { -value } else { value });
    }
    // General syntax (exponents, long mantissas): the standard library's
    // correctly rounded parser. It also accepts "inf" and "nan", refused here.
    let text = std::str::from_utf8(token).ok()?;
    let value: f64 = text.parse().ok()?;
    value.is_finite().then_some(value)
}

/// The largest coordinate magnitude accepted: float32's largest finite value.
/// A room keeps float32 coordinates; anything beyond would become infinite.
pub const MAX_COORDINATE: f64 = f32::MAX as f64;

/// A coordinate token: a finite number within float32's range.
#[inline]
fn parse_coordinate(token: &[u8], field: usize) -> Result<f64, LineFault> {
    let value = parse_number(token).ok_or(LineFault::BadField(field))?;
    if value.abs() > MAX_COORDINATE {
        return Err(LineFault::OutOfRange(field));
    }
    Ok(value)
}

/// A colour channel: an integer 0-255, also when written as a float such as
/// `106.000000`. Fractions and values outside 0-255 are refused.
#[inline]
pub(crate) fn parse_channel(token: &[u8]) -> Option<u8> {
    if !token.is_empty() && token.len() <= 3 && token.iter().all(u8::is_ascii_digit) {
        let value = token.iter().fold(0u32, |v, &d| v * 10 + u32::from(d - b'0'));
        return u8::try_from(value).ok();
    }
    let value = parse_number(token)?;
    (value.fract() == 0.0 && (0.0..=255.0).contains(&value)).then_some(value as u8)
}

/// Why a line is not a point.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LineFault {
    /// The line has this many fields instead of 6.
    FieldCount(usize),
    /// Field `index` (0-based) is not a valid number for its column.
    BadField(usize),
    /// Coordinate `index` (0-based) is a finite number beyond float32's range
    /// (a room keeps float32 coordinates, where it would become infinite).
    OutOfRange(usize),
}

impl LineFault {
    pub fn describe(&self, line: &[u8]) -> String {
        const COLUMNS: [&str; 6] = ["x", "y", "z", "r", "g", "b"];
        let token = |i: usize| {
            line.split(|&b| b == b' ' || b == b'\t').filter(|t| !t.is_empty()).nth(i).unwrap_or_default()
        };
        match self {
            LineFault::FieldCount(n) => {
                format!("expected 6 numbers (x y z r g b), found {n} fields")
            }
            LineFault::OutOfRange(i) => format!(
                "field {} ({}) is {:?}, beyond float32's range (magnitude at most {:e}); coordinates are metres",
                i + 1,
                COLUMNS[*i],
                escape(token(*i)),
                f32::MAX
            ),
            LineFault::BadField(i) => {
                let token = token(*i);
                let kind = if *i < 3 { "a finite number" } else { "an integer 0-255" };
                format!(
                    "field {} ({}) is {:?}, not {kind}",
                    i + 1,
                    COLUMNS[*i],
                    escape(token)
                )
            }
        }
    }
}

/// Parses one line (without its `\n`) strictly: 6 fields separated by spaces
/// or tabs, trailing whitespace and `\r` allowed.
#[inline]
pub fn parse_line(line: &[u8]) -> Result<Point, LineFault> {
    let mut xyz = [0.0f64; 3];
    let mut rgb = [0u8; 3];
    let mut field = 0usize;
    let mut position = 0usize;
    let length = line.len();
    loop {
        while position < length && is_blank(line[position]) {
            position += 1;
        }
        if position >= length {
            break;
        }
        let start = position;
        while position < length && !is_blank(line[position]) {
            position += 1;
        }
        let token = &line[start..position];
        match field {
            0..=2 => xyz[field] = parse_coordinate(token, field)?,
            3..=5 => rgb[field - 3] = parse_channel(token).ok_or(LineFault::BadField(field))?,
            _ => {}
        }
        field += 1;
    }
    if field != 6 {
        return Err(LineFault::FieldCount(field));
    }
    Ok(Point { xyz, rgb })
}

/// The hot path: parses the plain line that starts at `start` in one scan
/// and returns the point and the start of the next line. Only the common
/// form is accepted here (fields of `[-]digits[.digits]`, integer colours or
/// `106.000`, spaces or tabs, optional `\r`); anything else returns `None`
/// and the caller takes the general path ([`parse_line`], [`repair_line`]),
/// which gives the same value for every line this accepts.
#[inline]
pub fn parse_plain_line(bytes: &[u8], start: usize) -> Option<(Point, usize)> {
    let length = bytes.len();
    let mut at = start;
    let mut xyz = [0.0f64; 3];
    let mut rgb = [0u8; 3];
    for field in 0..6 {
        while at < length && (bytes[at] == b' ' || bytes[at] == b'\t') {
            at += 1;
        }
        let colour = field >= 3;
        let negative = at < length && bytes[at] == b'-';
        if negative {
            if colour {
                return None;
            }
            at += 1;
        }
        let first = at;
        let mut mantissa = 0u64;
        while at < length {
            let digit = bytes[at].wrapping_sub(b'0');
            if digit >= 10 {
                break;
            }
            mantissa = mantissa.wrapping_mul(10).wrapping_add(u64::from(digit));
            at += 1;
        }
        let mut digits = at - first;
        let mut fraction = 0usize;
        if at < length && bytes[at] == b'.' {
            at += 1;
            let point = at;
            while at < length {
                let digit = bytes[at].wrapping_sub(b'0');
                if digit >= 10 {
                    break;
                }
                if colour {
                    if digit != 0 {
                        return None; // a fractional colour: refused by the general path
                    }
                } else {
                    mantissa = mantissa.wrapping_mul(10).wrapping_add(u64::from(digit));
                }
                at += 1;
            }
            fraction = at - point;
            digits += fraction;
        }
        if digits == 0 || digits > 15 {
            return None;
        }
        if at < length && !matches!(bytes[at], b' ' | b'\t' | b'\r' | b'\n') {
            return None;
        }
        if colour {
            // An integer (any zero fraction was not accumulated): no float work.
            rgb[field - 3] = u8::try_from(mantissa).ok()?;
        } else {
            let magnitude = mantissa as f64 / POW10[fraction];
            xyz[field] = if negative { -magnitude } else { magnitude };
        }
    }
    while at < length && matches!(bytes[at], b' ' | b'\t' | b'\r') {
        at += 1;
    }
    let next = if at == length {
        at
    } else if bytes[at] == b'\n' {
        at + 1
    } else {
        return None; // a seventh field, or stray bytes
    };
    Some((Point { xyz, rgb }, next))
}

/// Exact powers of ten as integers, for joining a number's two digit runs.
const POW10_INT: [u64; 8] = [1, 10, 100, 1_000, 10_000, 100_000, 1_000_000, 10_000_000];

/// The 8 bytes at `at` as a little-endian word (the first byte lowest).
#[inline]
fn word(bytes: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"))
}

/// A run of digits at the start of an ASCII word: how many (0-8), and their
/// value when there are fewer than 8 (the caller refuses 8: the run may go on).
///
/// Per byte, `c ^ 0x30` is the digit's value for `'0'..='9'` and 10 or more
/// for every other ASCII byte; adding `0x76` sets a byte's top bit exactly
/// when it is 10 or more, and carries into no other byte as every byte is
/// below 0x80. The digits' value is Lemire's eight-digit conversion after
/// shifting the run to the top of the word (zero digits in front).
#[inline]
fn digit_run(w: u64) -> (usize, u64) {
    let values = w ^ 0x3030_3030_3030_3030;
    let non_digits = values.wrapping_add(0x7676_7676_7676_7676) & 0x8080_8080_8080_8080;
    let count = (non_digits.trailing_zeros() / 8) as usize;
    if count == 0 || count == 8 {
        return (count, 0);
    }
    let mut v = values << (8 * (8 - count));
    v = v.wrapping_mul(10).wrapping_add(v >> 8);
    v = ((v & 0x0000_00FF_0000_00FF).wrapping_mul(100 + (1_000_000 << 32))
        .wrapping_add(((v >> 16) & 0x0000_00FF_0000_00FF).wrapping_mul(1 + (10_000 << 32))))
        >> 32;
    (count, v)
}

/// The common S3DIS line, word by word: `[-]digits[.digits]` three times and
/// up to 3 integer digits three times, single spaces, then `\n` or `\r\n`.
/// Where the scalar loop of [`parse_plain_line`] takes a branch per digit
/// (mispredicted at the end of every number), this finds each run of digits
/// by bit tricks on 8 bytes at once. It gives up (`None`) on anything else,
/// and within 80 bytes of the end of `bytes` (it reads at most 68 bytes
/// past `start` for a line it accepts), and the caller takes
/// [`parse_plain_line`], whose result it equals wherever it gives one.
#[inline]
pub fn parse_word_line(bytes: &[u8], start: usize) -> Option<(Point, usize)> {
    if start + 80 > bytes.len() {
        return None;
    }
    let mut at = start;
    let mut xyz = [0.0f64; 3];
    for value in &mut xyz {
        let negative = bytes[at] == b'-';
        at += usize::from(negative);
        let w = word(bytes, at);
        if w & 0x8080_8080_8080_8080 != 0 {
            return None;
        }
        let (whole_digits, whole) = digit_run(w);
        if whole_digits == 8 {
            return None;
        }
        at += whole_digits;
        let (mut fraction_digits, mut fraction) = (0, 0);
        if bytes[at] == b'.' {
            let w = word(bytes, at + 1);
            if w & 0x8080_8080_8080_8080 != 0 {
                return None;
            }
            (fraction_digits, fraction) = digit_run(w);
            if fraction_digits == 8 {
                return None;
            }
            at += 1 + fraction_digits;
        }
        if whole_digits + fraction_digits == 0 || bytes[at] != b' ' {
            return None;
        }
        at += 1;
        // The same integer mantissa and division as the scalar path.
        let mantissa = whole * POW10_INT[fraction_digits] + fraction;
        let magnitude = mantissa as f64 / POW10[fraction_digits];
        *value = if negative { -magnitude } else { magnitude };
    }
    let mut rgb = [0u8; 3];
    for (k, channel) in rgb.iter_mut().enumerate() {
        let w = word(bytes, at);
        if w & 0x8080_8080_8080_8080 != 0 {
            return None;
        }
        let (digits, value) = digit_run(w);
        if digits == 0 || digits > 3 {
            return None;
        }
        *channel = u8::try_from(value).ok()?;
        at += digits;
        let end = bytes[at];
        if k < 2 {
            if end != b' ' {
                return None;
            }
            at += 1;
        } else if end == b'\n' {
            at += 1;
        } else if end == b'\r' && bytes[at + 1] == b'\n' {
            at += 2;
        } else {
            return None;
        }
    }
    Some((Point { xyz, rgb }, at))
}

/// The outcome of trying to repair a line that did not parse.
#[derive(Debug, Clone, PartialEq)]
pub enum Repair {
    /// Exactly one reading gives a point; `detail` says what was done.
    Repaired { point: Point, detail: String },
    /// No reading, or more than one, gives a point; `detail` says why.
    Failed { detail: String },
}

/// At most this many control bytes in a line are tried (2^k readings).
const MAX_CONTROL_BYTES: usize = 8;

/// Applies the repair rule to a line that [`parse_line`] refused, or that
/// holds control bytes.
pub fn repair_line(line: &[u8]) -> Repair {
    let controls: Vec<usize> = (0..line.len()).filter(|&i| is_control(line[i])).collect();
    if controls.is_empty() {
        let detail = match parse_line(line) {
            Err(fault) => fault.describe(line),
            Ok(_) => "line is valid".to_string(),
        };
        let detail = match line.iter().position(|&b| b >= 0x80) {
            Some(column) => format!(
                "{detail}; byte 0x{:02x} at column {} is not ASCII (not UTF-8 text of numbers)",
                line[column],
                column + 1
            ),
            None => detail,
        };
        return Repair::Failed { detail };
    }
    if controls.len() > MAX_CONTROL_BYTES {
        return Repair::Failed {
            detail: format!("{} control bytes in one line; not a damaged line but binary data", controls.len()),
        };
    }
    // Every reading: each control byte either deleted (bit 0) or a space (bit 1).
    let mut found: Vec<(Point, u32)> = Vec::new();
    let mut variant = Vec::with_capacity(line.len());
    for choice in 0u32..(1 << controls.len()) {
        variant.clear();
        let mut next = 0usize;
        for (k, &at) in controls.iter().enumerate() {
            variant.extend_from_slice(&line[next..at]);
            if choice & (1 << k) != 0 {
                variant.push(b' ');
            }
            next = at + 1;
        }
        variant.extend_from_slice(&line[next..]);
        if let Ok(point) = parse_line(&variant) {
            if !found.iter().any(|(p, _)| same_point(p, &point)) {
                found.push((point, choice));
            }
        }
    }
    let describe_choice = |choice: u32| {
        controls
            .iter()
            .enumerate()
            .map(|(k, &at)| {
                let how = if choice & (1 << k) != 0 { "read as a space" } else { "deleted" };
                format!("byte 0x{:02x} at column {} {how}", line[at], at + 1)
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    match found.as_slice() {
        [(point, choice)] => Repair::Repaired { point: *point, detail: describe_choice(*choice) },
        [] => Repair::Failed {
            detail: format!(
                "control byte{} {} and neither deleting nor reading as a space gives 6 numbers",
                if controls.len() == 1 { "" } else { "s" },
                controls.iter().map(|&at| format!("0x{:02x} at column {}", line[at], at + 1)).collect::<Vec<_>>().join(", ")
            ),
        },
        several => Repair::Failed {
            detail: format!(
                "ambiguous: {} readings give different points ({})",
                several.len(),
                several.iter().map(|(_, c)| describe_choice(*c)).collect::<Vec<_>>().join(" / ")
            ),
        },
    }
}

fn same_point(a: &Point, b: &Point) -> bool {
    a.rgb == b.rgb && a.xyz.iter().zip(&b.xyz).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// The line as readable text: printable ASCII as is, other bytes as `\xNN`.
pub fn escape(line: &[u8]) -> String {
    let mut text = String::with_capacity(line.len());
    for &byte in line {
        if (0x20..0x7f).contains(&byte) {
            text.push(byte as char);
        } else {
            text.push_str(&format!("\\x{byte:02x}"));
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(xyz: [f64; 3], rgb: [u8; 3]) -> Point {
        Point { xyz, rgb }
    }

    #[test]
    fn parses_plain_lines_exactly_like_the_standard_parser() {
        let p = parse_line(b"-15.609 39.505 2.214 71 64 54").unwrap();
        assert_eq!(p, point([-15.609, 39.505, 2.214], [71, 64, 54]));
        for text in ["0.1", "-0.000", "123456.789", "1e-3", "12345678901234567.5", "+2.5", ".5", "5."] {
            let want: f64 = text.parse().unwrap();
            assert_eq!(parse_number(text.as_bytes()).unwrap().to_bits(), want.to_bits(), "{text}");
        }
    }

    #[test]
    fn the_plain_fast_path_agrees_with_the_general_parser() {
        // (line, whether the fast path takes it: mantissas of up to 15 digits).
        let lines: &[(&[u8], bool)] = &[
            (b"-15.609 39.505 2.214 71 64 54\n", true),
            (b"1.0\t2.0 3.0 106.000000 7 255.0  \r\n", true),
            (b"0 0 0 0 0 0", true),
            (b"-0.5 .5 5. 1 2 3\n", true),
            (b"123456789012.3456 1 2 3 4 5\n", false),
        ];
        for &(line, taken) in lines {
            let general = parse_line(line.strip_suffix(b"\n").unwrap_or(line)).unwrap();
            let fast = parse_plain_line(line, 0);
            assert_eq!(fast.is_some(), taken, "{}", escape(line));
            if let Some((point, next)) = fast {
                assert_eq!(point, general, "{}", escape(line));
                assert_eq!(next, line.len());
            }
        }
        for bad in [&b"1 2 3 4 5\n"[..], b"1 2 3 4 5 6 7\n", b"1 2 3 256 5 6\n", b"1 2 3 4.5 5 6\n", b"1 2\x003 4 5 6\n", b"\n"] {
            assert!(parse_plain_line(bad, 0).is_none(), "{}", escape(bad));
        }
        let two = b"1 2 3 4 5 6\n7 8 9 10 11 12\n";
        let (_, next) = parse_plain_line(two, 0).unwrap();
        assert_eq!(parse_plain_line(two, next).unwrap().0.rgb, [10, 11, 12]);
    }

    #[test]
    fn the_word_path_equals_the_scalar_path_wherever_it_answers() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        // Pieces of lines, common and odd: lines are strung from them at random.
        let numbers = [
            "-15.609", "39.505", "2.214", "0", "-0.000", "5.", ".5", "-.5", "+2.5", "1234567.1234567",
            "12345678.5", "1.12345678", "99999999", "1e3", "-", ".", "", "3.1.4", "7a", "0.0000001",
        ];
        let channels = ["71", "0", "255", "256", "007", "106.000", "1.5", "-1", "", "2550", "x"];
        let separators = [" ", " ", " ", " ", "  ", "\t", "\x00", "\u{e9}", ","];
        let ends = ["\n", "\n", "\r\n", " \n", "\r", "", "\t\n", " 7\n"];
        let mut accepted = 0;
        for trial in 0..200_000 {
            let mut line = String::new();
            // Whether the line is of the common form the word path must take.
            let mut common = trial % 2 == 0;
            for field in 0..6 {
                let piece = if trial % 2 == 0 {
                    // Mostly well-formed lines, so the accepting path is exercised.
                    if field < 3 {
                        format!("{}{}.{:0width$}", if rng.random_bool(0.5) { "-" } else { "" }, rng.random_range(0..100_000), rng.random_range(0..1000), width = rng.random_range(0..5))
                    } else {
                        let channel = rng.random_range(0..300);
                        common &= channel <= 255;
                        channel.to_string()
                    }
                } else if field < 3 {
                    numbers[rng.random_range(0..numbers.len())].to_string()
                } else {
                    channels[rng.random_range(0..channels.len())].to_string()
                };
                line.push_str(&piece);
                if field < 5 {
                    let separator = if trial % 2 == 0 && rng.random_bool(0.95) { " " } else { separators[rng.random_range(0..separators.len())] };
                    common &= separator == " ";
                    line.push_str(separator);
                }
            }
            let end = if trial % 2 == 0 && rng.random_bool(0.9) { "\n" } else { ends[rng.random_range(0..ends.len())] };
            common &= end == "\n" || end == "\r\n";
            line.push_str(end);
            let mut bytes = line.clone().into_bytes();
            bytes.extend_from_slice(b"1 2 3 4 5 6\n");
            bytes.resize(bytes.len() + 80, b'\n');
            let fast = parse_word_line(&bytes, 0);
            if fast.is_some() {
                accepted += 1;
                assert_eq!(parse_plain_line(&bytes, 0), fast, "{}", escape(line.as_bytes()));
            }
            assert!(fast.is_some() || !common, "the word path refused {}", escape(line.as_bytes()));
        }
        assert!(accepted > 30_000, "{accepted}");
    }

    #[test]
    fn accepts_float_colours_crlf_tabs_and_trailing_spaces() {
        let p = parse_line(b"1.0\t2.0 3.0 106.000000 7 255.0  \r").unwrap();
        assert_eq!(p, point([1.0, 2.0, 3.0], [106, 7, 255]));
    }

    #[test]
    fn refuses_wrong_field_counts_bad_numbers_and_bad_colours() {
        assert_eq!(parse_line(b"1 2 3 4 5"), Err(LineFault::FieldCount(5)));
        assert_eq!(parse_line(b"1 2 3 4 5 6 7"), Err(LineFault::FieldCount(7)));
        assert_eq!(parse_line(b"1 2 nan 4 5 6"), Err(LineFault::BadField(2)));
        assert_eq!(parse_line(b"1 2 3 256 5 6"), Err(LineFault::BadField(3)));
        assert_eq!(parse_line(b"1 2 3 4.5 5 6"), Err(LineFault::BadField(3)));
    }

    #[test]
    fn coordinates_beyond_float32_and_non_finite_ones_are_refused() {
        assert_eq!(parse_line(b"1e39 1 2 3 4 5"), Err(LineFault::OutOfRange(0)));
        assert_eq!(parse_line(b"1 -3.5e38 2 3 4 5"), Err(LineFault::OutOfRange(1)));
        // float32's largest value itself is accepted.
        assert!(parse_line(b"3.4028234e38 1 2 3 4 5").is_ok());
        for bad in [&b"inf 1 2 3 4 5"[..], b"1 NaN 2 3 4 5", b"1 2 1e400 3 4 5", b"1 2 -infinity 3 4 5"] {
            assert!(matches!(parse_line(bad), Err(LineFault::BadField(_))), "{}", escape(bad));
        }
        let detail = LineFault::OutOfRange(0).describe(b"1e39 1 2 3 4 5");
        assert!(detail.contains("\"1e39\"") && detail.contains("float32"), "{detail}");
    }

    #[test]
    fn control_byte_for_a_space_is_read_as_a_space() {
        match repair_line(b"1.5 2.5\x033.5 10 20 30") {
            Repair::Repaired { point: p, detail } => {
                assert_eq!(p, point([1.5, 2.5, 3.5], [10, 20, 30]));
                assert!(detail.contains("read as a space"), "{detail}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn control_byte_inside_a_number_is_deleted() {
        match repair_line(b"1.5 2.5 -9.1\x1660 103.0\x100000 20 30") {
            Repair::Repaired { point: p, .. } => assert_eq!(p, point([1.5, 2.5, -9.16], [103, 20, 30])),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn nul_beside_a_number_is_harmless() {
        match repair_line(b"1.5\x00 2.5 3.5 10 20 30") {
            Repair::Repaired { point: p, .. } => assert_eq!(p, point([1.5, 2.5, 3.5], [10, 20, 30])),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn ambiguous_and_hopeless_lines_are_not_repaired() {
        // Two control bytes, two different valid readings: 1 2 3 4 56 7 or 1 2 34 5 6 7.
        assert!(matches!(repair_line(b"1 2 3\x014 5\x016 7"), Repair::Failed { .. }));
        assert!(matches!(repair_line(b"1 2 3 4 5\x016"), Repair::Repaired { .. }));
        assert!(matches!(repair_line(b"1 2 3 4 x\x01"), Repair::Failed { .. }));
        assert!(matches!(repair_line(b"1 2 3 4 5 \xff6"), Repair::Failed { .. }));
    }
}
