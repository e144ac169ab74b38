//! The resume decision: whether an existing output can be kept.

use std::path::Path;

use crate::error::{Error, Result};
use crate::s3dis::inputs;
use crate::s3dis::store::{self, Header};

/// Whether an existing output can be kept: `Ok(header)` when it is whole
/// (header checked by `read`, every array against its checksum) and was made
/// from the same input; otherwise why it must be made again. `Ok(None)` when
/// there is none. Temporaries that dead runs left for it are removed first.
pub(super) fn reusable(
    path: &Path,
    read: fn(&Path) -> Result<Header>,
    inputs: &[String],
    same_parameters: impl FnOnce(&Header) -> bool,
) -> Result<Option<std::result::Result<Header, String>>> {
    store::remove_stale_temporaries(path)?;
    if !path.exists() {
        return Ok(None);
    }
    let header = match read(path) {
        Ok(header) => header,
        Err(Error::Format { message, .. }) => return Ok(Some(Err(message))),
        Err(error) => return Err(error),
    };
    if !same_parameters(&header) {
        return Ok(Some(Err("made with other parameters".into())));
    }
    let recorded: Vec<String> = header.meta_all(inputs::KEY).map(str::to_string).collect();
    if let Some(change) = inputs::describe_change(&recorded, inputs) {
        return Ok(Some(Err(format!("its input changed: {change}"))));
    }
    match store::verify(path, &header) {
        Ok(()) => Ok(Some(Ok(header))),
        Err(Error::Format { message, .. }) => Ok(Some(Err(message))),
        Err(error) => Err(error),
    }
}
