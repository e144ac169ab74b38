//! The one error type of the core. Each variant maps to one Python exception
//! class in `rust/py/src/errors.rs` and to one exit code in the CLI.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The caller passed something unusable (bad shape, NaN, out-of-range index).
    /// The message says what was expected and what arrived.
    #[error("{0}")]
    InvalidInput(String),

    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    /// A data file has content we cannot read: at a line (1-based) of a
    /// text file, or in the file as a whole (`line` None: a damaged binary
    /// file, an empty or misnamed one), whose message then names no line.
    #[error("{}{}: {message}", path.display(), at_line(*line))]
    Format {
        path: PathBuf,
        line: Option<u64>,
        message: String,
    },

    /// A buffer whose size the caller chose (a point count, a sample count)
    /// cannot be had: `what` names the request and the arguments behind it,
    /// `bytes` what it needs (beyond u64 when the size arithmetic overflows),
    /// `limit` why it was refused. Checked before allocating (see
    /// [`crate::memory`]), so a huge request is this error, never an abort.
    #[error("{what} need {} ({bytes} bytes), {limit}; ask for less", crate::memory::human_bytes(*bytes))]
    OutOfMemory {
        what: String,
        bytes: u128,
        limit: MemoryLimit,
    },
}

/// Why a buffer of [`Error::OutOfMemory`] was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MemoryLimit {
    /// More than `isize::MAX` bytes: no allocation of one process can be
    /// that large, whatever the machine.
    AddressSpace,
    /// More than the memory the system reports available (bytes).
    Available(u64),
    /// Within the limits, but the allocator could not provide it.
    Refused,
}

impl std::fmt::Display for MemoryLimit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            MemoryLimit::AddressSpace => {
                write!(f, "more than one allocation can hold (at most {} bytes)", isize::MAX)
            }
            MemoryLimit::Available(bytes) => write!(
                f,
                "more than the {} ({bytes} bytes) of memory this machine has available now \
                 (MemAvailable + SwapFree in /proc/meminfo)",
                crate::memory::human_bytes(u128::from(bytes))
            ),
            MemoryLimit::Refused => write!(f, "and the system could not allocate that much"),
        }
    }
}

impl Error {
    pub fn invalid(message: impl Into<String>) -> Self {
        Error::InvalidInput(message.into())
    }

    /// A fault at `line` (1-based) of the text file `path`.
    pub fn at_line(path: impl Into<PathBuf>, line: u64, message: impl Into<String>) -> Self {
        Error::Format { path: path.into(), line: Some(line), message: message.into() }
    }

    /// A fault of the file `path` as a whole, not of one of its lines.
    pub fn in_file(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Format { path: path.into(), line: None, message: message.into() }
    }

    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// ", line N" for a fault at a line, nothing for a file-level one.
fn at_line(line: Option<u64>) -> String {
    line.map_or_else(String::new, |line| format!(", line {line}"))
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_level_format_error_names_no_line_and_a_line_error_its_line() {
        let file = Error::in_file("Area_1/office_1.blocks", "damaged").to_string();
        assert_eq!(file, "Area_1/office_1.blocks: damaged");
        let line = Error::at_line("Annotations/wall_1.txt", 7, "5 fields").to_string();
        assert_eq!(line, "Annotations/wall_1.txt, line 7: 5 fields");
    }
}
