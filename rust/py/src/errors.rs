//! Core errors to Python exceptions, in one place; and the last line of
//! defence against panics ([`guard`], [`guarded!`]).

use std::panic::{catch_unwind, AssertUnwindSafe};

use contextnet3d_core::Error;
use pyo3::exceptions::{PyFileNotFoundError, PyMemoryError, PyOSError, PyRuntimeError, PyValueError};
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
/// `DataFormatError` (a `ValueError`), a size too large for the machine
/// `MemoryError` (as numpy raises for an array it cannot allocate).
pub fn to_py_err(error: Error) -> PyErr {
    let message = error.to_string();
    match error {
        Error::InvalidInput(_) => PyValueError::new_err(message),
        Error::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(message)
        }
        Error::Io { .. } => PyOSError::new_err(message),
        Error::Format { .. } => DataFormatError::new_err(message),
        Error::OutOfMemory { .. } => PyMemoryError::new_err(message),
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

/// Runs the body of the exported function `function`, turning a panic into a
/// `RuntimeError` that names the function and asks for a bug report.
///
/// A panic is a bug (every bad input has its own error), so the cause is
/// what gets fixed; this only keeps pyo3's `PanicException`, a
/// `BaseException` that `except Exception` does not catch, from reaching
/// the user's code (a per-room `except` in a bulk job, for one). The default
/// panic hook has already printed the panic's location to stderr by then.
pub fn guard<T>(function: &str, body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(body)).unwrap_or_else(|payload| {
        let reason = payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_owned())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "no message".to_owned());
        Err(PyRuntimeError::new_err(format!(
            "contextnet3d._native.{function} stopped on an internal error ({reason}). This is a bug in \
             contextnet3d, not a problem with your input: please report it to the contextnet3d \
             maintainers with the call that caused it (the arguments' shapes and dtypes, and the \
             'panicked at' line printed above)"
        )))
    })
}

/// Wraps `#[pyfunction]` definitions so that each body runs under [`guard`]
/// with the function's name: write `guarded! { #[pyfunction] fn f(...) ... }`.
/// The functions themselves stay as written.
macro_rules! guarded {
    ($(
        $(#[$attr:meta])*
        $vis:vis fn $name:ident $(<$($generic:lifetime),*>)? ($($args:tt)*) -> $ret:ty $body:block
    )*) => {$(
        $(#[$attr])*
        $vis fn $name $(<$($generic),*>)? ($($args)*) -> $ret {
            $crate::errors::guard(stringify!($name), move || $body)
        }
    )*};
}
pub(crate) use guarded;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_a_runtime_error_naming_the_function() {
        Python::initialize();
        Python::attach(|py| {
            let err = guard("kd_order", || -> PyResult<()> { panic!("index 9 out of bounds") }).unwrap_err();
            assert!(err.is_instance_of::<PyRuntimeError>(py), "{err}");
            let text = err.to_string();
            assert!(text.contains("contextnet3d._native.kd_order"), "{text}");
            assert!(text.contains("index 9 out of bounds") && text.contains("report"), "{text}");
            // A formatted panic message (a String payload) is kept too.
            let n = 3;
            let err = guard("resample", || -> PyResult<()> { panic!("{n} is odd") }).unwrap_err();
            assert!(err.to_string().contains("(3 is odd)"), "{err}");
        });
    }

    #[test]
    fn results_pass_through_untouched() {
        Python::initialize();
        Python::attach(|py| {
            assert_eq!(guard("num_threads", || Ok(4)).unwrap(), 4);
            let err = guard("kd_order", || -> PyResult<()> { Err(PyValueError::new_err("bad shape")) }).unwrap_err();
            assert!(err.is_instance_of::<PyValueError>(py) && err.to_string().contains("bad shape"));
        });
    }

    #[test]
    fn out_of_memory_is_a_memory_error() {
        Python::initialize();
        Python::attach(|py| {
            let err = to_py_err(
                contextnet3d_core::memory::try_vec(usize::MAX, 0u64, || "the test's buffer".into()).unwrap_err(),
            );
            assert!(err.is_instance_of::<PyMemoryError>(py), "{err}");
        });
    }
}
