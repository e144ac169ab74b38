//! `contextnet3d._native`: thin pyo3 glue over contextnet3d-core.
//!
//! Every function here checks its arrays as they enter (dtype, shape,
//! finiteness; see `arrays`), releases the GIL for the work itself and maps
//! core errors to Python exceptions in one place (`errors`).

use pyo3::prelude::*;

mod arrays;
mod errors;
mod kd_order;
mod s3dis;
mod sampling;
mod store;
mod threads;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    kd_order::register(m)?;
    s3dis::register(m)?;
    sampling::register(m)?;
    store::register(m)?;
    threads::register(m)?;
    Ok(())
}
