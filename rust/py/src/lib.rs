//! `contextnet3d._native`: thin pyo3 glue over contextnet3d-core.
//!
//! Every function here checks its arrays as they enter (dtype, shape,
//! finiteness; see `arrays`), releases the GIL for the work itself and maps
//! core errors to Python exceptions in one place (`errors`).

use pyo3::prelude::*;

mod arrays;
mod inference;
mod errors;
mod kd_order;
mod options;
mod prepare;
mod s3dis;
mod sampling;
mod scenes;
mod store;
mod threads;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // rust-numpy loads numpy's C API on its first use, which runs Python code
    // (numpy's version check). Left to the end of the first long call, a Ctrl-C
    // landing there made that load fail inside the call (a RuntimeError instead
    // of KeyboardInterrupt); loading it with the module closes that window.
    numpy::PyArray1::<u8>::zeros(m.py(), 0, false);
    inference::register(m)?;
    errors::register(m)?;
    kd_order::register(m)?;
    options::register(m)?;
    prepare::register(m)?;
    s3dis::register(m)?;
    sampling::register(m)?;
    scenes::register(m)?;
    store::register(m)?;
    threads::register(m)?;
    Ok(())
}
