use contextnet3d_core::parallel;
use pyo3::prelude::*;

use crate::arrays;
use crate::errors::{guarded, IntoPyResult};

guarded! {
/// Sets the number of worker threads of every parallel kernel. The initial
/// number comes from CONTEXTNET3D_NUM_THREADS, else the number of cores. At
/// most 4 per logical core (at least 64) are allowed: more cannot speed up
/// the kernels, and starting thousands of threads takes seconds.
#[pyfunction]
fn set_num_threads(num_threads: &Bound<'_, PyAny>) -> PyResult<()> {
    let num_threads = arrays::count(num_threads, "num_threads", 0)?;
    parallel::set_num_threads(num_threads).into_py_result()
}

/// The number of worker threads the parallel kernels use.
#[pyfunction]
fn num_threads() -> PyResult<usize> {
    parallel::num_threads().into_py_result()
}
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(num_threads, m)?)
}
