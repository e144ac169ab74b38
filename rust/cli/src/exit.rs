//! Exit codes, one per kind of failure, so scripts can tell them apart.
//!
//! | code | meaning |
//! | --- | --- |
//! | 0 | every room prepared |
//! | 1 | some rooms failed on their data (bad lines); the others were prepared |
//! | 2 | bad arguments (clap's usage errors also exit 2) |
//! | 3 | a file or folder could not be read or written (or another run holds OUT) |
//! | 130 | interrupted (Ctrl-C); rerun the same command to resume |

use std::process::ExitCode;

use contextnet3d_core::Error;

pub const DATA: u8 = 1;
pub const USAGE: u8 = 2;
pub const IO: u8 = 3;
pub const INTERRUPTED: u8 = 130;

/// The exit status of an error. The codes rise with how far from the data the
/// fault is, so several failures exit with the largest of theirs.
pub fn code(error: &Error) -> u8 {
    match error {
        // A size too large for the machine comes from the arguments.
        Error::InvalidInput(_) | Error::OutOfMemory { .. } => USAGE,
        Error::Io { .. } => IO,
        Error::Format { .. } => DATA,
    }
}

pub fn code_for(error: &Error) -> ExitCode {
    ExitCode::from(code(error))
}
