//! Core errors to Python exceptions, in one place.

use contextnet3d_core::Error;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;

pyo3::create_exception!(
    contextnet3d,
    DataFormatError,
    PyValueError,
    "A data file holds content that cannot be read; the message names the file and line."
);

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("DataFormatError", m.py().get_type::<DataFormatError>())
}

/// The Python exception for a core error: bad arguments are `ValueError`, a
/// missing file `FileNotFoundError`, other I/O `OSError`, unreadable data
/// `DataFormatError` (a `ValueError`).
pub fn to_py_err(error: Error) -> PyErr {
    let message = error.to_string();
    match error {
        Error::InvalidInput(_) => PyValueError::new_err(message),
        Error::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(message)
        }
        Error::Io { .. } => PyOSError::new_err(message),
        Error::Format { .. } => DataFormatError::new_err(message),
    }
}

/// `.map_err(to_py_err)` for core results.
pub trait IntoPyResult<T> {
    fn into_py_result(self) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for contextnet3d_core::Result<T> {
    fn into_py_result(self) -> PyResult<T> {
        self.map_err(to_py_err)
    }
}
