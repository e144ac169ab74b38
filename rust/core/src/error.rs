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

    /// A data file has content we cannot read; `line` is 1-based.
    #[error("{}, line {line}: {message}", path.display())]
    Format {
        path: PathBuf,
        line: u64,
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

    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
